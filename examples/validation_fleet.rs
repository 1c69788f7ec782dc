//! The validation fleet of the model-based verdict:
//! `cargo run --release --example validation_fleet [RIGS] [SEED] [OUT]`.
//!
//! Draws RIGS rigs (default 60) of the preset's family with seed SEED (default 2026), at LP
//! 1600–2800 rpm and κ 1.40–1.65, measures each healthy and with its rub limiter (2 s
//! transient, 2 s record at 5 kHz, 1% sensor noise, x and y at nodes 5 and 7), and diagnoses
//! every measurement against a population of the family simulated at its refined speeds.
//! Each rig also has two healthy references, at 0.85 and 1.15 of its measurement's LP speed
//! (same κ), and every verdict is given a second time against the twin calibrated on them.
//! Four channel sets are judged: 7y, 5y, 7x + 7y, and all four. Prints a table of rates per
//! set, writes every verdict to OUT (default `target/validation-fleet-SEED.tsv`) and the ROC
//! curves of 7y and 5y to docs/roc.svg. With `REFERENCES=none` in the environment the rigs
//! have no references (a third of the simulations): the rows and curves of the family alone.

use std::fmt::Write as _;
use std::time::Instant;

use rotordiag::assessment::{FleetMeasurement, FleetSettings, PopulationSettings, run_fleet};
use rotordiag::diagnosis::{Reading, Verdict};
use rotordiag::model::preset;
use rotordiag::plot::{RocCurve, roc_svg};
use rotordiag::simulation::{Channel, Direction};

/// Rubs with at least this contact fraction must be detected.
const DETECTABLE: f64 = 0.02;
/// The channel sets judged, as indices into the sensors 5x, 5y, 7x, 7y.
const SETS: [&[usize]; 4] = [&[3], &[1], &[2, 3], &[0, 1, 2, 3]];

fn main() {
    let mut args = std::env::args().skip(1);
    let rigs = args
        .next()
        .map_or(60, |a| a.parse().expect("RIGS is a count"));
    let seed = args
        .next()
        .map_or(2026, |a| a.parse().expect("SEED is an integer"));
    let out = args
        .next()
        .unwrap_or_else(|| format!("target/validation-fleet-{seed}.tsv"));
    let system = preset("dual-rotor-rig").expect("preset");
    let sensors = [
        (5, Direction::X),
        (5, Direction::Y),
        (7, Direction::X),
        (7, Direction::Y),
    ]
    .map(|(node, direction)| Channel { node, direction })
    .to_vec();
    let settings = FleetSettings {
        rigs,
        seed,
        lp_rpm: (1600.0, 2800.0),
        kappa: (1.40, 1.65),
        sensors,
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: if std::env::var("REFERENCES").is_ok_and(|v| v == "none") {
            Vec::new()
        } else {
            vec![0.85, 1.15]
        },
        channel_sets: SETS.iter().map(|s| s.to_vec()).collect(),
    };
    let with_references = !settings.references.is_empty();
    let started = Instant::now();
    let mut tsv = String::from(
        "rig\tlp_rpm\thp_rpm\trub_fitted\tcontact\tchannels\tbasis\treading\tprobability\tscore\trub_threshold\thealthy_threshold\tfalse_alarm_rate\testimate\testimate_low\testimate_high\tnote\n",
    );
    let fleet = run_fleet(&system, &settings, &PopulationSettings::default(), |m| {
        let mut line = format!(
            "rig {:2} lp {:4.0} rub {:5} contact {:.3} |",
            m.rig, m.speeds_rpm[0], m.rub_fitted, m.contact_fraction
        );
        for s in &m.sensors {
            let conditioned = s.conditioned.as_ref().unwrap_or(&s.model);
            let _ = write!(
                line,
                " {} {}/{}",
                s.channels.join("+"),
                s.model.reading.as_str(),
                conditioned.reading.as_str()
            );
            for (basis, v) in [("model", &s.model), ("twin", conditioned)] {
                let e = v.estimate.as_ref().map(|e| e.contact_fraction);
                let p = v.population.as_ref();
                let _ = writeln!(
                    tsv,
                    "{}\t{:.1}\t{:.1}\t{}\t{:.4}\t{}\t{basis}\t{}\t{:.4}\t{:.3}\t{:.3}\t{:.3}\t{:.4}\t{:.4}\t{:.4}\t{:.4}\t{}",
                    m.rig,
                    m.speeds_rpm[0],
                    m.speeds_rpm[1],
                    m.rub_fitted,
                    m.contact_fraction,
                    s.channels.join("+"),
                    v.reading.as_str(),
                    v.probability.unwrap_or(f64::NAN),
                    v.indicator,
                    p.map_or(f64::NAN, |p| p.rub_threshold),
                    p.map_or(f64::NAN, |p| p.healthy_threshold),
                    v.false_alarm_rate.unwrap_or(f64::NAN),
                    e.map_or(f64::NAN, |e| e.value),
                    e.map_or(f64::NAN, |e| e.low),
                    e.map_or(f64::NAN, |e| e.high),
                    v.note.as_deref().unwrap_or(""),
                );
            }
        }
        eprintln!("{line}");
        // Written as it goes, so that a long run can be read before it ends.
        std::fs::write(&out, &tsv).expect("writes the verdicts");
    })
    .expect("the fleet simulates");
    std::fs::write(&out, &tsv).expect("writes the verdicts");
    println!(
        "{rigs} rigs, seed {seed}, {:.0} s; every verdict in {out}",
        started.elapsed().as_secs_f64()
    );
    report(&fleet, with_references);
    let mut curves = Vec::new();
    for k in [0, 1] {
        curves.push(roc(&fleet, k, false));
        if with_references {
            curves.push(roc(&fleet, k, true));
        }
    }
    let svg = roc_svg(&curves).expect("draws");
    std::fs::write("docs/roc.svg", svg).expect("writes docs/roc.svg");
    println!("ROC curves written to docs/roc.svg");
}

