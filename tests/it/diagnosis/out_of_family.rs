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
    let index = judged_index(samples, hz);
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

/// A family of 40 made-up rigs whose rubs raise feature [`RUB_LINE`] by 1.5 and leave the
/// others where the healthy rigs have them (each feature ±0.2 around 0, from a fixed draw).
fn made_up_family() -> Population {
    use rotordiag::assessment::{FEATURES, PopulationSettings, Response, Rig};
    let mut state = 12_345_u64;
    let mut draw = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        0.4 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
    };
    let mut response = |shift: f64, contact_fraction: f64, scale: f64| {
        let mut features: Vec<f64> = (0..FEATURES).map(|_| scale * draw()).collect();
        features[RUB_LINE] += shift;
        Response {
            readings: vec![reading(features)],
            contact_fraction,
            max_normal_force: 100.0 * contact_fraction,
            touching_node: (contact_fraction > 0.0).then_some(7),
        }
    };
    let rigs = (0..40)
        .map(|i| Rig {
            healthy: response(0.0, 0.0, 1.0),
            rubbing: response(1.5, 0.1, 3.0),
            references: Vec::new(),
            rub_clearance: 70e-6,
            units: vec![f64::from(i) / 40.0],
            prior_weight: 1.0,
        })
        .collect();
    Population {
        speeds_rpm: SPEEDS_RPM,
        sensors: vec![channel(7)],
        rigs,
        references: Vec::new(),
        settings: PopulationSettings::default(),
        simulations: 80,
    }
}

/// The feature the made-up family's rubs move: the first feature line.
const RUB_LINE: usize = 0;

fn reading(features: Vec<f64>) -> rotordiag::assessment::LineReading {
    rotordiag::assessment::LineReading {
        fundamental: 1e-5,
        features,
        fundamental_share: 0.9,
    }
}

/// The made-up family's verdict on a record whose features are `features`.
fn judged_features(population: &Population, features: Vec<f64>) -> Verdict {
    let hz = SPEEDS_RPM.map(|rpm| rpm / 60.0);
    let samples: Vec<f64> = (0..10_000)
        .map(|i| (std::f64::consts::TAU * hz[0] * f64::from(i) / RATE_HZ).sin())
        .collect();
    let index = judged_index(&samples, hz);
    let weights = RigWeights::family(population);
    assess(population, &[0], &[reading(features)], &index, &weights, hz)
}

/// The signal-only verdict on `samples` at speeds `hz`, taken as exact.
fn judged_index(samples: &[f64], hz: [f64; 2]) -> Verdict {
    let spectrum =
        rotordiag::signal::Spectrum::new(samples, RATE_HZ, rotordiag::signal::Window::Hann);
    let options = DiagnosisOptions {
        speeds: SpeedSource::Exact {
            n1_hz: hz[0],
            n2_hz: hz[1],
        },
        ..DiagnosisOptions::default()
    };
    diagnose_spectrum(&spectrum, None, &options)
        .unwrap()
        .verdict
}

/// A rub may grow past the family's lines the way its rubs move them, and still read rub;
/// a record that reads rub with a line gone anywhere else reads `unlike_model`: far from every
/// rig the classifier's score falls to its constant term, which says nothing about the record.
#[test]
fn a_rub_may_grow_past_the_family_but_not_away_from_it() {
    use rotordiag::assessment::LEVEL_FEATURES;
    let population = made_up_family();
    let typical = population.rigs[0].rubbing.readings[0].features.clone();
    let changed = |line: usize, value: f64| {
        let mut row = typical.clone();
        row[line] = value;
        judged_features(&population, row)
    };
    let as_is = judged_features(&population, typical.clone());
    assert_eq!(as_is.reading, Reading::Rub, "{:?}", as_is.note);
    // Beyond every rig by more than six spreads (a feature's healthy spread is about 0.1):
    // the rub line 2.5 past the rubs' median,
    let grown = changed(RUB_LINE, 4.0);
    assert_eq!(grown.reading, Reading::Rub, "{:?}", grown.note);
    // the rub line below every healthy rig,
    let receded = changed(RUB_LINE, -3.0);
    assert_unlike(&receded, "the rub line below every healthy rig");
    // a line the rubs do not move, far above every rig: the classifier alone reads it rub.
    let elsewhere = changed(LEVEL_FEATURES - 3, 3.0);
    assert!(elsewhere.indicator >= elsewhere.threshold, "{elsewhere:?}");
    assert_unlike(&elsewhere, "a line rubs do not move, far above every rig");
    assert!(elsewhere.note.unwrap().contains("broadband floor"));
}

/// Whether a line stands clear of a fundamental's lobe is decided at the population's speeds,
/// for the record as for its rigs. A healthy rig of the validation fleet (seed 2026, rig 2)
/// read 3N1 − N2 at 5.2 bins from N2 at its refined speeds and 4.96 bins at the population's,
/// 0.08% away on the service's grid: the record read N2's leakage there and every rig
/// nothing, 61 spreads apart.
#[test]
fn a_line_at_the_resolution_limit_is_read_as_the_population_reads_it() {
    use rotordiag::assessment::{FEATURE_LINES, LineReading};
    let measured = [27.04, 41.86];
    let population = [27.0656, 41.839];
    let samples: Vec<f64> = (0..10_000)
        .map(|i| {
            let t = f64::from(i) / RATE_HZ;
            let line = |f: f64, a: f64| a * (std::f64::consts::TAU * f * t).sin();
            line(measured[0], 1.0)
                + line(measured[1], 1.0)
                + line(3.0 * measured[0] - measured[1], 1e-3)
                + line(2.0 * measured[0], 1e-3)
        })
        .collect();
    let j = |line| FEATURE_LINES.iter().position(|&l| l == line).unwrap();
    let own = LineReading::of_record(&samples, RATE_HZ, measured[0], measured[1]);
    let beside = LineReading::of_record_beside(&samples, RATE_HZ, measured, population);
    let at_population = LineReading::of_record(&samples, RATE_HZ, population[0], population[1]);
    // At its own speeds, 5.2 bins clear: read (N2's leakage and the line itself).
    assert!(own.features[j((3, -1))] > -4.0, "{:?}", own.features);
    // Beside the population, 4.96 bins: not read, as in every rig.
    assert_eq!(beside.features[j((3, -1))], -5.0);
    assert_eq!(at_population.features[j((3, -1))], -5.0);
    // A line well clear of both reads the same either way, at the record's own speeds.
    assert_eq!(beside.features[j((2, 0))], own.features[j((2, 0))]);
    assert!((own.features[j((2, 0))] - (1e-3_f64 / 2f64.sqrt()).log10()).abs() < 0.1);
}
