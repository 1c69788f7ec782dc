//! Speeds that cannot be the record's (ten times or a tenth of the truth, N1 and N2 swapped,
//! lines above the spectrum's top) never pass silently: the plain diagnosis carries a
//! `warnings` entry naming them, the model-based one the same warning (and `unlike_model` at
//! ten times the speeds), and speeds above the record's Nyquist frequency are refused naming
//! the field.

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, ModelDiagnosis, PopulationSettings, diagnose_against_model, measure,
};
use rotordiag::diagnosis::{
    DiagnosisError, DiagnosisOptions, DiagnosisReport, MIN_EXPLAINED_ENERGY, Reading, WarningCode,
    diagnose,
};
use rotordiag::model::{RigSampler, preset};
use rotordiag::simulation::{Channel, Direction, Progress};

const SPEEDS_RPM: [f64; 2] = [2100.0, 2100.0 * 1.55];
const RATE_HZ: f64 = 5000.0;

fn node7() -> Channel {
    Channel {
        node: 7,
        direction: Direction::Y,
    }
}

/// A rig of the preset's family, rubbing or not, recorded at node 7 (y) at the true speeds.
fn record(rubbing: bool) -> Vec<f64> {
    let system = preset("dual-rotor-rig").unwrap();
    let mut rig = RigSampler::new(31).rig(&system, &system.uncertainty());
    if !rubbing {
        rig.rubs.clear();
    }
    let settings = FleetSettings {
        rigs: 1,
        seed: 77,
        lp_rpm: (SPEEDS_RPM[0], SPEEDS_RPM[0]),
        kappa: (1.55, 1.55),
        sensors: vec![node7()],
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: RATE_HZ,
        references: Vec::new(),
        channel_sets: vec![vec![0]],
    };
    let (records, _) = measure(&rig, SPEEDS_RPM, &settings, 5).unwrap();
    records.samples[0].clone()
}

fn plain(samples: &[f64], speeds_rpm: [f64; 2]) -> Result<DiagnosisReport, DiagnosisError> {
    let options = DiagnosisOptions::checked(
        Some(speeds_rpm[0]),
        Some(speeds_rpm[1]),
        0.02,
        4,
        Vec::new(),
    )?;
    diagnose(samples, RATE_HZ, None, &options)
}

fn codes(report: &DiagnosisReport) -> Vec<WarningCode> {
    report.warnings.iter().map(|w| w.code).collect()
}

#[test]
fn wrong_speeds_give_the_plain_diagnosis_a_warning() {
    for rubbing in [true, false] {
        let samples = record(rubbing);
        let right = plain(&samples, SPEEDS_RPM).unwrap();
        assert!(right.warnings.is_empty(), "{:?}", right.warnings);
        assert!(right.speeds.explained_energy > 0.9);
        // And the estimate, with no speeds given, needs no warning either.
        let estimated = diagnose(&samples, RATE_HZ, None, &DiagnosisOptions::default()).unwrap();
        assert!(estimated.warnings.is_empty(), "{:?}", estimated.warnings);

        for factor in [10.0, 0.1] {
            let wrong = plain(&samples, SPEEDS_RPM.map(|rpm| rpm * factor)).unwrap();
            assert!(
                wrong.speeds.explained_energy < MIN_EXPLAINED_ENERGY,
                "× {factor}: {}",
                wrong.speeds.explained_energy
            );
            assert_eq!(
                codes(&wrong),
                [WarningCode::SpeedsExplainLittle],
                "× {factor}"
            );
            let warning = &wrong.warnings[0];
            assert_eq!(warning.field, "n1_rpm");
            assert!(warning.message.contains("explain"), "{}", warning.message);
        }

        // Swapped: the grid is the same (so the energy is explained), the labels are not.
        let swapped = plain(&samples, [SPEEDS_RPM[1], SPEEDS_RPM[0]]).unwrap();
        assert_eq!(codes(&swapped), [WarningCode::SpeedsSwapped]);
        assert!(swapped.warnings[0].message.contains("LP"));
    }
    // The field is in the JSON a client reads, empty when there is nothing to warn of.
    let samples = record(true);
    let json = serde_json::to_value(plain(&samples, SPEEDS_RPM).unwrap()).unwrap();
    assert_eq!(json["warnings"], serde_json::json!([]));
    let json =
        serde_json::to_value(plain(&samples, SPEEDS_RPM.map(|r| r * 10.0)).unwrap()).unwrap();
    assert_eq!(json["warnings"][0]["code"], "speeds_explain_little");
}

