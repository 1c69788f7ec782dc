//! The integrators on problems with known solutions, their failure modes, and their hooks.

use std::sync::atomic::{AtomicBool, Ordering};

use rotordiag::solver::tableau::{self, Tableau};
use rotordiag::solver::{
    DenseStep, Hooks, IntegratorOptions, Method, OdeSystem, SampleGrid, SolverError,
    SolverStatistics, StopReason, Tolerances, integrate,
};

/// x'' = −ω² x with x(0) = 1, x'(0) = 0: x = cos ω t.
struct Oscillator {
    omega: f64,
}

impl OdeSystem for Oscillator {
    fn dimension(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[1];
        dydt[1] = -self.omega * self.omega * y[0];
    }
}

/// y' = y², y(0) = 1: y = 1 / (1 − t), which blows up at t = 1.
struct BlowUp;

impl OdeSystem for BlowUp {
    fn dimension(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[0] * y[0];
    }
}

/// y' = 1 from 0, with an event where y crosses 0.5; records where accepted steps end.
#[derive(Default)]
struct Ramp {
    step_ends: Vec<f64>,
}

impl OdeSystem for Ramp {
    fn dimension(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, _y: &[f64], dydt: &mut [f64]) {
        dydt[0] = 1.0;
    }
    fn locate_event(&self, step: &DenseStep) -> Option<f64> {
        let (y0, y1) = (step.component(0, 0.0), step.component(0, 1.0));
        (y0 < 0.5 && y1 > 0.5).then(|| (0.5 - y0) / (y1 - y0))
    }
    fn accept_step(&mut self, step: &DenseStep, theta_end: f64) -> bool {
        self.step_ends.push(step.time(theta_end));
        false
    }
}

/// Every method: the four embedded pairs and the fixed-step reference.
const METHODS: [Method; 5] = [
    Method::DormandPrince,
    Method::Tsitouras,
    Method::Verner,
    Method::Dop853,
    Method::Rk4,
];

fn options(method: Method, rtol: f64) -> IntegratorOptions {
    IntegratorOptions {
        method,
        tolerances: Tolerances {
            rtol,
            atol: vec![rtol; 2],
        },
        max_step: 0.1,
        fixed_step: 1e-3,
        max_steps: 10_000_000,
        divergence_bound: 1e6,
    }
}

/// Runs `system` from `y0` over [0, t_end], sampling `count` points at `rate`; returns the
/// samples of component 0 and the statistics.
fn solve(
    system: &mut dyn OdeSystem,
    y0: &[f64],
    t_end: f64,
    rate: f64,
    options: &IntegratorOptions,
    cancel: &AtomicBool,
) -> (Vec<f64>, Vec<f64>, Result<SolverStatistics, SolverError>) {
    let mut samples = Vec::new();
    let mut progress = Vec::new();
    let mut state = y0.to_vec();
    let count = (t_end * rate) as usize;
    let result = integrate(
        system,
        0.0,
        &mut state,
        t_end,
        SampleGrid {
            start: 0.0,
            rate,
            count,
        },
        options,
        Hooks {
            on_sample: &mut |_, step, theta| samples.push(step.component(0, theta)),
            on_progress: &mut |f| progress.push(f),
            cancel,
        },
    );
    (samples, progress, result)
}

