//! Which embedded pair is cheapest for the accuracy: `cargo bench --bench solvers`.
//!
//! For the preset with rub at two operating points (the paper's, lp 2000 rpm, and lp 2600
//! rpm, both at κ = 1.58; 2 s transient + 2 s record), each adaptive method runs at three
//! tolerance levels (rtol and both absolute tolerances scaled together from the defaults
//! 1e-6, 1e-11 m, 1e-8 m/s). Its accuracy is the worst relative difference of the N1, N2,
//! N2 − N1 and N1 + N2 amplitudes at nodes 5 and 7 (y) from a fixed-step RK4 run at 2 µs; its
//! cost is the wall time per simulated second (best of 3, one thread) and the right-hand-side
//! evaluations per simulated second.
//!
//! A fixed-step RK4 run at 1 µs against the 2 µs one tells how well a line is known at all;
//! Dormand–Prince with only the velocities' absolute tolerance loosened (×3, ×10) tells what
//! that tolerance buys.
//! Then what sets Dormand–Prince's step at the paper's point: the steps taken at rtol 1e-6,
//! 1e-7 and 1e-8; the spread of the step lengths in the record, far from the limiter and near
//! it; and the largest eigenvalue of the Jacobian (central differences) at a state in contact.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rotordiag::model::{Model, RotorDynamics, preset};
use rotordiag::simulation::{
    Channel, Direction, Progress, SimulationRequest, SimulationResult, simulate,
};
use rotordiag::solver::{
    DenseStep, Hooks, IntegratorOptions, Method, OdeSystem, SampleGrid, Tolerances, integrate,
};

fn request(lp_rpm: f64) -> SimulationRequest {
    let mut request = SimulationRequest::at_speeds(
        [("lp".to_owned(), lp_rpm), ("hp".to_owned(), 1.58 * lp_rpm)].into(),
    );
    request.channels = [5, 7]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    request
}

fn run(request: &SimulationRequest) -> (SimulationResult, f64) {
    let system = preset("dual-rotor-rig").expect("preset");
    let cancel = AtomicBool::new(false);
    let started = Instant::now();
    let result = simulate(
        &system,
        request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("simulates");
    (result, started.elapsed().as_secs_f64())
}

/// N1, N2, N2 − N1 and N1 + N2 amplitudes of both channels, m.
fn lines(result: &SimulationResult, lp_rpm: f64) -> Vec<f64> {
    let (n1, n2) = (lp_rpm / 60.0, 1.58 * lp_rpm / 60.0);
    let mut amplitudes = Vec::new();
    for channel in &result.channels {
        for frequency in [n1, n2, n2 - n1, n1 + n2] {
            let amplitude = channel
                .spectrum
                .peaks
                .iter()
                .filter(|p| (p.frequency_hz - frequency).abs() <= 0.2)
                .map(|p| p.amplitude)
                .fold(f64::NAN, f64::max);
            amplitudes.push(amplitude);
        }
    }
    amplitudes
}

/// The rotor model, recording each accepted step's start, length and the limiter node's
/// radius over the clearance.
struct StepLog<'m> {
    dynamics: RotorDynamics<'m>,
    body: usize,
    clearance: f64,
    steps: Vec<(f64, f64, f64)>,
}

impl OdeSystem for StepLog<'_> {
    fn dimension(&self) -> usize {
        self.dynamics.dimension()
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.dynamics.rhs(t, y, dydt);
    }
    fn locate_event(&self, step: &DenseStep) -> Option<f64> {
        self.dynamics.locate_event(step)
    }
    fn accept_step(&mut self, step: &DenseStep, theta_end: f64) -> bool {
        let (x, y) = (
            step.component(2 * self.body, 0.0),
            step.component(2 * self.body + 1, 0.0),
        );
        let radius = x.hypot(y) / self.clearance;
        self.steps.push((step.t0, step.h, radius));
        self.dynamics.accept_step(step, theta_end)
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p) as usize]
}

/// What sets the step at the paper's point (see the module's comment).
fn what_sets_the_step() {
    let base = request(2000.0);
    for rtol in [1e-6, 1e-7, 1e-8] {
        let mut request = base.clone();
        request.solver.rtol = rtol;
        let (result, _) = run(&request);
        println!(
            "  Dormand-Prince, rtol {rtol:e}: {} accepted steps in 4 s",
            result.solver.accepted_steps
        );
    }
    let system = preset("dual-rotor-rig").expect("preset");
    let model = Model::new(&system).expect("valid");
    let speeds = model.rotor_speeds(&base.speeds_rpm).expect("speeds");
    let body = model.node_body(7).expect("node 7");
    let mut log = StepLog {
        dynamics: RotorDynamics::new(&model, &speeds, base.transient_time),
        body,
        clearance: system.rubs[0].clearance,
        steps: Vec::new(),
    };
    let n = log.dimension();
    let settings = &base.solver;
    let options = IntegratorOptions {
        method: Method::DormandPrince,
        tolerances: Tolerances {
            rtol: settings.rtol,
            atol: (0..n)
                .map(|i| {
                    if i < n / 2 {
                        settings.atol_displacement
                    } else {
                        settings.atol_velocity
                    }
                })
                .collect(),
        },
        max_step: settings.max_step,
        fixed_step: settings.fixed_step,
        max_steps: settings.max_steps,
        divergence_bound: 1e3,
    };
    let cancel = AtomicBool::new(false);
    let mut state = vec![0.0; n];
    let grid = SampleGrid {
        start: 0.0,
        rate: 1.0,
        count: 0,
    };
    let hooks = Hooks {
        on_sample: &mut |_, _, _| {},
        on_progress: &mut |_| {},
        cancel: &cancel,
    };
    let end = base.transient_time + base.record_time;
    integrate(&mut log, 0.0, &mut state, end, grid, &options, hooks).expect("integrates");
    let record: Vec<_> = log
        .steps
        .iter()
        .filter(|s| s.0 >= base.transient_time)
        .collect();
    let sorted = |keep: &dyn Fn(f64) -> bool| {
        let mut h: Vec<f64> = record.iter().filter(|s| keep(s.2)).map(|s| s.1).collect();
        h.sort_by(f64::total_cmp);
        h
    };
    let all = sorted(&|_| true);
    let (far, near) = (sorted(&|r| r < 0.8), sorted(&|r| r > 0.9));
    println!(
        "  record steps: p10 {:.0} µs, p50 {:.0} µs, p90 {:.0} µs; median {:.0} µs far from the limiter (r < 0.8 δ, {} steps), {:.0} µs near it (r > 0.9 δ, {} steps)",
        percentile(&all, 0.1) * 1e6,
        percentile(&all, 0.5) * 1e6,
        percentile(&all, 0.9) * 1e6,
        percentile(&far, 0.5) * 1e6,
        far.len(),
        percentile(&near, 0.5) * 1e6,
        near.len()
    );
    println!(
        "  largest |λ| of the Jacobian at the last state: {:.0} rad/s",
        largest_eigenvalue(&log.dynamics, &state)
    );
}

