//! Records the family cannot explain read `unlike_model`, never rub or healthy: a sensor on
//! the wrong node, speeds far from the truth, a run-up. The same healthy record at its own
//! node and speeds reads healthy against the same population, so the check is not simply
//! refusing everything.

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, Population, PopulationSettings, RigWeights, assess, measure,
};
use rotordiag::diagnosis::{DiagnosisOptions, Reading, SpeedSource, Verdict, diagnose_spectrum};
use rotordiag::model::{RigSampler, preset};
use rotordiag::simulation::{Channel, Direction, Progress};

const SPEEDS_RPM: [f64; 2] = [2100.0, 2100.0 * 1.55];
const RATE_HZ: f64 = 5000.0;

fn channel(node: u32) -> Channel {
    Channel {
        node,
        direction: Direction::Y,
    }
}

fn settings(speeds_rpm: [f64; 2]) -> FleetSettings {
    FleetSettings {
        rigs: 1,
        seed: 77,
        lp_rpm: (speeds_rpm[0], speeds_rpm[0]),
        kappa: (speeds_rpm[1] / speeds_rpm[0], speeds_rpm[1] / speeds_rpm[0]),
        sensors: vec![channel(7), channel(5)],
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: RATE_HZ,
        references: Vec::new(),
        channel_sets: vec![vec![0]],
    }
}

/// The population at node 7 (y), at the measured speeds.
fn population() -> Population {
    let cancel = AtomicBool::new(false);
    Population::simulate(
        &preset("dual-rotor-rig").unwrap(),
        SPEEDS_RPM,
        vec![channel(7)],
        PopulationSettings {
            rigs: 32,
            record_time: 2.0,
            sample_rate_hz: RATE_HZ,
            ..PopulationSettings::default()
        },
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap()
}

/// The verdict on `samples` read at `speeds_rpm` (taken as exact), against `population`.
fn judged(population: &Population, samples: &[f64], speeds_rpm: [f64; 2]) -> Verdict {
    let hz = speeds_rpm.map(|rpm| rpm / 60.0);
    let spectrum =
        rotordiag::signal::Spectrum::new(samples, RATE_HZ, rotordiag::signal::Window::Hann);
    let options = DiagnosisOptions {
        speeds: SpeedSource::Exact {
            n1_hz: hz[0],
            n2_hz: hz[1],
        },
        ..DiagnosisOptions::default()
    };
    let index = diagnose_spectrum(&spectrum, None, &options)
        .unwrap()
        .verdict;
    let reading = rotordiag::assessment::LineReading::of_record(samples, RATE_HZ, hz[0], hz[1]);
    let weights = RigWeights::family(population);
    assess(population, &[0], &[reading], &index, &weights, hz)
}

fn assert_unlike(verdict: &Verdict, what: &str) {
    assert_eq!(
        verdict.reading,
        Reading::UnlikeModel,
        "{what}: {:?} p {:?}, note {:?}",
        verdict.reading,
        verdict.probability,
        verdict.note
    );
    assert!(!verdict.rub_impact && !verdict.marginal, "{what}");
    let note = verdict.note.as_deref().unwrap_or_default();
    assert!(
        note.contains("unlike every simulated rig"),
        "{what}: {note}"
    );
}

#[test]
fn records_the_family_cannot_explain_read_unlike_model() {
    let system = preset("dual-rotor-rig").unwrap();
    let mut rig = RigSampler::new(31).rig(&system, &system.uncertainty());
    rig.rubs.clear();
    let population = population();
    let (records, _) = measure(&rig, SPEEDS_RPM, &settings(SPEEDS_RPM), 5).unwrap();
    let (node7, node5) = (&records.samples[0], &records.samples[1]);

    // The healthy record as it is: its node, its speeds.
    let own = judged(&population, node7, SPEEDS_RPM);
    assert_eq!(own.reading, Reading::Healthy, "{:?}", own.note);

    // The wrong node: node 5's record (the LP bearing's journal) judged as node 7's.
    let wrong_node = judged(&population, node5, SPEEDS_RPM);
    assert_unlike(&wrong_node, "node 5 judged as node 7");
    assert!(wrong_node.note.unwrap().contains("fundamentals read"));

    // Speeds 1.3 and 10 times the truth, taken as exact.
    for factor in [1.3, 10.0] {
        let wrong = SPEEDS_RPM.map(|rpm| rpm * factor);
        assert_unlike(
            &judged(&population, node7, wrong),
            &format!("speeds × {factor}"),
        );
    }

    // A run-up: eight steps from 1 600 to 2 600 rpm at the same ratio, a quarter of a
    // second each, judged at its mean speeds.
    let mut runup = Vec::new();
    for step in 0..8 {
        let lp = 1600.0 + 1000.0 * f64::from(step) / 7.0;
        let speeds = [lp, lp * 1.55];
        let short = FleetSettings {
            record_time: 0.25,
            transient_time: 0.5,
            ..settings(speeds)
        };
        let (records, _) = measure(&rig, speeds, &short, 100 + step as u64).unwrap();
        runup.extend_from_slice(&records.samples[0]);
    }
    assert_unlike(&judged(&population, &runup, SPEEDS_RPM), "a run-up");
}
