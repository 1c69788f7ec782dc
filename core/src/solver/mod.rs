//! Time integration of first-order systems y' = f(t, y) with discrete state.
//!
//! The methods share one driver interface, [`integrate`]:
//!
//! - Embedded explicit Runge–Kutta pairs with Hairer's PI step-size controller and their dense
//!   output, one loop for every [`tableau::Tableau`]: [`Method::DormandPrince`] 5(4) (Hairer,
//!   Nørsett & Wanner, *Solving ODEs I*, §II.4–II.6, code `DOPRI5`; the default),
//!   [`Method::Tsitouras`] 5(4), [`Method::Verner`] 6(5) and [`Method::Dop853`]. `cargo bench
//!   --bench solvers` compares their cost for the accuracy on the rotor model.
//! - [`Method::Rk4`]: the classical fixed-step Runge–Kutta method, kept as a slow reference;
//!   its dense output is the cubic Hermite interpolant of each step.
//!
//! The response is sampled on a uniform grid through the dense output, so the step size never
//! depends on the sample rate. A system may carry discrete state (the rub limiter's impact
//! speed): it may ask for an accepted step to be cut short at an event that it locates on the
//! dense output, and it is told of every accepted step, so that its discrete state changes only
//! between steps.

#![warn(missing_docs)]

mod explicit;
// The stage loops index several vectors in step; zipped iterators would only hide that.
#[allow(clippy::needless_range_loop)]
mod rk4;
pub mod tableau;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use tableau::Tableau;

/// Whether this CPU runs the AVX2 + FMA builds of the hot loops (the integrator's and the
/// rotor model's right-hand side); a plain build runs elsewhere.
pub fn wide_lanes() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// A first-order system y' = f(t, y), with optional discrete state updated between steps.
pub trait OdeSystem {
    /// Length of the state vector.
    fn dimension(&self) -> usize;

    /// Writes f(t, y) into `dydt`. Must not allocate: it is the hot loop.
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]);

    /// The first fraction θ in (0, 1) of an accepted step at which the discrete state must
    /// change, if any. The driver then accepts the step only up to θ.
    fn locate_event(&self, _step: &DenseStep) -> Option<f64> {
        None
    }

    /// Told of each accepted step, which ends at fraction `theta_end` of `step` (1 unless the
    /// step was cut at an event). Returns whether the discrete state changed, so that f at the
    /// step's end must be evaluated again.
    fn accept_step(&mut self, _step: &DenseStep, _theta_end: f64) -> bool {
        false
    }
}

/// Most vectors a dense output combines (DOP853: 12 stages, the solution's and 3 extra).
const MAX_VECTORS: usize = 16;
/// Highest degree of a dense output (DOP853's 7).
const MAX_DEGREE: usize = 7;

/// The dense output of one step from `t0` to `t0 + h`, a polynomial in θ kept as the vectors
/// it combines: y(t0 + θh) = y0 + h Σ_p θ^(p+1) Σ_j W_pj v_j, with v_j a Runge–Kutta pair's
/// stages (W its dense-output rows) or RK4's end slopes and mean slope (W the cubic Hermite
/// interpolant). A component is formed only when asked for: a step's events and samples need
/// a few of them, never the whole state.
#[derive(Debug, Clone)]
pub struct DenseStep {
    /// The step's start time, s.
    pub t0: f64,
    /// The step's length, s (up to an event that cut it).
    pub h: f64,
    /// y0, the state at the step's start.
    start: Vec<f64>,
    /// The state at the step's end: its solution, or where an event cut it.
    end: Vec<f64>,
    /// v_j, each of the state's dimension.
    vectors: Vec<Vec<f64>>,
    /// Row p: each vector's weight W_pj in the term in θ^(p+1).
    weights: &'static [&'static [f64]],
    /// Bounds on the weights over the step, if the interpolant is consistent.
    departure_weights: Option<DepartureWeights>,
}

/// The cubic Hermite interpolant of (y0, f0) and (y1, f1) over the vectors (f0, f1, d) with
/// d = (y1 − y0)/h: y0 + h [θ f0 + θ² (3d − 2f0 − f1) + θ³ (f0 + f1 − 2d)].
static HERMITE: [&[f64]; 3] = [&[1.0, 0.0, 0.0], &[-2.0, -1.0, 3.0], &[1.0, 1.0, -2.0]];

