//! The verdict matrix of issue 3: the preset at lp ∈ {1500, 2000, 2500, 3000} rpm ×
//! κ ∈ {1.4, 1.58} × {no limiter, δ = 70 µm, δ = 60 µm}. The truth of each case is whether the
//! record had contact (the engine's rub statistics); a graze (contact in under 1% of the
//! record) may go either way but must be marginal at node 7; elsewhere a verdict is right when
//! it names the truth or reads marginal (it cannot tell), never when it names the opposite. Node 7 (y) is judged without a baseline,
//! node 5 (y) against the healthy machine at the same speeds. In this engine δ = 70 µm at
//! 1500 rpm does not touch in the record, so the grazes are added at δ = 65, 67 and 68 µm.
//!
//! `cargo test --test diagnosis verdict_matrix -- --nocapture` prints the table.

use std::sync::atomic::AtomicBool;

use rotordiag::diagnosis::{DiagnosisOptions, SpeedSource, Verdict, diagnose};
use rotordiag::model::{Model, RotorSystem, preset};
use rotordiag::simulation::{
    Channel, Direction, Progress, SimulationRequest, SimulationResult, bearing_geometries, simulate,
};

/// Contact in under this fraction of the record is a graze.
const GRAZE: f64 = 0.01;

struct Case {
    lp_rpm: f64,
    kappa: f64,
    clearance: Option<f64>,
}

fn simulate_case(lp_rpm: f64, kappa: f64, clearance: Option<f64>) -> SimulationResult {
    let mut system: RotorSystem = preset("dual-rotor-rig").unwrap();
    match clearance {
        Some(delta) => system.rubs[0].clearance = delta,
        None => system.rubs.clear(),
    }
    let mut request = SimulationRequest::at_speeds(
        [("lp".to_owned(), lp_rpm), ("hp".to_owned(), kappa * lp_rpm)].into(),
    );
    request.channels = [5, 7]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    request.include_waveforms = true;
    let cancel = AtomicBool::new(false);
    simulate(
        &system,
        &request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("simulates")
}

fn against_baseline(
    target: &SimulationResult,
    baseline: &SimulationResult,
    lp_rpm: f64,
    kappa: f64,
) -> Verdict {
    let options = DiagnosisOptions {
        speeds: SpeedSource::Exact {
            n1_hz: lp_rpm / 60.0,
            n2_hz: kappa * lp_rpm / 60.0,
        },
        bearings: bearing_geometries(&Model::new(&preset("dual-rotor-rig").unwrap()).unwrap()),
        ..DiagnosisOptions::default()
    };
    let rate = target.sample_rate_hz;
    let samples = |r: &SimulationResult| r.channels[0].samples.clone().expect("waveform");
    diagnose(
        &samples(target),
        rate,
        Some((&samples(baseline), rate)),
        &options,
    )
    .expect("diagnoses")
    .verdict
}

#[test]
fn verdicts_are_right_across_the_calibration_matrix() {
    let mut failures = Vec::new();
    eprintln!(
        "lp rpm  kappa  delta um  contact  | node 7 R   sev  rub marg | node 5 D   sev  rub marg"
    );
    for lp_rpm in [1500.0, 2000.0, 2500.0, 3000.0] {
        for kappa in [1.4, 1.58] {
            let healthy = simulate_case(lp_rpm, kappa, None);
            // The matrix, and near 1500 rpm the clearances that graze (δ = 70 µm does not touch).
            let grazes: &[f64] = match (lp_rpm, kappa) {
                (1500.0, 1.4) => &[65e-6],
                (1500.0, 1.58) => &[67e-6, 68e-6],
                _ => &[],
            };
            let clearances = [None, Some(70e-6), Some(60e-6)]
                .into_iter()
                .chain(grazes.iter().map(|&d| Some(d)));
            for clearance in clearances {
                let case = Case {
                    lp_rpm,
                    kappa,
                    clearance,
                };
                let result = if clearance.is_none() {
                    healthy.clone()
                } else {
                    simulate_case(lp_rpm, kappa, clearance)
                };
                let contact = result.rub.first().map_or(0.0, |r| r.contact_fraction);
                let node7 = result.channels[1].verdict.clone().expect("two rotors");
                let node5 = against_baseline(&result, &healthy, lp_rpm, kappa);
                eprintln!(
                    "{:6} {:6} {:9} {:8.4} | {:8.4} {:5.2} {:4} {:4} | {:8.4} {:5.2} {:4} {:4}",
                    lp_rpm,
                    kappa,
                    clearance.map_or("none".to_owned(), |d| format!("{:.0}", d * 1e6)),
                    contact,
                    node7.indicator,
                    node7.severity,
                    node7.rub_impact,
                    node7.marginal,
                    node5.indicator,
                    node5.severity,
                    node5.rub_impact,
                    node5.marginal,
                );
                let truth = contact > 0.0;
                let graze = truth && contact < GRAZE;
                for (node, verdict) in [(7, &node7), (5, &node5)] {
                    // Node 5 may or may not feel a graze: so little contact at node 7 moves
                    // its lines about as much as the transient's own contacts do in a record
                    // without any (D up to 0.016 there). Either reading is true of a graze.
                    let right = match (graze, node) {
                        (true, 7) => verdict.marginal,
                        (true, _) => true,
                        // Marginal says it cannot tell: never wrong, but never a rub verdict.
                        (false, _) => verdict.rub_impact == truth || verdict.marginal,
                    };
                    if !right {
                        failures.push(format!(
                            "node {node} at lp {} rpm, kappa {}, delta {:?}: contact {contact:.4}, verdict {verdict:?}",
                            case.lp_rpm, case.kappa, case.clearance
                        ));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
