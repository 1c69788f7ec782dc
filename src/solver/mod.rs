//! Time integration of first-order systems y' = f(t, y) with discrete state.
//!
//! Two methods share one driver interface, [`integrate`]:
//!
//! - [`Method::DormandPrince`]: the embedded Runge–Kutta pair 5(4) of Dormand and Prince with
//!   Hairer's PI step-size controller and 4th-order dense output (Hairer, Nørsett & Wanner,
//!   *Solving ODEs I*, §II.4–II.6, code `DOPRI5`). The default.
//! - [`Method::Rk4`]: the classical fixed-step Runge–Kutta method, kept as a slow reference;
//!   its dense output is the cubic Hermite interpolant of each step.
//!
//! The response is sampled on a uniform grid through the dense output, so the step size never
//! depends on the sample rate. A system may carry discrete state (the rub limiter's impact
//! speed): it may ask for an accepted step to be cut short at an event that it locates on the
//! dense output, and it is told of every accepted step, so that its discrete state changes only
//! between steps.

// The stage loops index several vectors in step; zipped iterators would only hide that.
#[allow(clippy::needless_range_loop)]
mod dopri5;
#[allow(clippy::needless_range_loop)]
mod rk4;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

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

/// The dense output of one step from `t0` to `t0 + h`:
/// y(t0 + θh) = r1 + θ (r2 + (1 − θ) (r3 + θ (r4 + (1 − θ) r5))) (Hairer's `CONTD5`; with
/// r5 = 0 this is the cubic Hermite interpolant).
#[derive(Debug, Clone)]
pub struct DenseStep {
    pub t0: f64,
    pub h: f64,
    r: [Vec<f64>; 5],
}

impl DenseStep {
    fn new(dimension: usize) -> Self {
        Self {
            t0: 0.0,
            h: 0.0,
            r: std::array::from_fn(|_| vec![0.0; dimension]),
        }
    }

    /// Sets the step up as the cubic Hermite interpolant of (y0, f0) and (y1, f1).
    fn set_hermite(&mut self, t0: f64, h: f64, y0: &[f64], f0: &[f64], y1: &[f64], f1: &[f64]) {
        self.t0 = t0;
        self.h = h;
        let [r1, r2, r3, r4, r5] = &mut self.r;
        for i in 0..y0.len() {
            let diff = y1[i] - y0[i];
            let slope0 = h * f0[i] - diff;
            r1[i] = y0[i];
            r2[i] = diff;
            r3[i] = slope0;
            r4[i] = diff - h * f1[i] - slope0;
            r5[i] = 0.0;
        }
    }

    /// Component `i` of the state at fraction `theta` of the step.
    #[inline]
    pub fn component(&self, i: usize, theta: f64) -> f64 {
        let [r1, r2, r3, r4, r5] = &self.r;
        let one_minus = 1.0 - theta;
        r1[i] + theta * (r2[i] + one_minus * (r3[i] + theta * (r4[i] + one_minus * r5[i])))
    }

    /// The whole state at fraction `theta` of the step.
    pub fn state(&self, theta: f64, out: &mut [f64]) {
        for (i, y) in out.iter_mut().enumerate() {
            *y = self.component(i, theta);
        }
    }

    /// Time at fraction `theta` of the step.
    pub fn time(&self, theta: f64) -> f64 {
        self.t0 + theta * self.h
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
    /// Fixed-step classical RK4, the reference.
    Rk4,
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
    pub method: Method,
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
    pub start: f64,
    pub rate: f64,
    pub count: usize,
}

impl SampleGrid {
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
    #[error(
        "step size collapsed to {h:e} s at t = {t} s (the problem is too stiff or discontinuous for the tolerances)"
    )]
    StepSizeTooSmall { t: f64, h: f64 },
    #[error("the solution blew up at t = {t} s: state component {component} reached {value:e}")]
    Diverged {
        t: f64,
        component: usize,
        value: f64,
    },
    #[error("gave up after {steps} steps at t = {t} s")]
    TooManySteps { t: f64, steps: u64 },
    #[error("cancelled at t = {t} s")]
    Cancelled { t: f64 },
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
    let result = match options.method {
        Method::DormandPrince => dopri5::integrate(system, t0, y0, t_end, options, &mut driver),
        Method::Rk4 => rk4::integrate(system, t0, y0, t_end, options, &mut driver),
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
