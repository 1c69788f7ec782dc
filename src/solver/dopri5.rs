//! Dormand–Prince 5(4) with PI step control and dense output.
//!
//! Coefficients, error estimator, dense output and step controller follow Hairer's `DOPRI5`
//! (Hairer, Nørsett & Wanner, *Solving ODEs I*, 2nd ed., Table II.5.2 and §II.6; the PI
//! controller of §IV.2 with β = 0.04, safety 0.9, step ratios within [0.2, 10]).

use super::{DenseStep, Driver, IntegratorOptions, OdeSystem, StopReason};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate: 5th-order minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFETY: f64 = 0.9;
const BETA: f64 = 0.04;
const EXPONENT: f64 = 0.2 - BETA * 0.75;
const MIN_RATIO: f64 = 0.2;
const MAX_RATIO: f64 = 10.0;

/// Stage and work vectors, allocated once per integration.
struct Work {
    k: [Vec<f64>; 7],
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    dense: DenseStep,
}

pub(super) fn integrate(
    system: &mut dyn OdeSystem,
    mut t: f64,
    y: &mut [f64],
    t_end: f64,
    options: &IntegratorOptions,
    driver: &mut Driver<'_>,
) -> Result<(), StopReason> {
    let n = system.dimension();
    let tol = &options.tolerances;
    let mut w = Work {
        k: std::array::from_fn(|_| vec![0.0; n]),
        y_stage: vec![0.0; n],
        y_new: vec![0.0; n],
        dense: DenseStep::new(n),
    };
    driver.check_state(t, y)?;
    system.rhs(t, y, &mut w.k[0]);
    driver.stats.rhs_evaluations += 1;
    let mut h = initial_step(system, t, y, options, &mut w, driver).min(t_end - t);
    let mut previous_error: f64 = 1e-4;
    let mut rejected_last = false;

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
        stages(system, t, y, h, &mut w);
        driver.stats.rhs_evaluations += 6;

        // Error norm of the embedded pair.
        let mut sum = 0.0;
        let mut finite = true;
        for i in 0..n {
            let k = &w.k;
            let e = h
                * (E1 * k[0][i]
                    + E3 * k[2][i]
                    + E4 * k[3][i]
                    + E5 * k[4][i]
                    + E6 * k[5][i]
                    + E7 * k[6][i]);
            let scale = tol.atol[i] + tol.rtol * y[i].abs().max(w.y_new[i].abs());
            let ratio = e / scale;
            sum += ratio * ratio;
            finite &= w.y_new[i].is_finite();
        }
        let error = (sum / n as f64).sqrt();
        if !finite || !error.is_finite() {
            // A blow-up inside the step: retry far smaller, as for a large error.
            driver.stats.rejected_steps += 1;
            h *= MIN_RATIO;
            rejected_last = true;
            continue;
        }

        if error > 1.0 {
            driver.stats.rejected_steps += 1;
            h /= (error.powf(EXPONENT) / SAFETY).min(1.0 / MIN_RATIO);
            rejected_last = true;
            continue;
        }

        // Accepted: build the dense output, let the system cut the step at an event.
        driver.stats.accepted_steps += 1;
        fill_dense(t, h, y, &mut w);
        let theta_end = match system.locate_event(&w.dense) {
            Some(theta) if theta < 1.0 => {
                driver.stats.events += 1;
                w.dense.state(theta, &mut w.y_new);
                theta
            }
            _ => 1.0,
        };
        driver.check_state(w.dense.time(theta_end), &w.y_new)?;
        let changed = system.accept_step(&w.dense, theta_end);
        driver.after_step(&w.dense, theta_end);

        let t_new = if theta_end < 1.0 {
            w.dense.time(theta_end)
        } else {
            t + h
        };
        y.copy_from_slice(&w.y_new);
        if theta_end < 1.0 || changed {
            system.rhs(t_new, y, &mut w.k[0]);
            driver.stats.rhs_evaluations += 1;
        } else {
            // First same as last.
            let (first, rest) = w.k.split_at_mut(1);
            first[0].copy_from_slice(&rest[5]);
        }
        t = if last && theta_end >= 1.0 {
            t_end
        } else {
            t_new
        };

        // PI step-size control.
        let error = error.max(1e-10);
        let mut ratio = error.powf(EXPONENT) / previous_error.powf(BETA) / SAFETY;
        ratio = ratio.clamp(1.0 / MAX_RATIO, 1.0 / MIN_RATIO);
        let mut h_new = h / ratio;
        if rejected_last {
            h_new = h_new.min(h);
        }
        previous_error = error.max(1e-4);
        rejected_last = false;
        h = h_new.min(options.max_step);
    }
    Ok(())
}

/// Computes stages k2..k7 (k1 is in `w.k[0]`) and the 5th-order solution in `w.y_new`.
fn stages(system: &dyn OdeSystem, t: f64, y: &[f64], h: f64, w: &mut Work) {
    let n = y.len();
    let [k1, k2, k3, k4, k5, k6, k7] = &mut w.k;
    let ys = &mut w.y_stage;
    for i in 0..n {
        ys[i] = y[i] + h * A21 * k1[i];
    }
    system.rhs(t + C2 * h, ys, k2);
    for i in 0..n {
        ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    }
    system.rhs(t + C3 * h, ys, k3);
    for i in 0..n {
        ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    }
    system.rhs(t + C4 * h, ys, k4);
    for i in 0..n {
        ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    }
    system.rhs(t + C5 * h, ys, k5);
    for i in 0..n {
        ys[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    }
    system.rhs(t + h, ys, k6);
    let y_new = &mut w.y_new;
    for i in 0..n {
        y_new[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
    }
    system.rhs(t + h, y_new, k7);
}

/// Fills Hairer's dense-output coefficients for the step just taken.
fn fill_dense(t: f64, h: f64, y: &[f64], w: &mut Work) {
    let dense = &mut w.dense;
    dense.t0 = t;
    dense.h = h;
    let [r1, r2, r3, r4, r5] = &mut dense.r;
    let k = &w.k;
    for i in 0..y.len() {
        let diff = w.y_new[i] - y[i];
        let slope0 = h * k[0][i] - diff;
        r1[i] = y[i];
        r2[i] = diff;
        r3[i] = slope0;
        r4[i] = diff - h * k[6][i] - slope0;
        r5[i] = h
            * (D1 * k[0][i]
                + D3 * k[2][i]
                + D4 * k[3][i]
                + D5 * k[4][i]
                + D6 * k[5][i]
                + D7 * k[6][i]);
    }
}

/// Hairer's starting step guess (`HINIT`): an explicit Euler step of size h0 from the norms of
/// y and f, refined with the second derivative it reveals.
fn initial_step(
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
    let dnf = norm(&w.k[0], y);
    let dny = norm(y, y);
    let mut h0 = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        0.01 * dny / dnf
    };
    h0 = h0.min(options.max_step);
    for i in 0..y.len() {
        w.y_stage[i] = y[i] + h0 * w.k[0][i];
    }
    system.rhs(t + h0, &w.y_stage, &mut w.k[1]);
    driver.stats.rhs_evaluations += 1;
    let mut second = 0.0;
    for i in 0..y.len() {
        second += ((w.k[1][i] - w.k[0][i]) / scale(i, y[i])).powi(2);
    }
    let der2 = (second / n).sqrt() / h0;
    let der = dnf.max(der2);
    let h1 = if der <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / der).powf(0.2)
    };
    (100.0 * h0).min(h1).min(options.max_step)
}