impl DenseStep {
    fn new(dimension: usize, vectors: usize, weights: &'static [&'static [f64]]) -> Self {
        assert!(vectors <= MAX_VECTORS && weights.len() <= MAX_DEGREE);
        assert!(
            weights.iter().all(|row| row.len() == vectors),
            "a weight per vector"
        );
        Self {
            t0: 0.0,
            h: 0.0,
            start: vec![0.0; dimension],
            end: vec![0.0; dimension],
            vectors: vec![vec![0.0; dimension]; vectors],
            weights,
            departure_weights: DepartureWeights::of(weights),
        }
    }

    /// Sets the step up as the cubic Hermite interpolant of (y0, f0) and (y1, f1).
    fn set_hermite(&mut self, t0: f64, h: f64, y0: &[f64], f0: &[f64], y1: &[f64], f1: &[f64]) {
        debug_assert_eq!(self.vectors.len(), 3);
        self.t0 = t0;
        self.h = h;
        self.start.copy_from_slice(y0);
        self.end.copy_from_slice(y1);
        self.vectors[0].copy_from_slice(f0);
        self.vectors[1].copy_from_slice(f1);
        for ((d, a), b) in self.vectors[2].iter_mut().zip(y0).zip(y1) {
            *d = (b - a) / h;
        }
    }

    /// The output at fraction `theta` of the step, its weights formed once for every
    /// component asked for there.
    pub fn at(&self, theta: f64) -> DensePoint<'_> {
        let mut weights = [0.0; MAX_VECTORS];
        let count = self.vectors.len();
        // Horner over the powers: each vector's weight is h Σ_p W_pj θ^(p+1).
        for row in self.weights.iter().rev() {
            for (b, w) in weights[..count].iter_mut().zip(*row) {
                *b += w;
            }
            for b in &mut weights[..count] {
                *b *= theta;
            }
        }
        for b in &mut weights[..count] {
            *b *= self.h;
        }
        DensePoint {
            step: self,
            weights,
        }
    }

    /// Components `indices` as polynomials in θ, formed once for many values of θ (an
    /// event's search), in one pass over the stages.
    pub fn polynomials<const K: usize>(&self, indices: [usize; K]) -> [Polynomial; K] {
        let degree = self.weights.len();
        let mut coefficients = [[0.0; MAX_DEGREE + 1]; K];
        for (c, &i) in coefficients.iter_mut().zip(&indices) {
            c[0] = self.start[i];
        }
        for (j, vector) in self.vectors.iter().enumerate() {
            let v = indices.map(|i| self.h * vector[i]);
            for (p, row) in self.weights.iter().enumerate() {
                for (c, v) in coefficients.iter_mut().zip(v) {
                    c[p + 1] += row[j] * v;
                }
            }
        }
        coefficients.map(|coefficients| Polynomial {
            coefficients,
            degree,
        })
    }

    /// An upper bound on the Euclidean norm of components `indices` at every θ of the step,
    /// without forming their polynomials. A consistent interpolant is the line
    /// y0 + θ h v_0 plus h Σ_j b_j(θ) (v_j − v_0): the line's norm is largest at an end, and
    /// the rest is at most h Σ_j max|b_j| |v_j − v_0|, which is small where the vectors
    /// change little within the step. Infinite for an interpolant that is not consistent.
    pub fn norm_bound<const K: usize>(&self, indices: [usize; K]) -> f64 {
        let Some(bounds) = &self.departure_weights else {
            return f64::INFINITY;
        };
        let first = &self.vectors[0];
        let norm = |v: [f64; K]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let line_start = norm(indices.map(|i| self.start[i]));
        let line_end = norm(indices.map(|i| self.start[i] + self.h * first[i]));
        let departure: f64 = self.vectors[1..]
            .iter()
            .zip(&bounds.vectors[1..])
            .map(|(v, b)| b * norm(indices.map(|i| v[i] - first[i])))
            .sum();
        let rounding = bounds.inconsistency * norm(indices.map(|i| first[i]));
        let bound = line_start.max(line_end) + self.h.abs() * (departure + rounding);
        // Room for the rounding of the polynomial's own evaluation.
        bound * (1.0 + 1e-9)
    }

    /// The state at the step's end: its solution, or the state where an event cut it short.
    pub fn end(&self) -> &[f64] {
        &self.end
    }

    /// Component `i` of the state at fraction `theta` of the step.
    pub fn component(&self, i: usize, theta: f64) -> f64 {
        self.at(theta).component(i)
    }

    /// The whole state at fraction `theta` of the step.
    pub fn state(&self, theta: f64, out: &mut [f64]) {
        self.at(theta).state(out);
    }

    /// Time at fraction `theta` of the step.
    pub fn time(&self, theta: f64) -> f64 {
        self.t0 + theta * self.h
    }
}

