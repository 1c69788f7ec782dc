//! The classical fixed-step Runge–Kutta method of order 4: the slow reference.
//!
//! Each step's dense output is the cubic Hermite interpolant of its end points and slopes; a
//! step cut short at an event restarts the fixed steps from the event.

use super::{DenseStep, Driver, IntegratorOptions, OdeSystem, StopReason};

pub(super) fn integrate(
    system: &mut dyn OdeSystem,
    mut t: f64,
    y: &mut [f64],
    t_end: f64,
    options: &IntegratorOptions,
    driver: &mut Driver<'_>,
) -> Result<(), StopReason> {
    let n = system.dimension();
    let [mut k1, mut k2, mut k3, mut k4] = std::array::from_fn(|_| vec![0.0; n]);
    let mut y_stage = vec![0.0; n];
    let mut y_new = vec![0.0; n];
    let mut f_new = vec![0.0; n];
    let mut dense = DenseStep::new(n, 3, &super::HERMITE);
    let step = options.fixed_step;
    driver.check_state(t, y)?;
    system.rhs(t, y, &mut k1);
    driver.stats.rhs_evaluations += 1;

    while t < t_end {
        driver.before_step(t)?;
        let h = step.min(t_end - t);
        if h <= 1e-14 * t.abs().max(1.0) {
            break;
        }
        for i in 0..n {
            y_stage[i] = y[i] + 0.5 * h * k1[i];
        }
        system.rhs(t + 0.5 * h, &y_stage, &mut k2);
        for i in 0..n {
            y_stage[i] = y[i] + 0.5 * h * k2[i];
        }
        system.rhs(t + 0.5 * h, &y_stage, &mut k3);
        for i in 0..n {
            y_stage[i] = y[i] + h * k3[i];
        }
        system.rhs(t + h, &y_stage, &mut k4);
        for i in 0..n {
            y_new[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        system.rhs(t + h, &y_new, &mut f_new);
        driver.stats.rhs_evaluations += 4;
        driver.stats.accepted_steps += 1;
        dense.set_hermite(t, h, y, &k1, &y_new, &f_new);

        let theta_end = match system.locate_event(&dense) {
            Some(theta) if theta < 1.0 => {
                driver.stats.events += 1;
                dense.state(theta, &mut y_new);
                dense.end.copy_from_slice(&y_new);
                theta
            }
            _ => 1.0,
        };
        driver.check_state(dense.time(theta_end), &y_new)?;
        let changed = system.accept_step(&dense, theta_end);
        driver.after_step(&dense, theta_end);
        let t_new = if theta_end < 1.0 {
            dense.time(theta_end)
        } else if t + h >= t_end {
            t_end
        } else {
            t + h
        };
        y.copy_from_slice(&y_new);
        if theta_end < 1.0 || changed {
            system.rhs(t_new, y, &mut k1);
            driver.stats.rhs_evaluations += 1;
        } else {
            k1.copy_from_slice(&f_new);
        }
        t = t_new;
    }
    Ok(())
}
