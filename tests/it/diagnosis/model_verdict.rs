//! The model-based verdict on rigs it never saw: held-out rigs of the preset's family (their
//! own seed, not the population's), measured healthy and rubbing with sensor noise, judged
//! against a population simulated at their speeds. The full validation fleet is
//! `cargo run --release --example validation_fleet` (docs/validation.md, "The verdict's fleets").

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, Population, PopulationSettings, RigWeights, assess, measure,
};
use rotordiag::diagnosis::{Basis, DiagnosisOptions, Reading, SpeedSource, diagnose_spectrum};
use rotordiag::model::{RigSampler, preset};
use rotordiag::simulation::{Channel, Direction, Progress};

const HELD_OUT_RIGS: usize = 6;
const HELD_OUT_SEED: u64 = 4242;
const SPEEDS_RPM: [f64; 2] = [2300.0, 2300.0 * 1.55];

#[test]
fn held_out_rigs_read_as_their_truth() {
    let system = preset("dual-rotor-rig").unwrap();
    let sensors: Vec<Channel> = [7, 5]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    let cancel = AtomicBool::new(false);
    let population = Population::simulate(
        &system,
        SPEEDS_RPM,
        sensors.clone(),
        PopulationSettings::default(),
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap();
    let fleet = FleetSettings {
        rigs: HELD_OUT_RIGS,
        seed: HELD_OUT_SEED,
        lp_rpm: (SPEEDS_RPM[0], SPEEDS_RPM[0]),
        kappa: (1.55, 1.55),
        sensors,
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: Vec::new(),
        channel_sets: vec![vec![0]],
    };
    let options = DiagnosisOptions {
        speeds: SpeedSource::Exact {
            n1_hz: SPEEDS_RPM[0] / 60.0,
            n2_hz: SPEEDS_RPM[1] / 60.0,
        },
        ..DiagnosisOptions::default()
    };
    let mut sampler = RigSampler::new(HELD_OUT_SEED);
    let uncertainty = system.uncertainty();
    let (mut untouched, mut healthy_read_healthy) = (0, 0);
    let mut false_alarm_rigs = std::collections::BTreeSet::new();
    let (mut rubs, mut detected, mut missed) = (0, 0, 0);
    let mut table = Vec::new();
    for k in 0..HELD_OUT_RIGS {
        let rubbing = sampler.rig(&system, &uncertainty);
        let mut healthy = rubbing.clone();
        healthy.rubs.clear();
        for (fitted, rig) in [(false, &healthy), (true, &rubbing)] {
            let (spectra, contact) = measure(
                rig,
                SPEEDS_RPM,
                &fleet,
                1000 + 2 * k as u64 + u64::from(fitted),
            )
            .unwrap();
            // Node 7 (sensor 0), beside the limiter.
            let index = diagnose_spectrum(&spectra.spectra[0], None, &options)
                .unwrap()
                .verdict;
            let weights = RigWeights::family(&population);
            let hz = SPEEDS_RPM.map(|rpm| rpm / 60.0);
            let verdict = assess(
                &population,
                &[0],
                &[spectra.reading(0, hz)],
                &index,
                &weights,
                hz,
            );
            assert_eq!(verdict.basis, Basis::Model);
            let p = verdict.probability.unwrap();
            let far = verdict.false_alarm_rate.unwrap();
            assert!(
                (0.0..=1.0).contains(&p) && (0.0..=1.0).contains(&far),
                "{verdict:?}"
            );
            assert_eq!(verdict.rub_impact, verdict.reading == Reading::Rub);
            assert!(!(verdict.rub_impact && verdict.marginal));
            table.push(format!(
                "rig {k} rub {fitted} contact {contact:.3}: {:?} p {p:.3} far {far:.3}",
                verdict.reading
            ));
            if contact == 0.0 {
                untouched += 1;
                if verdict.reading == Reading::Rub {
                    false_alarm_rigs.insert(k);
                }
                healthy_read_healthy += usize::from(verdict.reading == Reading::Healthy);
            } else if contact >= 0.02 {
                rubs += 1;
                detected += usize::from(verdict.reading == Reading::Rub);
                missed += usize::from(verdict.reading == Reading::Healthy);
                let Some(estimate) = verdict.estimate.as_ref() else {
                    assert_eq!(verdict.reading, Reading::Healthy, "{verdict:?}");
                    continue;
                };
                // The preset's one limiter, at node 7, is where every rubbing rig touched.
                let location = verdict.location.as_ref().expect("a rub has a location");
                assert_eq!((location.node, location.share), (7, 1.0), "{location:?}");
                let c = estimate.contact_fraction;
                assert!(c.low <= c.value && c.value <= c.high, "{estimate:?}");
                assert!(
                    (60e-6..=90e-6).contains(&estimate.clearance_m.value),
                    "{estimate:?}"
                );
            }
        }
    }
    let table = table.join("\n");
    // The validation fleet measures a few per cent of false alarms at node 7 (docs/validation.md): one
    // unusual rig in six may read rub, two may not.
    assert!(
        false_alarm_rigs.len() <= 1,
        "at most one healthy rig reads rub:\n{table}"
    );
    assert!(missed <= 1, "at most one rub reads healthy:\n{table}");
    assert!(
        healthy_read_healthy * 2 >= untouched,
        "half the untouched rigs or more read healthy:\n{table}"
    );
    assert!(
        rubs >= HELD_OUT_RIGS / 2,
        "the rub clearances at this speed make contact:\n{table}"
    );
    assert!(
        detected * 3 >= rubs * 2,
        "two thirds of the rubs or more read rub:\n{table}"
    );
}

/// A reference weighs the rigs by how their lines at its speeds read like it: a rig's own
/// healthy reading there gives that rig the largest weight, and the weights always leave at
/// least `MIN_EFFECTIVE_RIGS` effective rigs and sum to that effective count.
#[test]
fn a_reference_weighs_the_rigs_that_read_like_it() {
    use rotordiag::assessment::{MIN_EFFECTIVE_RIGS, ReferencePoint, effective_count, rig_weights};
    let system = preset("dual-rotor-rig").unwrap();
    let settings = PopulationSettings {
        rigs: 16,
        transient_time: 1.0,
        record_time: 1.0,
        sample_rate_hz: 2000.0,
        ..PopulationSettings::default()
    };
    let point = ReferencePoint {
        speeds_rpm: [2000.0, 3160.0],
        record_time: 1.0,
        sample_rate_hz: 2000.0,
    };
    let cancel = AtomicBool::new(false);
    let population = Population::simulate_with_references(
        &system,
        SPEEDS_RPM,
        vec![Channel {
            node: 7,
            direction: Direction::Y,
        }],
        settings,
        vec![point],
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap();
    for rig in [3, 11] {
        let own = population.rigs[rig].references[0].readings[0].clone();
        let weights = rig_weights(&population, &[0], &[vec![own]]);
        let heaviest = (0..weights.len())
            .max_by(|&a, &b| weights[a].total_cmp(&weights[b]))
            .unwrap();
        assert_eq!(heaviest, rig, "{weights:?}");
        let effective = effective_count(&weights);
        let wanted = MIN_EFFECTIVE_RIGS.min(0.5 * weights.len() as f64);
        assert!(effective >= wanted - 1e-9, "{weights:?}");
        let sum: f64 = weights.iter().sum();
        assert!(
            (sum - effective).abs() < 1e-9 * effective,
            "{sum} {effective}"
        );
    }
    // A reading unlike every rig still leaves a usable, finite weighting.
    let mut odd = population.rigs[0].references[0].readings[0].clone();
    odd.features.iter_mut().for_each(|x| *x += 5.0);
    let weights = rig_weights(&population, &[0], &[vec![odd]]);
    assert!(weights.iter().all(|w| w.is_finite() && *w >= 0.0));
    assert!(effective_count(&weights) >= MIN_EFFECTIVE_RIGS.min(8.0) - 1e-9);
}

/// A measurement of node 7 (y) at LP `lp_rpm` and the machines tests' speed ratio, with
/// `references`.
fn node7_measurement(
    samples: Vec<f64>,
    lp_rpm: f64,
    references: Vec<rotordiag::assessment::Reference>,
) -> rotordiag::assessment::ModelDiagnosis {
    use crate::api::machines::{RATE_HZ, RATIO};
    rotordiag::assessment::ModelDiagnosis {
        samples,
        sample_rate_hz: RATE_HZ,
        sensor: Channel {
            node: 7,
            direction: Direction::Y,
        },
        n1_rpm: Some(lp_rpm),
        n2_rpm: Some(lp_rpm * RATIO),
        speed_window: 0.02,
        max_order: 4,
        references,
        other_channels: Vec::new(),
    }
}

/// A cached population sits on a 0.2% speed grid (`POPULATION_SPEED_STEP`): a measurement
/// off the grid reads as against a population at its own speeds, healthy and rubbing alike.
#[test]
fn a_population_on_the_speed_grid_reads_as_one_at_the_measured_speeds() {
    use crate::api::machines::{drawn_rig, record};
    use rotordiag::assessment::{
        PopulationCache, diagnose_against_model, diagnose_against_model_cached,
    };
    // 2066 rpm: 0.1% below the grid point 2068 rpm, nearly the farthest a speed can be.
    // The populations are keyed by the speeds the spectrum gives, which for these records
    // are up to 0.2% off the true ones, so the two records may land in neighbouring cells.
    const LP_RPM: f64 = 2066.0;
    let system = preset("dual-rotor-rig").unwrap();
    let settings = PopulationSettings {
        rigs: 16,
        ..PopulationSettings::default()
    };
    let cache = PopulationCache::new(4);
    let rig = drawn_rig(91);
    let mut healthy = rig.clone();
    healthy.rubs.clear();
    let mut worn = rig.clone();
    worn.rubs[0].clearance *= 0.8;
    for (rig, seed) in [(&healthy, 1), (&worn, 2)] {
        let (samples, contact) = record(rig, LP_RPM, seed);
        let measurement = node7_measurement(samples, LP_RPM, Vec::new());
        let cancel = AtomicBool::new(false);
        let run = |cached: bool| {
            let progress = Progress {
                report: &mut |_| {},
                cancel: &cancel,
            };
            let report = if cached {
                diagnose_against_model_cached(
                    &system,
                    &measurement,
                    settings.clone(),
                    progress,
                    &cache,
                )
            } else {
                diagnose_against_model(&system, &measurement, settings.clone(), progress)
            };
            report.unwrap().verdict
        };
        let (exact, snapped) = (run(false), run(true));
        let summary = exact.population.as_ref().expect("a model verdict");
        assert!(
            summary.record_basis.starts_with("the measurement's whole")
                && summary.record_time > 0.0,
            "{summary:?}"
        );
        let on_grid = snapped.population.as_ref().expect("a model verdict");
        assert_ne!(
            summary.speeds_rpm, on_grid.speeds_rpm,
            "a population simulated for the measurement alone is at its own speeds"
        );
        let cells = cache.len();
        run(true);
        assert_eq!(
            cache.len(),
            cells,
            "a second diagnosis of the record reuses its population"
        );
        let (p, q) = (exact.probability.unwrap(), snapped.probability.unwrap());
        println!(
            "contact {contact:.2}: exact p = {p:.3} ({:?}), on the grid p = {q:.3} ({:?})",
            exact.reading, snapped.reading
        );
        // The decision: the same reading, and the score as far from its threshold within one
        // healthy scores' spread σ = (rub − healthy threshold) / 0.68.
        assert_eq!(exact.reading, snapped.reading, "contact {contact:.2}");
        let margin = |v: &rotordiag::diagnosis::Verdict| {
            let population = v.population.as_ref().unwrap();
            let spread = (population.rub_threshold - population.healthy_threshold) / 0.6815;
            (v.indicator - population.rub_threshold) / spread
        };
        let (a, b) = (margin(&exact), margin(&snapped));
        assert!(
            (a - b).abs() < 1.0,
            "contact {contact:.2}: {a:.2} σ from the rub threshold at the measured speeds, {b:.2} σ on the grid"
        );
    }
}

/// A measurement judged again with the same references takes its twin from the cache: the
/// verdict is the one a fresh calibration gives, and a different reference is a different
/// twin.
#[test]
fn a_twin_is_calibrated_once_for_the_same_references() {
    use crate::api::machines::{RATE_HZ, RATIO, drawn_rig, record};
    use rotordiag::assessment::{
        ModelDiagnosis, PopulationCache, Reference, diagnose_against_model_cached,
    };
    const LP_RPM: f64 = 2000.0;
    let system = preset("dual-rotor-rig").unwrap();
    let settings = PopulationSettings {
        rigs: 8,
        ..PopulationSettings::default()
    };
    // The last second of each 2 s record: 19 beats, and populations simulated for as long.
    let last_second = |(samples, _): (Vec<f64>, f64)| samples[samples.len() / 2..].to_vec();
    let mut healthy = drawn_rig(92);
    healthy.rubs.clear();
    let reference = |seed: u64| Reference {
        samples: last_second(record(&healthy, 1800.0, seed)),
        sample_rate_hz: RATE_HZ,
        n1_rpm: Some(1800.0),
        n2_rpm: Some(1800.0 * RATIO),
        other_channels: Vec::new(),
    };
    let measurement = |seed: u64, reference: &Reference| {
        let samples = last_second(record(&healthy, LP_RPM, seed));
        node7_measurement(samples, LP_RPM, vec![reference.clone()])
    };
    let cancel = AtomicBool::new(false);
    let judged = |measurement: &ModelDiagnosis, cache: &PopulationCache| {
        let progress = Progress {
            report: &mut |_| {},
            cancel: &cancel,
        };
        diagnose_against_model_cached(&system, measurement, settings.clone(), progress, cache)
            .unwrap()
            .verdict
    };
    let (first, other) = (reference(11), reference(12));
    let cache = PopulationCache::new(4);
    // The same record twice, so that its refined speeds fall in the same cell of the grid.
    let second = measurement(1, &first);
    judged(&second, &cache);
    assert_eq!(cache.twins(), 1);
    let cached = judged(&second, &cache);
    assert_eq!(cache.twins(), 1, "the same references: the same twin");
    let fresh = judged(&second, &PopulationCache::new(4));
    assert_eq!(cached, fresh, "a kept twin judges as a fresh one");
    let calibration = |v: &rotordiag::diagnosis::Verdict| {
        v.population
            .as_ref()
            .unwrap()
            .calibration
            .clone()
            .expect("calibrated")
    };
    assert_eq!(calibration(&cached).references, 1);
    let elsewhere = judged(&measurement(1, &other), &cache);
    assert_eq!(cache.twins(), 2, "another reference: another twin");
    assert_ne!(calibration(&elsewhere), calibration(&cached));
}