/// Bounds on the weights of a dense output over θ in [0, 1], for [`DenseStep::norm_bound`].
#[derive(Debug, Clone, Copy)]
struct DepartureWeights {
    /// For each vector j, a bound on |b_j(θ)| = |Σ_p W_pj θ^(p+1)|: the largest of 1 024
    /// samples plus half a sample's spacing times a bound on |b_j'|.
    vectors: [f64; MAX_VECTORS],
    /// Σ_p |Σ_j W_pj − [p = 0]|: how far the rounded weights are from consistent
    /// (Σ_j b_j(θ) = θ), a bound on |Σ_j b_j(θ) − θ|.
    inconsistency: f64,
}

impl DepartureWeights {
    /// The bounds, or none for weights that are not consistent to 1e-9.
    fn of(weights: &[&[f64]]) -> Option<Self> {
        const SAMPLES: usize = 1024;
        let count = weights.first().map_or(0, |row| row.len());
        let inconsistency: f64 = weights
            .iter()
            .enumerate()
            .map(|(p, row)| (row.iter().sum::<f64>() - if p == 0 { 1.0 } else { 0.0 }).abs())
            .sum();
        if inconsistency > 1e-9 {
            return None;
        }
        let mut vectors = [0.0; MAX_VECTORS];
        for (j, bound) in vectors[..count].iter_mut().enumerate() {
            let b = |theta: f64| {
                weights
                    .iter()
                    .rev()
                    .fold(0.0, |value, row| (value + row[j]) * theta)
            };
            let slope: f64 = weights
                .iter()
                .enumerate()
                .map(|(p, row)| (p + 1) as f64 * row[j].abs())
                .sum();
            let largest = (0..=SAMPLES)
                .map(|s| b(s as f64 / SAMPLES as f64).abs())
                .fold(0.0, f64::max);
            *bound = largest + 0.5 * slope / SAMPLES as f64;
        }
        Some(Self {
            vectors,
            inconsistency,
        })
    }
}

/// A step's dense output at one θ.
pub struct DensePoint<'a> {
    step: &'a DenseStep,
    /// h Σ_p W_pj θ^(p+1) for each vector j.
    weights: [f64; MAX_VECTORS],
}

impl DensePoint<'_> {
    /// Component `i` of the state here.
    #[inline]
    pub fn component(&self, i: usize) -> f64 {
        let step = self.step;
        let sum: f64 = step
            .vectors
            .iter()
            .zip(&self.weights)
            .map(|(v, b)| b * v[i])
            .sum();
        step.start[i] + sum
    }

    /// The whole state here.
    pub fn state(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.step.start);
        for (v, b) in self.step.vectors.iter().zip(&self.weights) {
            for (y, x) in out.iter_mut().zip(v) {
                *y += b * x;
            }
        }
    }
}

/// One component of a step's dense output as a polynomial in θ.
#[derive(Debug, Clone, Copy)]
pub struct Polynomial {
    coefficients: [f64; MAX_DEGREE + 1],
    degree: usize,
}

impl Polynomial {
    /// The value at `theta`.
    #[inline]
    pub fn at(&self, theta: f64) -> f64 {
        self.coefficients[..=self.degree]
            .iter()
            .rev()
            .fold(0.0, |value, c| value * theta + c)
    }
}