#[test]
fn dense_output_follows_the_exact_oscillation() {
    let omega = std::f64::consts::TAU * 7.0;
    for (method, rtol, tolerance) in [
        (Method::DormandPrince, 1e-6, 2e-5),
        (Method::DormandPrince, 1e-9, 2e-8),
        (Method::Tsitouras, 1e-6, 2e-5),
        (Method::Tsitouras, 1e-9, 2e-8),
        (Method::Verner, 1e-6, 2e-5),
        (Method::Verner, 1e-9, 2e-8),
        (Method::Dop853, 1e-6, 2e-5),
        (Method::Dop853, 1e-9, 2e-8),
        // RK4's global error at h = 1 ms: about T ω⁵ h⁴ / 120 = 2.8e-6.
        (Method::Rk4, 1.0, 5e-6),
    ] {
        let cancel = AtomicBool::new(false);
        let rate = 997.0;
        let (samples, _, result) = solve(
            &mut Oscillator { omega },
            &[1.0, 0.0],
            2.0,
            rate,
            &options(method, rtol),
            &cancel,
        );
        result.expect("integrates");
        assert_eq!(samples.len(), 1994);
        let worst = samples
            .iter()
            .enumerate()
            .map(|(k, x)| (x - (omega * k as f64 / rate).cos()).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < tolerance,
            "{method:?} rtol {rtol}: worst error {worst:e}"
        );
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    let omega = std::f64::consts::TAU;
    let error_at = |step: f64| {
        let mut o = options(Method::Rk4, 1.0);
        o.fixed_step = step;
        let cancel = AtomicBool::new(false);
        let (samples, _, result) = solve(
            &mut Oscillator { omega },
            &[1.0, 0.0],
            1.0,
            10.0,
            &o,
            &cancel,
        );
        result.expect("integrates");
        (samples[7] - (omega * 0.7).cos()).abs()
    };
    let ratio = error_at(1e-2) / error_at(5e-3);
    assert!(
        (13.0..19.0).contains(&ratio),
        "error ratio {ratio} for a halved step, 16 expected"
    );
}

#[test]
fn a_blow_up_is_an_error_not_nan() {
    for method in METHODS {
        let cancel = AtomicBool::new(false);
        let (samples, _, result) = solve(
            &mut BlowUp,
            &[1.0],
            2.0,
            100.0,
            &options(method, 1e-6),
            &cancel,
        );
        match result {
            Err(SolverError {
                reason: StopReason::Diverged { t, .. } | StopReason::StepSizeTooSmall { t, .. },
                ..
            }) => {
                // The fixed step (1 ms) may pass the singularity by a step.
                assert!(t < 1.0 + 2e-3, "{method:?} stopped at t = {t}")
            }
            other => panic!("{method:?}: expected a blow-up error, got {other:?}"),
        }
        assert!(
            samples.iter().all(|x| x.is_finite()),
            "{method:?} delivered a NaN"
        );
        assert!(samples.len() <= 101, "{method:?} sampled past the blow-up");
    }
}

#[test]
fn a_set_cancel_flag_stops_the_run() {
    let cancel = AtomicBool::new(true);
    let (_, _, result) = solve(
        &mut Oscillator { omega: 1.0 },
        &[1.0, 0.0],
        10.0,
        10.0,
        &options(Method::DormandPrince, 1e-6),
        &cancel,
    );
    let error = result.unwrap_err();
    assert_eq!(error.reason, StopReason::Cancelled { t: 0.0 });
    assert_eq!(error.statistics.accepted_steps, 0);
    cancel.store(false, Ordering::Relaxed);
}

#[test]
fn the_step_budget_is_enforced() {
    let mut o = options(Method::DormandPrince, 1e-10);
    o.max_steps = 50;
    let cancel = AtomicBool::new(false);
    let (_, _, result) = solve(
        &mut Oscillator { omega: 100.0 },
        &[1.0, 0.0],
        10.0,
        1.0,
        &o,
        &cancel,
    );
    let error = result.unwrap_err();
    assert!(
        matches!(error.reason, StopReason::TooManySteps { steps: 50, .. }),
        "{error:?}"
    );
    let steps = error.statistics.accepted_steps + error.statistics.rejected_steps;
    assert_eq!(steps, 50, "the statistics count the steps up to the stop");
}

#[test]
fn progress_rises_to_one() {
    let cancel = AtomicBool::new(false);
    let (_, progress, result) = solve(
        &mut Oscillator { omega: 30.0 },
        &[1.0, 0.0],
        3.0,
        10.0,
        &options(Method::DormandPrince, 1e-8),
        &cancel,
    );
    let stats = result.expect("integrates");
    assert!(progress.len() >= 10, "{progress:?}");
    assert!(progress.windows(2).all(|w| w[0] < w[1]), "{progress:?}");
    assert_eq!(progress.last(), Some(&1.0));
    assert!(stats.accepted_steps > 0 && stats.rhs_evaluations > 6 * stats.accepted_steps);
}

#[test]
fn a_step_is_cut_at_a_located_event() {
    for method in [Method::DormandPrince, Method::Rk4] {
        let mut ramp = Ramp::default();
        let cancel = AtomicBool::new(false);
        let mut o = options(method, 1e-6);
        o.fixed_step = 0.3;
        let (samples, _, result) = solve(&mut ramp, &[0.0], 1.0, 10.0, &o, &cancel);
        let stats = result.expect("integrates");
        assert_eq!(stats.events, 1, "{method:?}");
        assert!(
            ramp.step_ends.iter().any(|t| (t - 0.5).abs() < 1e-12),
            "{method:?}: {:?}",
            ramp.step_ends
        );
        // The samples are untouched by the cut.
        for (k, y) in samples.iter().enumerate() {
            assert!(
                (y - k as f64 / 10.0).abs() < 1e-12,
                "{method:?}: {samples:?}"
            );
        }
    }
}

/// The four embedded pairs, by name.
fn tableaux() -> [(&'static str, &'static Tableau, usize); 4] {
    [
        ("Dormand-Prince", &tableau::DORMAND_PRINCE, 5),
        ("Tsitouras", &tableau::TSITOURAS, 5),
        ("Verner", &tableau::VERNER, 6),
        ("DOP853", &tableau::DOP853, 8),
    ]
}

/// Σ_i b_i Π… for the trees of order ≤ 4, and the quadrature conditions Σ b c^(q−1) = 1/q
/// up to the method's order: the coefficients as typed satisfy the order conditions.
#[test]
fn every_pair_satisfies_its_order_conditions() {
    for (name, t, order) in tableaux() {
        let s = t.stages;
        let (b, c) = (t.weights(), &t.c[..s]);
        let a = |i: usize, j: usize| t.a[i].get(j).copied().unwrap_or(0.0);
        for i in 0..t.total_stages() {
            let row: f64 = t.a[i].iter().sum();
            assert!(
                (row - t.c[i]).abs() < 1e-12,
                "{name}: row {i} sums to {row}"
            );
        }
        for q in 1..=order {
            let sum: f64 = (0..s).map(|i| b[i] * c[i].powi(q as i32 - 1)).sum();
            let want = 1.0 / q as f64;
            assert!(
                (sum - want).abs() < 1e-12,
                "{name}: Σ b c^{} = {sum}",
                q - 1
            );
        }
        let ac = |i: usize| (0..i).map(|j| a(i, j) * c[j]).sum::<f64>();
        let ac2 = |i: usize| (0..i).map(|j| a(i, j) * c[j] * c[j]).sum::<f64>();
        let aac = |i: usize| (0..i).map(|j| a(i, j) * ac(j)).sum::<f64>();
        let trees: [(&str, f64, f64); 4] = [
            ("Σ b a c", (0..s).map(|i| b[i] * ac(i)).sum(), 1.0 / 6.0),
            (
                "Σ b c a c",
                (0..s).map(|i| b[i] * c[i] * ac(i)).sum(),
                1.0 / 8.0,
            ),
            ("Σ b a c²", (0..s).map(|i| b[i] * ac2(i)).sum(), 1.0 / 12.0),
            ("Σ b a a c", (0..s).map(|i| b[i] * aac(i)).sum(), 1.0 / 24.0),
        ];
        for (tree, sum, want) in trees {
            assert!(
                (sum - want).abs() < 1e-12,
                "{name}: {tree} = {sum}, {want} wanted"
            );
        }
        // The embedded solution is consistent too: the error weights sum to 0.
        let error: f64 = t.error.iter().sum();
        assert!(error.abs() < 1e-12, "{name}: error weights sum to {error}");
    }
}

/// The dense output starts at y_n with slope f(y_n) and ends at the step's solution.
#[test]
fn every_dense_output_joins_the_steps() {
    for (name, t, _) in tableaux() {
        for (power, row) in t.dense.iter().enumerate() {
            let stages = row.len();
            assert_eq!(
                stages,
                t.total_stages(),
                "{name}: θ^{} weighs every stage",
                power + 1
            );
        }
        for i in 0..t.total_stages() {
            let slope = t.dense[0][i];
            let want = if i == 0 { 1.0 } else { 0.0 };
            assert!(
                (slope - want).abs() < 1e-12,
                "{name}: stage {i} slope {slope}"
            );
            let at_end: f64 = t.dense.iter().map(|row| row[i]).sum();
            let weight = t.weights().get(i).copied().unwrap_or(0.0);
            assert!(
                (at_end - weight).abs() < 1e-10,
                "{name}: stage {i} weighs {at_end} at θ = 1, b = {weight}"
            );
        }
    }
}

/// A point on an eccentric orbit in the plane, (x, y, vx, vy), under a centre-seeking force
/// that grows with the distance (so the stages differ), checking at every accepted step that
/// [`DenseStep::norm_bound`] bounds the dense output's distance from the origin.
struct Orbit {
    /// Largest sampled radius less the bound, over the steps (never above 0 if it holds).
    worst_excess: std::cell::Cell<f64>,
    /// Largest bound over the sampled radius, over the steps (how loose the bound is).
    loosest: std::cell::Cell<f64>,
}

impl OdeSystem for Orbit {
    fn dimension(&self) -> usize {
        4
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        // Round a centre at (2, 0), so that the path bends away from the origin on the near
        // side of its orbit: there the radius grows faster than along the tangent.
        let (x, y_) = (y[0] - 2.0, y[1]);
        let pull = 1.0 + 0.5 * (x * x + y_ * y_);
        dydt[..2].copy_from_slice(&y[2..]);
        dydt[2] = -pull * x;
        dydt[3] = -pull * y_;
    }
    fn locate_event(&self, step: &DenseStep) -> Option<f64> {
        let bound = step.norm_bound([0, 1]);
        let largest = (0..=200)
            .map(|s| {
                let theta = f64::from(s) / 200.0;
                step.component(0, theta).hypot(step.component(1, theta))
            })
            .fold(0.0, f64::max);
        self.worst_excess
            .set(self.worst_excess.get().max(largest - bound));
        self.loosest.set(self.loosest.get().max(bound / largest));
        None
    }
}

#[test]
fn the_norm_bound_holds_over_every_step_and_is_tight_for_short_ones() {
    for method in METHODS {
        let mut orbit = Orbit {
            worst_excess: 0.0.into(),
            loosest: 0.0.into(),
        };
        let cancel = AtomicBool::new(false);
        let mut o = options(method, 1e-8);
        o.tolerances.atol = vec![1e-8; 4];
        o.max_step = 0.02;
        o.fixed_step = 0.01;
        let (_, _, result) = solve(&mut orbit, &[1.0, 0.0, 0.0, 1.4], 10.0, 1.0, &o, &cancel);
        result.expect("integrates");
        // The bound never falls below the radius it bounds, and for steps of at most 0.02
        // (of a period about 4) it is within 5% of it (seen: 0.01–1.3%). Verner's dense
        // weights reach 176 and cancel between its stages at c = 0.9995 and 1, which the
        // bound, term by term, cannot see (seen: 41%).
        let loosest = if method == Method::Verner { 1.5 } else { 1.05 };
        assert!(
            orbit.worst_excess.get() <= 0.0,
            "{method:?}: radius above the bound by {}",
            orbit.worst_excess.get()
        );
        assert!(
            orbit.loosest.get() < loosest,
            "{method:?}: bound {} times the radius",
            orbit.loosest.get()
        );
    }
}