fn healthy(m: &FleetMeasurement) -> bool {
    m.contact_fraction == 0.0
}

fn verdict(m: &FleetMeasurement, k: usize, with_references: bool) -> &Verdict {
    let s = &m.sensors[k];
    match (&s.conditioned, with_references) {
        (Some(v), true) => v,
        _ => &s.model,
    }
}

/// The share of `cases` whose verdict reads `word`, in percent.
fn share(cases: &[&FleetMeasurement], k: usize, refs: bool, word: Reading) -> f64 {
    let hits = cases
        .iter()
        .filter(|m| verdict(m, k, refs).reading == word)
        .count();
    100.0 * hits as f64 / cases.len().max(1) as f64
}

/// The severity figures of the rubs read as rub: the share estimated within 2× of the true
/// contact fraction, and the share whose interval covers it.
fn severity(rubs: &[&FleetMeasurement], k: usize, refs: bool) -> (f64, f64, usize) {
    let estimates: Vec<_> = rubs
        .iter()
        .filter_map(|m| {
            let v = verdict(m, k, refs);
            (v.reading == Reading::Rub).then_some(())?;
            Some((v.estimate.as_ref()?.contact_fraction, m.contact_fraction))
        })
        .collect();
    let count = estimates.len().max(1) as f64;
    let within = estimates
        .iter()
        .filter(|(e, truth)| e.value <= 2.0 * truth && 2.0 * e.value >= *truth)
        .count();
    let covered = estimates
        .iter()
        .filter(|(e, truth)| e.low <= *truth && *truth <= e.high)
        .count();
    (
        100.0 * within as f64 / count,
        100.0 * covered as f64 / count,
        estimates.len(),
    )
}

fn report(fleet: &[FleetMeasurement], with_references: bool) {
    let healthy_cases: Vec<_> = fleet.iter().filter(|m| healthy(m)).collect();
    let rubs: Vec<_> = fleet
        .iter()
        .filter(|m| m.contact_fraction >= DETECTABLE)
        .collect();
    println!(
        "{} healthy records, {} rubs with >= {DETECTABLE} contact",
        healthy_cases.len(),
        rubs.len()
    );
    println!(
        "| channels | references | false alarms | healthy read marginal | healthy read unlike_model | rubs detected | rubs read marginal | contact within 2× | interval covers |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for k in 0..fleet[0].sensors.len() {
        for refs in [false, true]
            .into_iter()
            .take(1 + usize::from(with_references))
        {
            let (within, covered, n) = severity(&rubs, k, refs);
            println!(
                "| {} | {} | {:.1}% | {:.1}% | {:.1}% | **{:.1}%** | {:.1}% | {within:.0}% | {covered:.0}% (of {n}) |",
                fleet[0].sensors[k].channels.join(" + "),
                if refs { "2" } else { "none" },
                share(&healthy_cases, k, refs, Reading::Rub),
                share(&healthy_cases, k, refs, Reading::Marginal),
                share(&healthy_cases, k, refs, Reading::UnlikeModel),
                share(&rubs, k, refs, Reading::Rub),
                share(&rubs, k, refs, Reading::Marginal),
            );
        }
    }
}

/// The ROC of channel set `k`'s model verdict: (false-alarm rate, detection rate) as the
/// threshold on its score over its rub threshold moves.
fn roc(fleet: &[FleetMeasurement], k: usize, with_references: bool) -> RocCurve {
    let mut scored: Vec<(f64, bool)> = fleet
        .iter()
        .filter(|m| healthy(m) || m.contact_fraction >= DETECTABLE)
        .map(|m| {
            let v = verdict(m, k, with_references);
            let threshold = v.population.as_ref().map_or(0.0, |p| p.rub_threshold);
            (v.indicator - threshold, !healthy(m))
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
    let channels = fleet[0].sensors[k].channels.join(" + ");
    RocCurve {
        name: format!(
            "{channels}{}",
            if with_references {
                ", twin from 2 references"
            } else {
                ""
            }
        ),
        points,
    }
}
