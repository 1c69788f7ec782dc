//! Embedded explicit Runge–Kutta pairs with PI step control and dense output.
//!
//! One loop serves every [`Tableau`]: the stages, the error norm of the embedded pair, the
//! step-size controller and the dense output. The controller and the starting step follow
//! Hairer's `DOPRI5` (Hairer, Nørsett & Wanner, *Solving ODEs I*, 2nd ed., §II.4 and the PI
//! controller of §IV.2 with β = 0.04, safety 0.9, step ratios within [0.2, 10]); the error
//! norm is the root mean square of the scaled local error, or DOP853's combination of its two
//! estimators.

use super::tableau::Tableau;
use super::{DenseStep, Driver, IntegratorOptions, OdeSystem, StopReason, Tolerances};

const SAFETY: f64 = 0.9;
const BETA: f64 = 0.04;
const MIN_RATIO: f64 = 0.2;
const MAX_RATIO: f64 = 10.0;

/// Stage and work vectors, allocated once per integration. The stages k_j live in the dense
/// output, which combines them.
struct Work {
    rows: Rows,
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    error_low: Vec<f64>,
    dense: DenseStep,
}

/// What a step's error control decided.
enum Outcome {
    Accept(f64),
    Reject(f64),
}

pub(super) fn integrate(
    tableau: &Tableau,
    system: &mut dyn OdeSystem,
    t: f64,
    y: &mut [f64],
    t_end: f64,
    options: &IntegratorOptions,
    driver: &mut Driver<'_>,
) -> Result<(), StopReason> {
    #[cfg(target_arch = "x86_64")]
    if super::wide_lanes() {
        // SAFETY: `wide_lanes` holds only where the CPU reports AVX2 and FMA.
        return unsafe { integrate_avx2(tableau, system, t, y, t_end, options, driver) };
    }
    integrate_on(tableau, system, t, y, t_end, options, driver)
}

/// The integration loop compiled for AVX2 and FMA (the stage sums four components abreast).
/// The build lets LLVM fuse a multiply and an add (`.cargo/config.toml`), so its results differ
/// from the plain build's in the last bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn integrate_avx2(
    tableau: &Tableau,
    system: &mut dyn OdeSystem,
    t: f64,
    y: &mut [f64],
    t_end: f64,
    options: &IntegratorOptions,
    driver: &mut Driver<'_>,
) -> Result<(), StopReason> {
    integrate_on(tableau, system, t, y, t_end, options, driver)
}

#[inline(always)]
fn integrate_on(
    tableau: &Tableau,
    system: &mut dyn OdeSystem,
    mut t: f64,
    y: &mut [f64],
    t_end: f64,
    options: &IntegratorOptions,
    driver: &mut Driver<'_>,
) -> Result<(), StopReason> {
    let n = system.dimension();
    let mut w = Work {
        rows: Rows::of(tableau),
        y_stage: vec![0.0; n],
        y_new: vec![0.0; n],
        error_low: vec![0.0; n],
        dense: DenseStep::new(n, tableau.total_stages(), tableau.dense),
    };
    driver.check_state(t, y)?;
    system.rhs(t, y, &mut w.dense.vectors[0]);
    driver.stats.rhs_evaluations += 1;
    let mut h = initial_step(tableau, system, t, y, options, &mut w, driver).min(t_end - t);
    let mut controller = Controller::new(tableau);

    while t < t_end {
        driver.before_step(t)?;
        // Stretch the step to the end rather than leave a sliver for a last step.
        let last = t + 1.01 * h >= t_end;
        if last {
            h = t_end - t;
        }
        if h <= 1e-14 * t.abs().max(1.0) {
            if t_end - t <= 1e-14 * t.abs().max(1.0) {
                break;
            }
            return Err(StopReason::StepSizeTooSmall { t, h });
        }
        stages(tableau, system, t, y, h, &mut w);
        driver.stats.rhs_evaluations += tableau.stages as u64;
        let error = match error_norm(tableau, h, y, &mut w, options) {
            Outcome::Reject(ratio) => {
                driver.stats.rejected_steps += 1;
                h *= ratio;
                controller.rejected = true;
                continue;
            }
            Outcome::Accept(error) => error,
        };
        let (t_new, cut) = accept(tableau, system, t, h, y, &mut w, driver)?;
        t = if last && !cut { t_end } else { t_new };
        h = controller.next_step(h, error).min(options.max_step);
    }
    Ok(())
}

