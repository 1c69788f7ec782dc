//! The validation fleet of the model-based verdict:
//! `cargo run --release --example validation_fleet [RIGS] [SEED]`.
//!
//! Draws RIGS rigs (default 40) of the preset's family with seed SEED (default 2026), at LP
//! 1600–2800 rpm and κ 1.40–1.65, measures each healthy and with its rub limiter (2 s
//! transient, 2 s record at 5 kHz, 1% sensor noise, nodes 5 and 7 in y), diagnoses every
//! measurement against a population of the family simulated at its refined speeds, and
//! prints the false-alarm and detection rates of the model-based verdict and of the
//! signal-only index. Each rig also has two healthy references, at 0.85 and 1.15 of its
//! measurement's LP speed (same κ), and every verdict is given a second time conditioned on
//! them. Writes the ROC curves to docs/roc.svg.

use std::time::Instant;

use rotordiag::assessment::{FleetMeasurement, FleetSettings, PopulationSettings, run_fleet};
use rotordiag::diagnosis::Reading;
use rotordiag::model::preset;
use rotordiag::plot::{RocCurve, roc_svg};
use rotordiag::simulation::{Channel, Direction};

/// Rubs with at least this contact fraction must be detected.
const DETECTABLE: f64 = 0.02;

fn main() {
    let mut args = std::env::args().skip(1);
    let rigs = args
        .next()
        .map_or(40, |a| a.parse().expect("RIGS is a count"));
    let seed = args
        .next()
        .map_or(2026, |a| a.parse().expect("SEED is an integer"));
    let system = preset("dual-rotor-rig").expect("preset");
    let settings = FleetSettings {
        rigs,
        seed,
        lp_rpm: (1600.0, 2800.0),
        kappa: (1.40, 1.65),
        sensors: [5, 7]
            .map(|node| Channel {
                node,
                direction: Direction::Y,
            })
            .to_vec(),
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: vec![0.85, 1.15],
    };
    let started = Instant::now();
    let fleet = run_fleet(&system, &settings, &PopulationSettings::default(), |m| {
        let words: Vec<String> = m
            .sensors
            .iter()
            .map(|s| {
                let conditioned = s.conditioned.as_ref().unwrap_or(&s.model);
                format!(
                    "node {} model {:?} p={:.3} far={:.3} est={:.3} | refs {:?} p={:.3} n={:.1} | index {:?}",
                    s.node,
                    s.model.reading,
                    s.model.probability.unwrap_or(f64::NAN),
                    s.model.false_alarm_rate.unwrap_or(f64::NAN),
                    s.model
                        .estimate
                        .as_ref()
                        .map_or(f64::NAN, |e| e.contact_fraction.value),
                    conditioned.reading,
                    conditioned.probability.unwrap_or(f64::NAN),
                    conditioned.population.as_ref().map_or(f64::NAN, |p| p.effective_rigs),
                    s.index.reading,
                )
            })
            .collect();
        eprintln!(
            "rig {:2} lp {:4.0} hp {:4.0} rub {:5} contact {:.3} | {}",
            m.rig,
            m.speeds_rpm[0],
            m.speeds_rpm[1],
            m.rub_fitted,
            m.contact_fraction,
            words.join(" | ")
        );
    })
    .expect("the fleet simulates");
    println!(
        "{rigs} rigs, seed {seed}, {:.0} s",
        started.elapsed().as_secs_f64()
    );
    let mut curves = Vec::new();
    for (k, sensor) in settings.sensors.iter().enumerate() {
        report(&fleet, k, sensor.node);
        curves.push(roc(&fleet, k, sensor.node, false));
        curves.push(roc(&fleet, k, sensor.node, true));
    }
    let svg = roc_svg(&curves).expect("draws");
    std::fs::write("docs/roc.svg", svg).expect("writes docs/roc.svg");
    println!("ROC curves written to docs/roc.svg");
}

fn healthy(m: &FleetMeasurement) -> bool {
    m.contact_fraction == 0.0
}

fn report(fleet: &[FleetMeasurement], k: usize, node: u32) {
    let healthy_cases: Vec<_> = fleet.iter().filter(|m| healthy(m)).collect();
    let rubs: Vec<_> = fleet
        .iter()
        .filter(|m| m.contact_fraction >= DETECTABLE)
        .collect();
    let rate = |cases: &[&FleetMeasurement], pick: &dyn Fn(&FleetMeasurement) -> Reading, word| {
        cases.iter().filter(|m| pick(m) == word).count() as f64 / cases.len().max(1) as f64
    };
    let index = |m: &FleetMeasurement| m.sensors[k].index.reading;
    println!(
        "node {node}: {} healthy, {} rubs with >= {DETECTABLE} contact",
        healthy_cases.len(),
        rubs.len()
    );
    for (name, with_references) in [("model", false), ("model with references", true)] {
        let verdict = |m: &FleetMeasurement| {
            let s = &m.sensors[k];
            if with_references {
                s.conditioned.clone().unwrap_or_else(|| s.model.clone())
            } else {
                s.model.clone()
            }
        };
        let pick = |m: &FleetMeasurement| verdict(m).reading;
        let errors: Vec<f64> = rubs
            .iter()
            .filter_map(|m| {
                let e = verdict(m).estimate?;
                Some((e.contact_fraction.value - m.contact_fraction).abs())
            })
            .collect();
        let mean_error = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        println!(
            "  {name}: false alarms {:.1}% (marginal {:.1}%), detection {:.1}% (marginal {:.1}%), contact-fraction error {:.3} (mean absolute, {} estimates)",
            100.0 * rate(&healthy_cases, &pick, Reading::Rub),
            100.0 * rate(&healthy_cases, &pick, Reading::Marginal),
            100.0 * rate(&rubs, &pick, Reading::Rub),
            100.0 * rate(&rubs, &pick, Reading::Marginal),
            mean_error,
            errors.len()
        );
    }
    println!(
        "  index: false alarms {:.1}% (marginal {:.1}%), detection {:.1}% (marginal {:.1}%)",
        100.0 * rate(&healthy_cases, &index, Reading::Rub),
        100.0 * rate(&healthy_cases, &index, Reading::Marginal),
        100.0 * rate(&rubs, &index, Reading::Rub),
        100.0 * rate(&rubs, &index, Reading::Marginal),
    );
}

/// The ROC curve of the model's probability: (false-alarm rate, detection rate) at every
/// threshold.
fn roc(fleet: &[FleetMeasurement], k: usize, node: u32, with_references: bool) -> RocCurve {
    let mut scored: Vec<(f64, bool)> = fleet
        .iter()
        .filter(|m| healthy(m) || m.contact_fraction >= DETECTABLE)
        .map(|m| {
            let s = &m.sensors[k];
            let verdict = match (&s.conditioned, with_references) {
                (Some(conditioned), true) => conditioned,
                _ => &s.model,
            };
            (verdict.indicator, !healthy(m))
        })
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let positives = scored.iter().filter(|s| s.1).count().max(1) as f64;
    let negatives = scored.iter().filter(|s| !s.1).count().max(1) as f64;
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut points = vec![(0.0, 0.0)];
    for (_, rub) in scored {
        if rub {
            tp += 1.0;
        } else {
            fp += 1.0;
        }
        points.push((fp / negatives, tp / positives));
    }
    RocCurve {
        name: format!(
            "node {node} (y){}",
            if with_references {
                ", with references"
            } else {
                ""
            }
        ),
        points,
    }
}
