//! Evidence over time: the sequential test's false-alarm rate on healthy streams, first of
//! its own score model (offset plus scatter, simulated with a seed the bound never used), then
//! of rigs of the preset's family measured again and again by the engine.

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, Judge, Look, MAX_SCATTER_SHARE, Population, PopulationSettings, RigWeights,
    SEQUENTIAL_WINDOW, SequentialTest, measure,
};
use rotordiag::diagnosis::{DiagnosisOptions, Reading, SpeedSource, Z_RUB, diagnose_spectrum};
use rotordiag::model::{RigSampler, RotorSystem, preset};
use rotordiag::simulation::{Channel, Direction, Progress};

const SPEEDS_RPM: [f64; 2] = [2230.0, 2230.0 * 1.53];

/// A stream's readings after each of its looks: whether any read rub.
fn ever_reads_rub(test: &SequentialTest, looks: &[Look]) -> bool {
    (1..=looks.len()).any(|n| test.judge(&looks[..n]).unwrap().reading == Reading::Rub)
}

fn looks(scores: impl IntoIterator<Item = f64>) -> Vec<Look> {
    scores
        .into_iter()
        .map(|standard_score| Look {
            standard_score,
            speeds_rpm: SPEEDS_RPM,
        })
        .collect()
}

/// Streams of the score model: a machine offset b ~ N(0, 1 − w²) and a scatter e ~ N(0, w²)
/// at each measurement. At most α = 1% of them read rub within a window of ten, for every w²
/// up to the bound's `MAX_SCATTER_SHARE` (the scatter is estimated from each stream);
/// tolerance: 3 binomial standard deviations of 2 000 streams (0.67%) on top of α.
#[test]
fn healthy_streams_of_the_score_model_read_rub_at_the_stated_rate() {
    let test = SequentialTest::shared();
    let mut sampler = RigSampler::new(20_261_221);
    let streams = 2000;
    for share in [0.0_f64, 0.1, 0.2, MAX_SCATTER_SHARE] {
        let alarms = (0..streams)
            .filter(|_| {
                let b = (1.0 - share).sqrt() * sampler.normal();
                let scores: Vec<f64> = (0..SEQUENTIAL_WINDOW)
                    .map(|_| b + share.sqrt() * sampler.normal())
                    .collect();
                ever_reads_rub(test, &looks(scores))
            })
            .count();
        let rate = alarms as f64 / streams as f64;
        println!("scatter share {share}: {alarms} of {streams} healthy streams read rub");
        let allowed = test.false_alarm_rate + 3.0 * (0.01 * 0.99 / streams as f64).sqrt();
        assert!(
            rate <= allowed,
            "scatter share {share}: false alarms {rate}"
        );
    }
}

/// The bound lies between the single verdict's 1% point (a window that repeats one reading)
/// and Bonferroni's over ten independent looks, Φ⁻¹(1 − 0.001) = 3.09. A repeated reading
/// below it stays marginal; a rub that develops is found in the latest run; another
/// operating point starts a window of its own.
#[test]
fn the_window_reads_runs_at_one_operating_point() {
    let test = SequentialTest::shared();
    assert!((2.326..3.09).contains(&test.bound), "{}", test.bound);
    let repeated = test.judge(&looks([2.2; 10])).unwrap();
    assert_eq!(repeated.reading, Reading::Marginal, "{repeated:?}");
    let developing = [0.1, -0.4, 0.3, 0.0, -0.2, 0.2, 4.0, 4.5, 5.0];
    let developing = test.judge(&looks(developing)).unwrap();
    assert_eq!(developing.reading, Reading::Rub, "{developing:?}");
    assert!(developing.decided_after.unwrap() <= 3, "{developing:?}");
    let mut moved = looks([5.0; 3]);
    moved.push(Look {
        standard_score: 0.0,
        speeds_rpm: [2300.0, 3450.0],
    });
    let moved = test.judge(&moved).unwrap();
    assert_eq!((moved.measurements, moved.reading), (1, Reading::Healthy));
}

const STREAM_RIGS: usize = 10;
const STREAM_LOOKS: usize = 5;
const STREAM_SEED: u64 = 777;