/// Takes the accepted step from `t` to `t + h`: builds its dense output, lets the system cut
/// it at an event, moves `y` to its end and sets k_1 for the next step. Returns the end's
/// time and whether an event cut the step.
#[inline(always)]
fn accept(
    tableau: &Tableau,
    system: &mut dyn OdeSystem,
    t: f64,
    h: f64,
    y: &mut [f64],
    w: &mut Work,
    driver: &mut Driver<'_>,
) -> Result<(f64, bool), StopReason> {
    driver.stats.accepted_steps += 1;
    fill_dense(tableau, system, t, h, y, w);
    driver.stats.rhs_evaluations += tableau.extra as u64;
    let theta_end = match system.locate_event(&w.dense) {
        Some(theta) if theta < 1.0 => {
            driver.stats.events += 1;
            w.dense.state(theta, &mut w.y_new);
            w.dense.end.copy_from_slice(&w.y_new);
            theta
        }
        _ => 1.0,
    };
    let cut = theta_end < 1.0;
    driver.check_state(w.dense.time(theta_end), &w.y_new)?;
    let changed = system.accept_step(&w.dense, theta_end);
    driver.after_step(&w.dense, theta_end);

    let t_new = if cut { w.dense.time(theta_end) } else { t + h };
    y.copy_from_slice(&w.y_new);
    if cut || changed {
        system.rhs(t_new, y, &mut w.dense.vectors[0]);
        driver.stats.rhs_evaluations += 1;
    } else {
        // First same as last.
        w.dense.vectors.swap(0, tableau.stages);
    }
    Ok((t_new, cut))
}

/// The PI step-size controller. It works in logarithms: one `ln` and one `exp` a step
/// instead of two powers.
struct Controller {
    exponent: f64,
    /// ln of the previous accepted step's error, floored at 1e-4.
    previous_log_error: f64,
    /// The last step tried was rejected: the next may not grow.
    rejected: bool,
}

impl Controller {
    fn new(tableau: &Tableau) -> Self {
        Self {
            exponent: controller_exponent(tableau),
            previous_log_error: 1e-4_f64.ln(),
            rejected: false,
        }
    }

    /// The step after an accepted step of size `h` with scaled error `error`.
    #[inline(always)]
    fn next_step(&mut self, h: f64, error: f64) -> f64 {
        let log_error = error.max(1e-10).ln();
        let log_ratio = self.exponent * log_error - BETA * self.previous_log_error;
        let ratio = (log_ratio.exp() / SAFETY).clamp(1.0 / MAX_RATIO, 1.0 / MIN_RATIO);
        let mut h_new = h / ratio;
        if self.rejected {
            h_new = h_new.min(h);
        }
        self.previous_log_error = log_error.max(1e-4_f64.ln());
        self.rejected = false;
        h_new
    }
}

/// The PI controller's exponent on the error: 1/(q + 1) − 0.75 β.
fn controller_exponent(tableau: &Tableau) -> f64 {
    1.0 / (f64::from(tableau.error_order) + 1.0) - 0.75 * BETA
}

/// Stages of the largest tableau (DOP853: 12, the solution's and 3 extra).
const MAX_TERMS: usize = 16;

/// A row of a tableau without its zeros: the coefficients and the stages they weigh, found
/// once per integration instead of at every sum.
#[derive(Clone, Copy)]
struct Terms {
    coefficients: [f64; MAX_TERMS],
    stages: [usize; MAX_TERMS],
    count: usize,
}

impl Terms {
    fn of(row: &[f64]) -> Self {
        let mut terms = Self {
            coefficients: [0.0; MAX_TERMS],
            stages: [0; MAX_TERMS],
            count: 0,
        };
        for (stage, a) in row.iter().enumerate().filter(|(_, a)| **a != 0.0) {
            terms.coefficients[terms.count] = *a;
            terms.stages[terms.count] = stage;
            terms.count += 1;
        }
        terms
    }
}

