//! Static equilibrium under gravity (docs/model.md §2: "start from rest at X = 0 unless a static
//! equilibrium start is asked for"): the positions X where K X + F_bearings(X) + F_rub(X) = −M g ê_y
//! with the rotors at rest, the unbalance off and the balls at their angles at t = 0.
//!
//! Newton's method on the static force balance, with the Jacobian by central differences. At
//! X = 0 every ball sits inside its clearance and a rotor held only by ball bearings has no
//! stiffness, so the step is damped in the Levenberg–Marquardt way: a weak spring to ground,
//! μ I, is added while the plain Newton step fails to reduce the imbalance, and removed as it
//! succeeds, so that the last steps are Newton's. The Hertz contacts make the balance only once
//! differentiable (F ∝ d^1.5 beyond the clearance, 0 inside it), which Newton tolerates.

use nalgebra::{DMatrix, DVector};

use super::dynamics::RotorDynamics;
use super::validate::Model;
use crate::solver::OdeSystem;

/// Why no equilibrium was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EquilibriumError {
    /// Newton's iterations ran out before the forces balanced.
    #[error(
        "the static equilibrium was not found: after {iterations} Newton iterations the force \
         balance is still out by {residual:.3e} N (a body may hang free, held by nothing but a \
         bearing clearance)"
    )]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Largest force still out of balance, N.
        residual: f64,
    },
    /// The stiffness matrix could not be inverted: a body is held by nothing.
    #[error(
        "the static equilibrium was not found: the stiffness at X = {at_m:.3e} m is singular \
         (a body is held by nothing)"
    )]
    Singular {
        /// Largest displacement of the state where it was singular, m.
        at_m: f64,
    },
}

/// The converged equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// (x, y) of every body, m, in the model's body order.
    pub positions: Vec<f64>,
    /// Largest force out of balance at the solution, N.
    pub residual: f64,
    /// Newton iterations it took.
    pub iterations: usize,
}

/// Newton iterations before giving up.
const MAX_ITERATIONS: usize = 100;

/// The static equilibrium of `model` under gravity. Without gravity it is X = 0.
pub fn static_equilibrium(model: &Model) -> Result<Equilibrium, EquilibriumError> {
    let rest = vec![0.0; model.rotor_ids.len()];
    let dynamics = RotorDynamics::new(model, &rest, 0.0);
    let nd = dynamics.degrees_of_freedom();
    let mut state = vec![0.0; 2 * nd];
    let mut dydt = vec![0.0; 2 * nd];
    // Net force on every degree of freedom at positions x, zero velocity: M · acceleration, N.
    let mut force = |x: &[f64]| -> DVector<f64> {
        state[..nd].copy_from_slice(x);
        dynamics.rhs(0.0, &state, &mut dydt);
        DVector::from_iterator(nd, (0..nd).map(|i| dydt[nd + i] * model.mass[i / 2]))
    };
    let weight: f64 = model.mass.iter().sum::<f64>() * super::GRAVITY;
    // Converged when every body's force is out of balance by less than this, N.
    let tolerance = 1e-9 * weight.max(1.0);
    let mut x = vec![0.0; nd];
    let mut f = force(&x);
    // The damping spring, N/m; 0 is the plain Newton step.
    let mut mu = 0.0f64;
    let mut mu_floor = 0.0;
    for iteration in 0..MAX_ITERATIONS {
        let residual = f.amax();
        if residual <= tolerance {
            return Ok(Equilibrium {
                positions: x,
                residual,
                iterations: iteration,
            });
        }
        // The stiffness −∂F/∂X by central differences with a 1 nm step: far below the
        // clearances (µm), far above rounding of the positions.
        let h = 1e-9;
        let mut stiffness = DMatrix::zeros(nd, nd);
        let mut probe = x.clone();
        for j in 0..nd {
            probe[j] = x[j] + h;
            let plus = force(&probe);
            probe[j] = x[j] - h;
            let minus = force(&probe);
            probe[j] = x[j];
            stiffness.set_column(j, &((minus - plus) / (2.0 * h)));
        }
        if mu_floor == 0.0 {
            // A millionth of the stiffest spring: weak beside any real support.
            mu_floor = 1e-6 * (0..nd).map(|i| stiffness[(i, i)].abs()).fold(0.0, f64::max);
            if mu_floor == 0.0 {
                return Err(EquilibriumError::Singular { at_m: 0.0 });
            }
        }
        // Raise μ until a step reduces the imbalance.
        loop {
            let mut damped = stiffness.clone();
            for i in 0..nd {
                damped[(i, i)] += mu;
            }
            if let Some(step) = damped.lu().solve(&f) {
                let trial: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
                let g = force(&trial);
                if g.amax() < residual {
                    x = trial;
                    f = g;
                    mu = if mu <= mu_floor { 0.0 } else { mu / 10.0 };
                    break;
                }
            }
            mu = (mu * 10.0).max(mu_floor);
            if mu > 1e12 * mu_floor {
                let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                return Err(EquilibriumError::Singular { at_m: scale });
            }
        }
    }
    Err(EquilibriumError::NotConverged {
        iterations: MAX_ITERATIONS,
        residual: f.amax(),
    })
}
