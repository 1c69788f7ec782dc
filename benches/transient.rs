//! What the static-equilibrium start saves: `cargo bench --bench transient`.
//!
//! For the preset at the paper's point (lp 2000 rpm, hp 3160 rpm, rub at node 7) and at a
//! point without contact (lp 1500 rpm, hp 2370 rpm), integrates from t = 0 starting at rest
//! (X = 0) and at the static equilibrium, and compares the response of nodes 5 and 7 (x and y)
//! with a reference started at rest 12 s earlier (t = −12 s), which is on the steady response
//! by t = 0 since the forcing is locked to t. A third start is a cascade's warm start: the
//! steady state of the sweep's previous speed (37 rpm lower at κ = 1.58). Reports when each run's error falls for good
//! below 10%, 1%, 0.1% and 0.01% of the steady response's largest peak-to-peak amplitude: the transient needed
//! for that accuracy.

use std::sync::atomic::AtomicBool;

use rotordiag::model::{Model, RotorDynamics, preset, static_equilibrium};
use rotordiag::solver::{
    DenseStep, Hooks, IntegratorOptions, Method, OdeSystem, SampleGrid, Tolerances, integrate,
};

const RATE_HZ: f64 = 5000.0;
const SPAN: f64 = 4.0;
/// One step of the cascade benchmark's sweep: 1000–3200 rpm in 60 speeds.
const SWEEP_STEP_RPM: f64 = 2200.0 / 59.0;

/// Samples of x and y of nodes 5 and 7 on [0, SPAN), integrated from (t0, positions at rest).
fn response(model: &Model, speeds: &[f64], t0: f64, positions: &[f64]) -> Vec<[f64; 4]> {
    let mut state = vec![0.0; 2 * positions.len()];
    state[..positions.len()].copy_from_slice(positions);
    response_from(model, speeds, t0, &mut state)
}

/// The integrator's settings of a default simulation.
fn options(n: usize, dof: usize) -> IntegratorOptions {
    IntegratorOptions {
        method: Method::DormandPrince,
        tolerances: Tolerances {
            rtol: 1e-6,
            atol: (0..n).map(|i| if i < dof { 1e-11 } else { 1e-8 }).collect(),
        },
        max_step: 1e-3,
        fixed_step: 5e-6,
        max_steps: 100_000_000,
        divergence_bound: 1e3,
    }
}

/// Samples of x and y of nodes 5 and 7 on [0, SPAN), integrated from (t0, `state`), which
/// ends as the state at SPAN.
fn response_from(model: &Model, speeds: &[f64], t0: f64, state: &mut [f64]) -> Vec<[f64; 4]> {
    let mut dynamics = RotorDynamics::new(model, speeds, 0.0);
    let n = dynamics.dimension();
    let options = options(n, dynamics.degrees_of_freedom());
    let bodies = [5, 7].map(|id| model.node_body(id).expect("node"));
    let mut out = Vec::new();
    let mut on_sample = |_: usize, step: &DenseStep, theta: f64| {
        out.push([
            step.component(2 * bodies[0], theta),
            step.component(2 * bodies[0] + 1, theta),
            step.component(2 * bodies[1], theta),
            step.component(2 * bodies[1] + 1, theta),
        ]);
    };
    let cancel = AtomicBool::new(false);
    integrate(
        &mut dynamics,
        t0,
        state,
        SPAN,
        SampleGrid {
            start: 0.0,
            rate: RATE_HZ,
            count: (SPAN * RATE_HZ) as usize,
        },
        &options,
        Hooks {
            on_sample: &mut on_sample,
            on_progress: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("integrates");
    out
}

/// The state at t = 0 on the steady response at `speeds`: integrated from rest at t = −12 s.
/// Every phase ω t is 0 there, so it is where a sweep's next speed picks up (its phases
/// continue from the same angles).
fn steady_state(model: &Model, speeds: &[f64]) -> Vec<f64> {
    let mut dynamics = RotorDynamics::new(model, speeds, 0.0);
    let n = dynamics.dimension();
    let options = options(n, dynamics.degrees_of_freedom());
    let mut state = vec![0.0; n];
    let cancel = AtomicBool::new(false);
    integrate(
        &mut dynamics,
        -12.0,
        &mut state,
        0.0,
        SampleGrid {
            start: 0.0,
            rate: RATE_HZ,
            count: 0,
        },
        &options,
        Hooks {
            on_sample: &mut |_, _, _| {},
            on_progress: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("integrates");
    state
}

/// The time after which `run` stays within `fraction` of the largest peak-to-peak amplitude
/// of `reference` over the four channels.
fn settled_after(run: &[[f64; 4]], reference: &[[f64; 4]], fraction: f64) -> f64 {
    let range = (0..4)
        .map(|c| {
            let (lo, hi) = reference
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                    (lo.min(s[c]), hi.max(s[c]))
                });
            hi - lo
        })
        .fold(0.0, f64::max);
    let last_bad = run
        .iter()
        .zip(reference)
        .rposition(|(a, b)| (0..4).any(|c| (a[c] - b[c]).abs() > fraction * range));
    last_bad.map_or(0.0, |k| (k + 1) as f64 / RATE_HZ)
}

fn main() {
    let system = preset("dual-rotor-rig").expect("preset");
    let model = Model::new(&system).expect("valid");
    let equilibrium = static_equilibrium(&model).expect("equilibrium");
    let rest = vec![0.0; equilibrium.positions.len()];
    println!(
        "static equilibrium: {} Newton iterations, {:.1e} N out of balance",
        equilibrium.iterations, equilibrium.residual
    );
    for (lp, hp, what) in [(2000.0, 3160.0, "with rub"), (1500.0, 2370.0, "no contact")] {
        let speeds = [lp, hp].map(|rpm: f64| rpm * std::f64::consts::TAU / 60.0);
        let reference = response(&model, &speeds, -12.0, &rest);
        let from_rest = response(&model, &speeds, 0.0, &rest);
        let from_equilibrium = response(&model, &speeds, 0.0, &equilibrium.positions);
        // A cascade's previous speed: one step of the 60-speed sweep of 1000–3200 rpm lower.
        let previous = [lp - SWEEP_STEP_RPM, hp - 1.58 * SWEEP_STEP_RPM]
            .map(|rpm: f64| rpm * std::f64::consts::TAU / 60.0);
        let mut warm = steady_state(&model, &previous);
        let from_previous = response_from(&model, &speeds, 0.0, &mut warm);
        println!(
            "lp {lp} rpm, hp {hp} rpm ({what}): transient needed, s (error below a fraction of the peak-to-peak response at nodes 5 and 7)"
        );
        println!("  accuracy   from rest   from equilibrium   saved   from the previous speed");
        for fraction in [0.1, 0.01, 0.001, 1e-4] {
            let a = settled_after(&from_rest, &reference, fraction);
            let b = settled_after(&from_equilibrium, &reference, fraction);
            let c = settled_after(&from_previous, &reference, fraction);
            let show = |t: f64| {
                if t >= SPAN {
                    format!("> {SPAN}")
                } else {
                    format!("{t:.3}")
                }
            };
            println!(
                "  {:>7}%   {:>9}   {:>16}   {:>5.3}   {:>9}",
                fraction * 100.0,
                show(a),
                show(b),
                a - b,
                show(c)
            );
        }
    }
}