/// Rigs of the family (their own seed), each measured five times at 2230 / 3412 rpm with
/// fresh noise and speeds jittered by up to 0.2%, judged against one population: at most one
/// healthy stream in ten reads rub at any look (α = 1% per stream; the fleets measure a few
/// per cent of single-verdict false alarms, from rigs at the family's edge).
#[test]
fn healthy_rigs_measured_again_and_again_rarely_read_rub() {
    let system = preset("dual-rotor-rig").unwrap();
    let sensors = vec![Channel {
        node: 7,
        direction: Direction::Y,
    }];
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
    let judge = Judge::train_weighted(&population, &[0], &RigWeights::family(&population));
    let fleet = FleetSettings {
        rigs: STREAM_RIGS,
        seed: STREAM_SEED,
        lp_rpm: (SPEEDS_RPM[0], SPEEDS_RPM[0]),
        kappa: (1.53, 1.53),
        sensors,
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: Vec::new(),
        channel_sets: vec![vec![0]],
    };
    let test = SequentialTest::shared();
    let mut sampler = RigSampler::new(STREAM_SEED);
    let uncertainty = system.uncertainty();
    let (mut alarms, mut rubs, mut found, mut found_singly) = (Vec::new(), 0, 0, 0);
    for k in 0..STREAM_RIGS {
        let rubbing = sampler.rig(&system, &uncertainty);
        let mut healthy = rubbing.clone();
        healthy.rubs.clear();
        let (stream, _) = stream_of(&healthy, &judge, &fleet, &mut sampler, 2 * k);
        println!(
            "healthy rig {k}: scores {stream:?} → {:?}",
            test.judge(&stream)
        );
        if ever_reads_rub(test, &stream) {
            alarms.push(k);
        }
        // The same rig with its limiter: reported, not asserted (a light rub may stay below
        // the bound, as it stays below a single verdict's).
        let (stream, contact) = stream_of(&rubbing, &judge, &fleet, &mut sampler, 2 * k + 1);
        if contact >= 0.02 && !stream.is_empty() {
            rubs += 1;
            let reading = test.judge(&stream).unwrap();
            found += usize::from(reading.reading == Reading::Rub);
            found_singly += usize::from(stream.last().unwrap().standard_score >= Z_RUB);
            println!("rubbing rig {k}: contact ≥ {contact:.3} → {reading:?}");
        }
    }
    println!(
        "rubbing streams with at least 2% contact: {found} of {rubs} read rub after {STREAM_LOOKS} measurements; {found_singly} by their latest verdict alone"
    );
    assert!(
        alarms.len() <= 1,
        "healthy streams that read rub: {alarms:?}"
    );
}

/// `rig` measured [`STREAM_LOOKS`] times at speeds jittered by up to 0.2%, with fresh noise:
/// the looks of its model-based verdicts (those unlike the model left out), and the least
/// contact fraction of its records.
fn stream_of(
    rig: &RotorSystem,
    judge: &Judge,
    fleet: &FleetSettings,
    sampler: &mut RigSampler,
    stream: usize,
) -> (Vec<Look>, f64) {
    let (mut looks, mut least_contact) = (Vec::new(), f64::INFINITY);
    for look in 0..STREAM_LOOKS {
        let jitter = 1.0 + 0.002 * (2.0 * sampler.unit() - 1.0);
        let speeds = SPEEDS_RPM.map(|rpm| rpm * jitter);
        let noise_seed = STREAM_SEED ^ ((stream * STREAM_LOOKS + look) as u64 + 1) << 16;
        let (records, contact) = measure(rig, speeds, fleet, noise_seed).unwrap();
        least_contact = least_contact.min(contact);
        let hz = speeds.map(|rpm| rpm / 60.0);
        let options = DiagnosisOptions {
            speeds: SpeedSource::Exact {
                n1_hz: hz[0],
                n2_hz: hz[1],
            },
            ..DiagnosisOptions::default()
        };
        let index = diagnose_spectrum(&records.spectra[0], None, &options)
            .unwrap()
            .verdict;
        let verdict = judge.verdict(&[&records.reading(0, hz)], hz, &index);
        if verdict.reading == Reading::UnlikeModel {
            continue;
        }
        let population = verdict.population.as_ref().unwrap();
        looks.push(Look {
            standard_score: population.standard_score(verdict.indicator).unwrap(),
            speeds_rpm: speeds,
        });
    }
    (looks, least_contact)
}