/// A tableau's rows as [`Terms`]: the stages' (and the extra stages'), the error estimate's
/// and DOP853's second estimate's.
struct Rows {
    a: Vec<Terms>,
    error: Terms,
    error_low: Option<Terms>,
}

impl Rows {
    fn of(tableau: &Tableau) -> Self {
        Self {
            a: tableau.a.iter().map(|row| Terms::of(row)).collect(),
            error: Terms::of(tableau.error),
            error_low: tableau.error_low.map(Terms::of),
        }
    }
}

/// `out` = y + h Σ_j row_j k_j (y = 0 when `y` is none), in one pass over the components
/// whatever the number of terms: the row goes to a kernel that knows their count.
#[inline(always)]
fn combine(y: Option<&[f64]>, h: f64, row: &Terms, k: &[Vec<f64>], out: &mut [f64]) {
    macro_rules! kernel {
        ($($n:literal)*) => {
            match row.count {
                $($n => sum_of::<$n>(y, h, row, k, out),)*
                _ => unreachable!("at most {MAX_TERMS} stages"),
            }
        };
    }
    kernel!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
}

/// `out` = y + h Σ_j a_j k_(stage j) over exactly `J` terms: the compiler unrolls the terms
/// and vectorises over the components.
#[inline(always)]
fn sum_of<const J: usize>(y: Option<&[f64]>, h: f64, row: &Terms, k: &[Vec<f64>], out: &mut [f64]) {
    let n = out.len();
    // Plain loops rather than `array::from_fn`, which the compiler left as a call.
    let mut c = [0.0; J];
    let mut v: [&[f64]; J] = [&[]; J];
    for j in 0..J {
        c[j] = h * row.coefficients[j];
        v[j] = &k[row.stages[j]][..n];
    }
    match y {
        Some(y) => {
            let y = &y[..n];
            for i in 0..n {
                let mut sum = y[i];
                for j in 0..J {
                    sum += c[j] * v[j][i];
                }
                out[i] = sum;
            }
        }
        None => {
            for i in 0..n {
                let mut sum = 0.0;
                for j in 0..J {
                    sum += c[j] * v[j][i];
                }
                out[i] = sum;
            }
        }
    }
}

/// Computes k_2 … k_s (k_1 is in `w.k[0]`), the solution in `w.y_new` and f there.
#[inline(always)]
fn stages(tableau: &Tableau, system: &dyn OdeSystem, t: f64, y: &[f64], h: f64, w: &mut Work) {
    let s = tableau.stages;
    let k = &mut w.dense.vectors;
    for i in 1..s {
        combine(Some(y), h, &w.rows.a[i], &k[..i], &mut w.y_stage);
        system.rhs(t + tableau.c[i] * h, &w.y_stage, &mut k[i]);
    }
    combine(Some(y), h, &w.rows.a[s], &k[..s], &mut w.y_new);
    system.rhs(t + h, &w.y_new, &mut k[s]);
}

/// The step's scaled error norm, or the ratio to shrink a rejected step by.
#[inline(always)]
fn error_norm(
    tableau: &Tableau,
    h: f64,
    y: &[f64],
    w: &mut Work,
    options: &IntegratorOptions,
) -> Outcome {
    let tol = &options.tolerances;
    let k = &w.dense.vectors[..=tableau.stages];
    let estimate = &mut w.y_stage;
    combine(None, 1.0, &w.rows.error, k, estimate);
    let (sum, finite) = scaled_squares(estimate, y, &w.y_new, tol);
    let n = y.len() as f64;
    let error = if let Some(low) = &w.rows.error_low {
        // DOP853: err5² / √(err5² + 0.01 err3²), which behaves as an 8th-order estimate.
        combine(None, 1.0, low, k, &mut w.error_low);
        let (sum_low, _) = scaled_squares(&w.error_low, y, &w.y_new, tol);
        let denominator = ((sum + 0.01 * sum_low) * n).sqrt();
        if denominator > 0.0 {
            h * sum / denominator
        } else {
            0.0
        }
    } else {
        h * (sum / n).sqrt()
    };
    if !finite || !error.is_finite() {
        // A blow-up inside the step: retry far smaller.
        return Outcome::Reject(MIN_RATIO);
    }
    if error > 1.0 {
        let shrink = (error.powf(controller_exponent(tableau)) / SAFETY).min(1.0 / MIN_RATIO);
        return Outcome::Reject(1.0 / shrink);
    }
    Outcome::Accept(error)
}