/// Which integration method to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Adaptive Dormand–Prince 5(4) with dense output.
    #[default]
    DormandPrince,
    /// Adaptive Tsitouras 5(4) with its dense output.
    Tsitouras,
    /// Adaptive Verner 6(5) ("most efficient") with a 5th-order dense output.
    Verner,
    /// Adaptive DOP853, 8th order with 5th- and 3rd-order error estimates, 7th-order dense
    /// output.
    Dop853,
    /// Fixed-step classical RK4, the reference.
    Rk4,
}

impl Method {
    /// Right-hand-side evaluations per accepted step (first same as last, dense output
    /// included).
    pub fn evaluations_per_step(self) -> f64 {
        self.tableau().map_or(4.0, |t| (t.stages + t.extra) as f64)
    }

    /// Order of the adaptive method's error estimate; none for the fixed-step reference.
    pub fn error_order(self) -> Option<u32> {
        self.tableau().map(|t| t.error_order)
    }

    /// The tableau of an adaptive method; none for the fixed-step reference.
    fn tableau(self) -> Option<&'static Tableau> {
        match self {
            Self::DormandPrince => Some(&tableau::DORMAND_PRINCE),
            Self::Tsitouras => Some(&tableau::TSITOURAS),
            Self::Verner => Some(&tableau::VERNER),
            Self::Dop853 => Some(&tableau::DOP853),
            Self::Rk4 => None,
        }
    }
}

/// Integration settings. Error control (Dormand–Prince) keeps each step's local error e_i
/// within `atol_i + rtol · max(|y_i|)` in the root-mean-square norm.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance of each state component, in its own units.
    pub atol: Vec<f64>,
}

/// Integration settings common to both methods.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegratorOptions {
    /// The integrator.
    pub method: Method,
    /// The error control's relative and absolute tolerances (the adaptive methods).
    pub tolerances: Tolerances,
    /// Largest step, s (Dormand–Prince).
    pub max_step: f64,
    /// Step of the fixed-step method, s.
    pub fixed_step: f64,
    /// Largest number of steps (accepted and rejected) before giving up.
    pub max_steps: u64,
    /// A state component larger than this in magnitude counts as blown up.
    pub divergence_bound: f64,
}

/// A uniform sampling grid: `count` samples at `start + k / rate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleGrid {
    /// The first sample's time, s.
    pub start: f64,
    /// Samples per second, Hz.
    pub rate: f64,
    /// How many samples.
    pub count: usize,
}

impl SampleGrid {
    /// The time of sample `k`, s.
    pub fn time(&self, k: usize) -> f64 {
        self.start + k as f64 / self.rate
    }
}

/// What the integrator did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SolverStatistics {
    /// Steps accepted.
    pub accepted_steps: u64,
    /// Steps rejected by the error control and tried again smaller.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Steps cut short at a located event.
    pub events: u64,
    /// Wall time of the integration, s.
    pub wall_seconds: f64,
}

/// Why an integration stopped before its end time, with what the integrator had done by then.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{reason}")]
pub struct SolverError {
    /// What stopped it.
    pub reason: StopReason,
    /// Steps, rejections and right-hand-side evaluations up to the stop.
    pub statistics: SolverStatistics,
}

impl SolverError {
    /// Whether the run stopped because it was cancelled.
    pub fn is_cancelled(&self) -> bool {
        matches!(self.reason, StopReason::Cancelled { .. })
    }
}

/// What stopped an integration before its end time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StopReason {
    /// The error control shrank the step below what time can resolve at `t` (s); `h` is the
    /// last step tried, s.
    #[error(
        "step size collapsed to {h:e} s at t = {t} s (the problem is too stiff or discontinuous for the tolerances)"
    )]
    StepSizeTooSmall {
        /// When, s.
        t: f64,
        /// The last step tried, s.
        h: f64,
    },
    /// A state component passed the divergence bound.
    #[error("the solution blew up at t = {t} s: state component {component} reached {value:e}")]
    Diverged {
        /// When, s.
        t: f64,
        /// The component's index in the state.
        component: usize,
        /// Its value, in its own units.
        value: f64,
    },
    /// The step budget ran out.
    #[error("gave up after {steps} steps at t = {t} s")]
    TooManySteps {
        /// When, s.
        t: f64,
        /// Steps taken, accepted and rejected.
        steps: u64,
    },
    /// The caller's cancel flag was set.
    #[error("cancelled at t = {t} s")]
    Cancelled {
        /// When, s.
        t: f64,
    },
}

