//! The cost model: how long simulating a rotor system takes, estimated before it runs, so
//! that a computation that would not end inside its limit is refused instead of started.
//!
//! An explicit integrator takes steps no longer than the larger of what its tolerance allows
//! and what its stability allows: a step h is stable only while h·ω stays inside the method's
//! stability region for every mode, ω the mode's natural frequency. So the estimate takes the
//! stiffest mode of the linearised model ([`stiffest_mode`]) into account: a stiff system (a
//! stiff shaft, bearing or contact) needs many more steps than its tolerance alone asks for.

use super::SolverSettings;
use crate::model::{BearingKind, GRAVITY, Model, RotorSystem};

/// Degrees of freedom of a system: two per node and per pedestal.
pub fn degrees_of_freedom(system: &RotorSystem) -> usize {
    2 * (system.nodes.len() + system.pedestals.len())
}

fn balls(system: &RotorSystem) -> u64 {
    system
        .bearings
        .iter()
        .map(|b| match b.kind {
            BearingKind::Ball { balls, .. } => u64::from(balls),
            BearingKind::Linear { .. } => 0,
        })
        .sum()
}

/// Right-hand-side evaluations per simulated second of the adaptive integrator at rtol 1e-6:
/// the preset takes 72 458 (`cargo bench --bench simulate`); rounded up for systems whose
/// contacts are stiffer or more frequent.
const EVALUATIONS_PER_SECOND: f64 = 100_000.0;

/// The largest h·ω at which the explicit methods stay stable on a lightly damped mode (an
/// eigenvalue near the imaginary axis): 2√2 ≈ 2.83 for RK4, about 3.3 for Dormand–Prince,
/// more for the higher orders. The smallest is taken, so that the bound holds for every method.
pub const STABLE_STEP_TIMES_OMEGA: f64 = 2.8;

/// Wall time of one right-hand-side evaluation, s: a fixed part, a part per degree of freedom
/// and one per ball (0.21 µs for the preset's 22 and 32). The bench measures 0.13 µs on a
/// quiet machine and up to 0.22 µs on a busy one; the estimate refuses a job that would not
/// end inside the limit, so it takes the busy figure.
fn evaluation_seconds(system: &RotorSystem) -> f64 {
    (30.0 + 4.0 * degrees_of_freedom(system) as f64 + 3.0 * balls(system) as f64) * 1e-9
}

/// The stiffest mode of a system's linearised model, as far as the estimate sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffestMode {
    /// Its natural frequency ω, rad/s: at least √(k_ii / m_i) of the stiffest body i (the
    /// Rayleigh quotient of that body's unit displacement, a lower bound of the largest
    /// eigenvalue of M⁻¹K), k_ii the stiffness of every spring, bearing and contact on it.
    pub omega: f64,
    /// The body (a node, then the pedestals, in the order given) it sits on.
    pub body: usize,
    /// The longest stable explicit step, [`STABLE_STEP_TIMES_OMEGA`] / ω, s.
    pub stable_step: f64,
}

/// The stiffness of a Hertzian contact k δ^1.5 linearised at the deflection where it carries
/// `load`: dF/dδ = 1.5 k δ^0.5 = 1.5 k^(2/3) load^(1/3).
fn hertz_stiffness(contact: f64, load: f64) -> f64 {
    1.5 * contact.powf(2.0 / 3.0) * load.powf(1.0 / 3.0)
}