#[test]
fn speeds_above_the_spectrum_are_refused_naming_the_field() {
    let samples = record(true);
    // 2500 Hz is the top: 160 000 rpm is 2667 Hz.
    let error = plain(&samples, [100_000.0, 160_000.0]).unwrap_err();
    assert!(
        matches!(error, DiagnosisError::AboveNyquist { .. }),
        "{error}"
    );
    assert_eq!(error.field(), "n2_rpm");
    let error = plain(&samples, [160_000.0, 100_000.0]).unwrap_err();
    assert_eq!(error.field(), "n1_rpm", "{error}");
}

/// Against the machine's family: at ten times the speeds the model verdict's own check reads
/// the record `unlike_model`; at swapped speeds the family cannot tell (its rigs are simulated
/// at the swapped speeds too), and the warning makes the verdict `unlike_model`. Both reports
/// carry the plain diagnosis's warning. Speeds above the spectrum are refused
/// before any rig is simulated.
#[test]
fn wrong_speeds_against_the_machine_read_unlike_model_with_the_warning() {
    let system = preset("dual-rotor-rig").unwrap();
    let samples = record(false);
    let judge = |speeds_rpm: [f64; 2]| {
        let measurement = ModelDiagnosis {
            samples: samples.clone(),
            sample_rate_hz: RATE_HZ,
            sensor: node7(),
            n1_rpm: Some(speeds_rpm[0]),
            n2_rpm: Some(speeds_rpm[1]),
            speed_window: 0.02,
            max_order: 4,
            references: Vec::new(),
            other_channels: Vec::new(),
        };
        let cancel = AtomicBool::new(false);
        let settings = PopulationSettings {
            rigs: 32,
            record_time: 2.0,
            sample_rate_hz: RATE_HZ,
            ..PopulationSettings::default()
        };
        let progress = Progress {
            report: &mut |_| {},
            cancel: &cancel,
        };
        diagnose_against_model(&system, &measurement, settings, progress)
    };
    let right = judge(SPEEDS_RPM).unwrap();
    assert_eq!(
        right.verdict.reading,
        Reading::Healthy,
        "{:?}",
        right.verdict.note
    );
    assert!(right.warnings.is_empty(), "{:?}", right.warnings);

    // Ten times the truth: unlike every rig of the family, and the warning says why.
    let tenfold = judge(SPEEDS_RPM.map(|r| r * 10.0)).unwrap();
    assert_eq!(
        tenfold.verdict.reading,
        Reading::UnlikeModel,
        "{:?}",
        tenfold.verdict.note
    );
    assert_eq!(codes(&tenfold), [WarningCode::SpeedsExplainLittle]);

    // Swapped: the family is simulated at the swapped speeds, whose lines lie at the same
    // frequencies, so its own checks cannot tell; the warning reads the verdict unlike_model.
    let swapped = judge([SPEEDS_RPM[1], SPEEDS_RPM[0]]).unwrap();
    assert_eq!(codes(&swapped), [WarningCode::SpeedsSwapped]);
    assert_eq!(swapped.verdict.reading, Reading::UnlikeModel);
    assert!(!swapped.verdict.rub_impact && !swapped.verdict.marginal);
    let note = swapped.verdict.note.as_deref().unwrap_or_default();
    assert!(note.contains("N1") && note.contains("swapped"), "{note}");

    let error = judge([100_000.0, 160_000.0]).unwrap_err();
    let message = error.to_string();
    assert!(
        message.contains("n2_rpm") && message.contains("Nyquist"),
        "{message}"
    );
}
