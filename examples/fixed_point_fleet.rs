//! A quick fleet: held-out rigs at four fixed operating points, each judged at nodes 7 and 5
//! (y) against one population per point, so that a population's size or a classifier's
//! change can be tried in a minute rather than the validation fleet's twenty.
//!
//! `cargo run --release --example fixed_point_fleet [RIGS] [POPULATION_RIGS] [SEED] > out.tsv`
//! (defaults 40, the service's default, 5): one line per record and sensor: LP rpm, rig,
//! limiter fitted, contact fraction, sensor, standard score, reading. Summarise it with
//! `python3 scripts/fleet_summary.py out.tsv`. With `OFFSET=0.0025` in the environment the
//! populations are simulated 0.25% above the records' speeds, as a population on a speed grid
//! may be. With `FEATURES=FILE` the populations' rigs and the records are also written to FILE
//! as JSON lines (features per sensor, contact fraction), for trying a classifier offline
//! (`python3 scripts/classifier_study.py FILE`).
use std::io::Write;
use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, Judge, Population, PopulationSettings, RigWeights, measure, population_record,
};
use rotordiag::diagnosis::{DiagnosisOptions, Reading, SpeedSource, diagnose_spectrum};
use rotordiag::model::{RigSampler, preset};
use rotordiag::simulation::{Channel, Progress};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rigs: usize = args.get(1).map_or(40, |a| a.parse().unwrap());
    let pop_rigs: usize = args
        .get(2)
        .map_or(rotordiag::assessment::DEFAULT_RIGS, |a| a.parse().unwrap());
    let seed: u64 = args.get(3).map_or(5, |a| a.parse().unwrap());
    let system = preset("dual-rotor-rig").unwrap();
    // SENSORS=7y,5y,7x,5x: the sensors, each judged alone and, when there are several, all
    // together (printed as "all").
    let sensors: Vec<Channel> = std::env::var("SENSORS")
        .unwrap_or_else(|_| "7y,5y".to_owned())
        .split(',')
        .map(|name| name.parse().unwrap_or_else(|e| panic!("SENSORS: {e}")))
        .collect();
    let count = sensors.len();
    let mut sets: Vec<Vec<usize>> = (0..count).map(|s| vec![s]).collect();
    if count > 1 {
        sets.push((0..count).collect());
    }
    for (lp, kappa) in [
        (1700.0, 1.62),
        (1900.0, 1.45),
        (2450.0, 1.6),
        (2700.0, 1.42),
    ] {
        let speeds = [lp, lp * kappa];
        let cancel = AtomicBool::new(false);
        let t = std::time::Instant::now();
        let offset: f64 = std::env::var("OFFSET").map_or(0.0, |v| v.parse().unwrap());
        let population = Population::simulate(
            &system,
            speeds.map(|r| r * (1.0 + offset)),
            sensors.clone(),
            PopulationSettings {
                rigs: pop_rigs,
                record_time: population_record(speeds[0] / 60.0, speeds[1] / 60.0, 2.0).record_time,
                ..PopulationSettings::default()
            },
            Progress {
                report: &mut |_| {},
                cancel: &cancel,
            },
        )
        .unwrap();
        eprintln!("population {:.1}s", t.elapsed().as_secs_f64());
        let mut features = std::env::var("FEATURES").ok().map(|path| {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path);
            std::io::BufWriter::new(file.expect("FEATURES names a writable file"))
        });
        let mut dump = |line: serde_json::Value| {
            if let Some(out) = features.as_mut() {
                writeln!(out, "{line}").expect("FEATURES is written");
            }
        };
        for (i, rig) in population.rigs.iter().enumerate() {
            let readings = |r: &rotordiag::assessment::Response| -> Vec<Vec<f64>> {
                r.readings.iter().map(|x| x.features.clone()).collect()
            };
            dump(serde_json::json!({
                "kind": "rig", "lp": lp, "kappa": kappa, "i": i,
                "healthy": readings(&rig.healthy), "rubbing": readings(&rig.rubbing),
                "contact": rig.rubbing.contact_fraction,
            }));
        }
        let seconds = population.settings.record_time;
        let fleet = FleetSettings {
            rigs,
            seed,
            lp_rpm: (lp, lp),
            kappa: (kappa, kappa),
            sensors: sensors.clone(),
            transient_time: 2.0,
            record_time: 2.0,
            sample_rate_hz: 5000.0,
            references: Vec::new(),
            channel_sets: vec![vec![0]],
        };
        let judges: Vec<Judge> = sets
            .iter()
            .map(|set| Judge::train_weighted(&population, set, &RigWeights::family(&population)))
            .collect();
        let hz = speeds.map(|r| r / 60.0);
        let options = DiagnosisOptions {
            speeds: SpeedSource::Exact {
                n1_hz: hz[0],
                n2_hz: hz[1],
            },
            ..DiagnosisOptions::default()
        };
        let mut sampler = RigSampler::new(seed ^ lp as u64);
        let uncertainty = system.uncertainty();
        for k in 0..rigs {
            let rubbing = sampler.rig(&system, &uncertainty);
            let mut healthy = rubbing.clone();
            healthy.rubs.clear();
            for (fitted, rig) in [(false, &healthy), (true, &rubbing)] {
                let (records, contact) =
                    measure(rig, speeds, &fleet, 7 + 2 * k as u64 + u64::from(fitted)).unwrap();
                let readings: Vec<_> = (0..count)
                    .map(|s| records.reading_last(s, hz, hz, seconds))
                    .collect();
                dump(serde_json::json!({
                    "kind": "record", "lp": lp, "kappa": kappa, "k": k, "contact": contact,
                    "features": readings.iter().map(|r| &r.features).collect::<Vec<_>>(),
                }));
                for (judge, set) in judges.iter().zip(&sets) {
                    let index = diagnose_spectrum(&records.spectra[set[0]], None, &options)
                        .unwrap()
                        .verdict;
                    let chosen: Vec<_> = set.iter().map(|&s| &readings[s]).collect();
                    let v = judge.verdict(&chosen, hz, &index);
                    let z = v
                        .population
                        .as_ref()
                        .and_then(|p| p.standard_score(v.indicator))
                        .unwrap_or(f64::NAN);
                    let r = match v.reading {
                        Reading::Rub => "rub",
                        Reading::Healthy => "healthy",
                        Reading::Marginal => "marginal",
                        Reading::UnlikeModel => "unlike",
                    };
                    let name = if set.len() == 1 {
                        sensors[set[0]].to_string()
                    } else {
                        "all".to_owned()
                    };
                    println!("{lp}\t{k}\t{fitted}\t{contact:.4}\t{name}\t{z:.3}\t{r}");
                }
            }
        }
    }
}