/// The stiffest mode of `system` linearised about rest: linear springs (shaft segments, linear
/// bearings, supports) at their stiffness, and the Hertzian contacts (ball bearings' balls, rub
/// limiters) linearised at the deflection where one contact carries the whole system's weight
/// (their stiffness grows only as the cube root of the load). None for a system that does not
/// lay out (its errors are reported elsewhere) or has no stiffness.
pub fn stiffest_mode(system: &RotorSystem) -> Option<StiffestMode> {
    let model = Model::new(system).ok()?;
    let weight = (model.mass.iter().sum::<f64>() * GRAVITY).max(1.0);
    let mut stiffness = vec![0.0; model.bodies()];
    for spring in &model.springs {
        stiffness[spring.a] += spring.stiffness;
        if let Some(b) = spring.b {
            stiffness[b] += spring.stiffness;
        }
    }
    for bearing in &model.ball_bearings {
        let k = hertz_stiffness(bearing.contact_stiffness, weight);
        stiffness[bearing.inner] += k;
        if let Some(outer) = bearing.outer {
            stiffness[outer] += k;
        }
    }
    for rub in &model.rubs {
        stiffness[rub.body] += hertz_stiffness(rub.contact_stiffness, weight);
    }
    let (body, omega_squared) = stiffness
        .iter()
        .zip(&model.mass)
        .map(|(k, m)| k / m)
        .enumerate()
        .filter(|(_, w2)| w2.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let omega = omega_squared.sqrt();
    (omega > 0.0).then(|| StiffestMode {
        omega,
        body,
        stable_step: STABLE_STEP_TIMES_OMEGA / omega,
    })
}

/// What bounds the integrator's steps in an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StepBound {
    /// The tolerance (`solver.rtol`).
    Tolerance,
    /// The longest step allowed (`solver.max_step`).
    MaxStep,
    /// The stiffest mode's stability limit (the system).
    Stiffness,
    /// The fixed step (`solver.fixed_step`).
    FixedStep,
}

/// A simulation's estimated cost, with what it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimated wall time, s.
    pub wall_seconds: f64,
    /// Right-hand-side evaluations per simulated second.
    pub evaluations_per_second: f64,
    /// Seconds of one evaluation.
    pub evaluation_seconds: f64,
    /// What bounds the steps.
    pub bound: StepBound,
    /// The stiffest mode, where the system has one.
    pub stiffest: Option<StiffestMode>,
}

/// Evaluations per simulated second and what bounds them: adaptive steps grow as
/// rtol^(1/(q+1)) (q the order of the error estimate) and are at most `max_step` long, and no
/// longer than the stiffest mode's stable step; fixed steps are what they are.
fn evaluations_per_second(
    solver: &SolverSettings,
    stiffest: Option<StiffestMode>,
) -> (f64, StepBound) {
    let per_step = solver.method.evaluations_per_step();
    match solver.method.error_order() {
        Some(order) => {
            let growth = 1.0 / (f64::from(order) + 1.0);
            let by_tolerance = EVALUATIONS_PER_SECOND * (1e-6 / solver.rtol).powf(growth);
            let by_max_step = per_step / solver.max_step;
            let by_stiffness = stiffest.map_or(0.0, |s| per_step / s.stable_step);
            [
                (by_tolerance, StepBound::Tolerance),
                (by_max_step, StepBound::MaxStep),
                (by_stiffness, StepBound::Stiffness),
            ]
            .into_iter()
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .expect("three bounds")
        }
        None => (per_step / solver.fixed_step, StepBound::FixedStep),
    }
}

/// The estimated cost of simulating `simulated_seconds` of `system` with `solver`, shared out
/// over `parallel` threads.
pub fn estimate(
    system: &RotorSystem,
    solver: &SolverSettings,
    simulated_seconds: f64,
    parallel: usize,
) -> Estimate {
    let stiffest = stiffest_mode(system);
    let (evaluations, bound) = evaluations_per_second(solver, stiffest);
    let evaluation = evaluation_seconds(system);
    Estimate {
        wall_seconds: simulated_seconds * evaluations * evaluation / parallel.max(1) as f64,
        evaluations_per_second: evaluations,
        evaluation_seconds: evaluation,
        bound,
        stiffest,
    }
}

/// The estimated wall time, s, of simulating `simulated_seconds` of `system` with `solver`,
/// shared out over `parallel` threads ([`estimate`]'s figure).
pub fn wall_seconds(
    system: &RotorSystem,
    solver: &SolverSettings,
    simulated_seconds: f64,
    parallel: usize,
) -> f64 {
    estimate(system, solver, simulated_seconds, parallel).wall_seconds
}