/// Hooks the caller gives the driver: where the samples go, how progress is reported, and the
/// flag that cancels the run.
pub struct Hooks<'a> {
    /// Called once per grid point with its index and the step holding it.
    pub on_sample: &'a mut dyn FnMut(usize, &DenseStep, f64),
    /// Called with the fraction of simulated time done, about every 1%.
    pub on_progress: &'a mut dyn FnMut(f64),
    /// Checked between steps; when set the run stops with [`StopReason::Cancelled`].
    pub cancel: &'a AtomicBool,
}

/// Integrates `system` from (`t0`, `y0`) to `t_end`, sampling on `grid` (which must lie within
/// [t0, t_end]). On success `y0` holds the final state.
pub fn integrate(
    system: &mut dyn OdeSystem,
    t0: f64,
    y0: &mut [f64],
    t_end: f64,
    grid: SampleGrid,
    options: &IntegratorOptions,
    hooks: Hooks<'_>,
) -> Result<SolverStatistics, SolverError> {
    let started = Instant::now();
    let mut driver = Driver {
        grid,
        next_sample: 0,
        t0,
        span: t_end - t0,
        last_progress: 0.0,
        hooks,
        stats: SolverStatistics::default(),
        max_steps: options.max_steps,
        divergence_bound: options.divergence_bound,
    };
    let result = match options.method.tableau() {
        Some(tableau) => explicit::integrate(tableau, system, t0, y0, t_end, options, &mut driver),
        None => rk4::integrate(system, t0, y0, t_end, options, &mut driver),
    };
    driver.stats.wall_seconds = started.elapsed().as_secs_f64();
    result.map(|()| driver.stats).map_err(|reason| SolverError {
        reason,
        statistics: driver.stats,
    })
}

/// Book-keeping shared by both methods: samples, progress, cancellation, limits.
struct Driver<'a> {
    grid: SampleGrid,
    next_sample: usize,
    t0: f64,
    span: f64,
    last_progress: f64,
    hooks: Hooks<'a>,
    stats: SolverStatistics,
    max_steps: u64,
    divergence_bound: f64,
}

impl Driver<'_> {
    /// Checks the cancel flag and the step budget before a step at `t`.
    fn before_step(&mut self, t: f64) -> Result<(), StopReason> {
        if self.hooks.cancel.load(Ordering::Relaxed) {
            return Err(StopReason::Cancelled { t });
        }
        let steps = self.stats.accepted_steps + self.stats.rejected_steps;
        if steps >= self.max_steps {
            return Err(StopReason::TooManySteps { t, steps });
        }
        Ok(())
    }

    /// Checks a new state for blow-up.
    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), StopReason> {
        // One pass without an early exit (it vectorises), then the first bad component.
        let bound = self.divergence_bound;
        if y.iter().fold(true, |fine, v| fine & (v.abs() <= bound)) {
            return Ok(());
        }
        match y
            .iter()
            .position(|v| !v.is_finite() || v.abs() > self.divergence_bound)
        {
            Some(component) => Err(StopReason::Diverged {
                t,
                component,
                value: y[component],
            }),
            None => Ok(()),
        }
    }

    /// Emits the samples of an accepted step up to fraction `theta_end`, and progress.
    fn after_step(&mut self, step: &DenseStep, theta_end: f64) {
        let t_end = step.time(theta_end);
        while self.next_sample < self.grid.count {
            let t = self.grid.time(self.next_sample);
            // Samples at or before the step's end (with a rounding margin) belong to it.
            if t > t_end + 1e-12 * t_end.abs().max(1.0) {
                break;
            }
            let theta = if step.h > 0.0 {
                ((t - step.t0) / step.h).clamp(0.0, theta_end)
            } else {
                0.0
            };
            (self.hooks.on_sample)(self.next_sample, step, theta);
            self.next_sample += 1;
        }
        let fraction = ((t_end - self.t0) / self.span).clamp(0.0, 1.0);
        if fraction - self.last_progress >= 0.01 || fraction >= 1.0 {
            self.last_progress = fraction;
            (self.hooks.on_progress)(fraction);
        }
    }
}
