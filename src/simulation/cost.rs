//! The cost model: how long simulating a rotor system takes, estimated before it runs, so
//! that a computation that would not end inside its limit is refused instead of started.

use super::SolverSettings;
use crate::model::{BearingKind, RotorSystem};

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

/// Wall time of one right-hand-side evaluation, s: a fixed part, a part per degree of freedom
/// and one per ball (0.21 µs for the preset's 22 and 32). The bench measures 0.13 µs on a
/// quiet machine and up to 0.22 µs on a busy one; the estimate refuses a job that would not
/// end inside the limit, so it takes the busy figure.
fn evaluation_seconds(system: &RotorSystem) -> f64 {
    (30.0 + 4.0 * degrees_of_freedom(system) as f64 + 3.0 * balls(system) as f64) * 1e-9
}

/// Evaluations per simulated second: adaptive steps grow as rtol^(1/(q+1)) (q the order of
/// the error estimate) and are at most `max_step` long; fixed steps are what they are.
fn evaluations_per_second(solver: &SolverSettings) -> f64 {
    let per_step = solver.method.evaluations_per_step();
    match solver.method.error_order() {
        Some(order) => {
            let growth = 1.0 / (f64::from(order) + 1.0);
            let by_tolerance = EVALUATIONS_PER_SECOND * (1e-6 / solver.rtol).powf(growth);
            by_tolerance.max(per_step / solver.max_step)
        }
        None => per_step / solver.fixed_step,
    }
}

/// The estimated wall time, s, of simulating `simulated_seconds` of `system` with `solver`,
/// shared out over `parallel` threads.
pub fn wall_seconds(
    system: &RotorSystem,
    solver: &SolverSettings,
    simulated_seconds: f64,
    parallel: usize,
) -> f64 {
    simulated_seconds * evaluations_per_second(solver) * evaluation_seconds(system)
        / parallel.max(1) as f64
}