/// The largest modulus of the eigenvalues of ∂f/∂y at `state` (central differences).
fn largest_eigenvalue(dynamics: &RotorDynamics, state: &[f64]) -> f64 {
    let n = state.len();
    let mut jacobian = nalgebra::DMatrix::<f64>::zeros(n, n);
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let delta = if i < n / 2 { 1e-9 } else { 1e-6 };
        let mut y = state.to_vec();
        y[i] += delta;
        dynamics.rhs(0.0, &y, &mut plus);
        y[i] -= 2.0 * delta;
        dynamics.rhs(0.0, &y, &mut minus);
        for r in 0..n {
            jacobian[(r, i)] = (plus[r] - minus[r]) / (2.0 * delta);
        }
    }
    jacobian
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max)
}

/// The largest relative difference of `lines` from `expected`.
fn worst_difference(lines: &[f64], expected: &[f64]) -> f64 {
    lines
        .iter()
        .zip(expected)
        .map(|(a, b)| (a / b - 1.0).abs())
        .fold(0.0, f64::max)
}

fn main() {
    let methods = [
        ("Dormand-Prince 5(4)", Method::DormandPrince),
        ("Tsitouras 5(4)", Method::Tsitouras),
        ("Verner 6(5)", Method::Verner),
        ("DOP853", Method::Dop853),
    ];
    for lp_rpm in [2000.0, 2600.0] {
        let base = request(lp_rpm);
        let simulated = base.transient_time + base.record_time;
        let mut reference = base.clone();
        reference.solver.method = Method::Rk4;
        reference.solver.fixed_step = 2e-6;
        let (reference, _) = run(&reference);
        let expected = lines(&reference, lp_rpm);
        println!(
            "lp {lp_rpm} rpm, hp {} rpm, with rub ({} impacts in the RK4 record):",
            1.58 * lp_rpm,
            reference.rub[0].impacts
        );
        println!(
            "  {:<20} {:>6} {:>12} {:>14} {:>12}",
            "method", "scale", "worst line", "evaluations/s", "ms per s"
        );
        // The reference against itself at half the step: how well a line is known at all.
        let mut finer = base.clone();
        finer.solver.method = Method::Rk4;
        finer.solver.fixed_step = 1e-6;
        let (finer, wall) = run(&finer);
        println!(
            "  {:<20} {:>6} {:>11.4}% {:>14.0} {:>12.1}",
            "RK4 at 1 µs",
            "-",
            100.0 * worst_difference(&lines(&finer, lp_rpm), &expected),
            finer.solver.rhs_evaluations as f64 / simulated,
            wall * 1e3 / simulated
        );
        for (name, method) in methods {
            for scale in [10.0, 1.0, 0.1] {
                let mut request = base.clone();
                request.solver.method = method;
                request.solver.rtol *= scale;
                request.solver.atol_displacement *= scale;
                request.solver.atol_velocity *= scale;
                let mut best = f64::INFINITY;
                let mut last = None;
                for _ in 0..3 {
                    let (result, wall) = run(&request);
                    best = best.min(wall);
                    last = Some(result);
                }
                let result = last.expect("ran");
                let worst = worst_difference(&lines(&result, lp_rpm), &expected);
                println!(
                    "  {name:<20} {scale:>6} {:>11.4}% {:>14.0} {:>12.1}",
                    100.0 * worst,
                    result.solver.rhs_evaluations as f64 / simulated,
                    best * 1e3 / simulated
                );
            }
        }
        // The velocities' absolute tolerance alone: it is what sets the step (see docs/performance.md, "Which integrator").
        for scale in [3.0, 10.0] {
            let mut request = base.clone();
            request.solver.atol_velocity *= scale;
            let (result, wall) = run(&request);
            println!(
                "  {:<20} {:>6} {:>11.4}% {:>14.0} {:>12.1}",
                format!("DP5, atol_velocity ×{scale}"),
                "-",
                100.0 * worst_difference(&lines(&result, lp_rpm), &expected),
                result.solver.rhs_evaluations as f64 / simulated,
                wall * 1e3 / simulated
            );
        }
    }
    println!("what sets Dormand-Prince's step at lp 2000 rpm:");
    what_sets_the_step();
}
