//! The population's accuracy budget (docs/performance.md, "The population's budget"): at
//! four operating points, with and without contact, a population's simulation (its looser
//! velocity tolerance) gives every line of nodes 5 and 7 (y) within 0.05% of a fixed-step
//! RK4 run at 2 µs over the same window (the population's 0.5 s transient from the static
//! equilibrium), and the contact fraction within 2% of it.
//!
//! The lines are N1, N2, N2 − N1 and N1 + N2, each against its own amplitude (not the largest
//! line's), where it stands at least 1e-3 of the fundamentals (a weaker line is read against
//! the sensor noise, 1% of the record's RMS). The same window for both: a 2 s record's small
//! lines move by up to tens of per cent with where the record starts (the leakage of their
//! neighbours' Hann lobes adds with the phases of the moment), for any integrator and any
//! measurement alike, so a record after another transient is another sample of the same
//! response, not a less accurate one (docs/performance.md).

use std::collections::BTreeMap;

use rotordiag::assessment::{POPULATION_TRANSIENT, population_solver};
use rotordiag::simulation::{Channel, Direction, SimulationRequest, SimulationResult, Start};
use rotordiag::solver::Method;

use super::{line_amplitude, rig, run};

/// Every line's largest relative difference allowed.
const LINE_BUDGET: f64 = 5e-4;
/// The contact fraction's largest relative difference allowed.
const CONTACT_BUDGET: f64 = 0.02;
/// Lines weaker than this share of the fundamentals are not held to the budget.
const WEAKEST_LINE: f64 = 1e-3;
const RECORD: f64 = 2.0;
const RATE_HZ: f64 = 5000.0;

fn request(lp_rpm: f64, kappa: f64) -> SimulationRequest {
    let speeds = BTreeMap::from([("lp".to_owned(), lp_rpm), ("hp".to_owned(), kappa * lp_rpm)]);
    SimulationRequest {
        record_time: RECORD,
        sample_rate_hz: RATE_HZ,
        channels: [5, 7]
            .map(|node| Channel {
                node,
                direction: Direction::Y,
            })
            .to_vec(),
        ..SimulationRequest::at_speeds(speeds)
    }
}

/// The lines read: (label, m, n).
const LINES: [(&str, i32, i32); 4] = [
    ("N1", 1, 0),
    ("N2", 0, 1),
    ("N2-N1", -1, 1),
    ("N1+N2", 1, 1),
];

/// The worst relative line difference of `run` from `reference`, with its name.
fn worst_line(
    reference: &SimulationResult,
    run: &SimulationResult,
    lp_rpm: f64,
    kappa: f64,
) -> (f64, String) {
    let (n1, n2) = (lp_rpm / 60.0, kappa * lp_rpm / 60.0);
    let mut worst = (0.0, String::new());
    for channel in 0..2 {
        let fundamental = line_amplitude(reference, channel, n1, 0.5)
            .hypot(line_amplitude(reference, channel, n2, 0.5));
        for (name, m, n) in LINES {
            let f = f64::from(m) * n1 + f64::from(n) * n2;
            let (a, b) = (
                line_amplitude(reference, channel, f, 0.5),
                line_amplitude(run, channel, f, 0.5),
            );
            if a.is_nan() || a < WEAKEST_LINE * fundamental {
                continue;
            }
            let change = (b - a).abs() / a;
            if change.is_nan() || change > worst.0 {
                worst = (
                    change,
                    format!("{name} at channel {channel}: {a:e} → {b:e} m"),
                );
            }
        }
    }
    worst
}

#[test]
fn a_population_simulation_keeps_the_accuracy_budget() {
    let system = rig();
    let mut table = Vec::new();
    let mut failures = Vec::new();
    // Three points with contact (the paper's, a lighter and a graze) and one without: points
    // where the response converges. At 1300, 1600 and 2800 rpm the engine's own default
    // lands 0.3–4% from RK4 at 2 µs (as RK4 at 1 µs does): no line is known to 0.05% there.
    for (lp_rpm, kappa) in [
        (2000.0, 1.58),
        (1900.0, 1.58),
        (1700.0, 1.58),
        (1200.0, 1.40),
    ] {
        let mut reference = SimulationRequest {
            transient_time: POPULATION_TRANSIENT,
            start: Start::StaticEquilibrium,
            ..request(lp_rpm, kappa)
        };
        reference.solver.method = Method::Rk4;
        reference.solver.fixed_step = 2e-6;
        let reference = run(&system, &reference);
        let population = run(
            &system,
            &SimulationRequest {
                transient_time: POPULATION_TRANSIENT,
                start: Start::StaticEquilibrium,
                solver: population_solver(),
                ..request(lp_rpm, kappa)
            },
        );
        let (line, which) = worst_line(&reference, &population, lp_rpm, kappa);
        let (a, b) = (
            reference.rub[0].contact_fraction,
            population.rub[0].contact_fraction,
        );
        let contact = if a > 0.0 { (b - a).abs() / a } else { b };
        table.push(format!(
            "lp {lp_rpm} κ {kappa}: worst line {:.4}% ({which}); contact {a:.4} → {b:.4} ({:.2}%)",
            100.0 * line,
            100.0 * contact
        ));
        if line > LINE_BUDGET || contact > CONTACT_BUDGET {
            failures.push(lp_rpm);
        }
    }
    let table = table.join("\n");
    println!("{table}");
    assert!(
        failures.is_empty(),
        "over the budget at {failures:?}:\n{table}"
    );
}