/// Σ_i (e_i / s_i)² with s_i = atol_i + rtol · max(|y_i|, |ŷ_i|), and whether every ŷ_i is
/// finite. Four partial sums, one per lane, over whole chunks of four, so that the loop
/// vectorises four wide; finiteness is a sum of ŷ_i · 0, which is 0 for finite ŷ_i and NaN
/// otherwise, so no boolean lane keeps the loop two wide.
#[inline(always)]
fn scaled_squares(e: &[f64], y: &[f64], y_new: &[f64], tol: &Tolerances) -> (f64, bool) {
    const L: usize = 4;
    let n = e.len();
    let (y, y_new, atol) = (&y[..n], &y_new[..n], &tol.atol[..n]);
    let mut lanes = [0.0; L];
    let mut poison = [0.0; L];
    let mut add = |l: usize, e: f64, y: f64, y_new: f64, atol: f64| {
        let r = e / (atol + tol.rtol * y.abs().max(y_new.abs()));
        lanes[l] += r * r;
        poison[l] += y_new * 0.0;
    };
    let chunks = e
        .chunks_exact(L)
        .zip(y.chunks_exact(L))
        .zip(y_new.chunks_exact(L))
        .zip(atol.chunks_exact(L));
    for (((e, y), y_new), atol) in chunks {
        for l in 0..L {
            add(l, e[l], y[l], y_new[l], atol[l]);
        }
    }
    for i in n - n % L..n {
        add(0, e[i], y[i], y_new[i], atol[i]);
    }
    (lanes.iter().sum(), poison.iter().sum::<f64>() == 0.0)
}

/// Evaluates the extra stages, if any, and sets the dense output up for the step just taken
/// (its components are formed when asked for).
#[inline(always)]
fn fill_dense(tableau: &Tableau, system: &dyn OdeSystem, t: f64, h: f64, y: &[f64], w: &mut Work) {
    let dense = &mut w.dense;
    for i in tableau.stages + 1..tableau.total_stages() {
        combine(
            Some(y),
            h,
            &w.rows.a[i],
            &dense.vectors[..i],
            &mut w.y_stage,
        );
        system.rhs(t + tableau.c[i] * h, &w.y_stage, &mut dense.vectors[i]);
    }
    dense.t0 = t;
    dense.h = h;
    dense.start.copy_from_slice(y);
    dense.end.copy_from_slice(&w.y_new);
}

/// Hairer's starting step guess (`HINIT`): an explicit Euler step of size h0 from the norms of
/// y and f, refined with the second derivative it reveals.
fn initial_step(
    tableau: &Tableau,
    system: &dyn OdeSystem,
    t: f64,
    y: &[f64],
    options: &IntegratorOptions,
    w: &mut Work,
    driver: &mut Driver<'_>,
) -> f64 {
    let tol = &options.tolerances;
    let n = y.len() as f64;
    let scale = |i: usize, v: f64| tol.atol[i] + tol.rtol * v.abs();
    let norm = |v: &[f64], base: &[f64]| {
        (v.iter()
            .enumerate()
            .map(|(i, x)| (x / scale(i, base[i])).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    };
    let k = &mut w.dense.vectors;
    let dnf = norm(&k[0], y);
    let dny = norm(y, y);
    let mut h0 = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        0.01 * dny / dnf
    };
    h0 = h0.min(options.max_step);
    combine(Some(y), h0, &Terms::of(&[1.0]), &k[..1], &mut w.y_stage);
    system.rhs(t + h0, &w.y_stage, &mut k[1]);
    driver.stats.rhs_evaluations += 1;
    let second: f64 = (0..y.len())
        .map(|i| ((k[1][i] - k[0][i]) / scale(i, y[i])).powi(2))
        .sum();
    let der2 = (second / n).sqrt() / h0;
    let der = dnf.max(der2);
    let h1 = if der <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / der).powf(1.0 / (f64::from(tableau.error_order) + 1.0))
    };
    (100.0 * h0).min(h1).min(options.max_step)
}
