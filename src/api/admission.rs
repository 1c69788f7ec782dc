//! What the service takes on: a rotor system's size, checked before anything else reads it,
//! and a job's cost, estimated before the job is queued. A job that outruns its estimate is
//! still stopped by the runner's wall-clock limit (`--max-job-seconds`).

use super::error::ApiError;
use super::{AppState, ServiceConfig};
use crate::jobs::JobRequest;
use crate::model::{BearingKind, RotorSystem};
use crate::simulation::{SimulationRequest, SolverSettings};
use crate::solver::Method;

/// Checks a rotor system's size against the service's limits. It counts only, in O(n), so it
/// runs before the system is laid out.
pub(super) fn check_size(config: &ServiceConfig, system: &RotorSystem) -> Result<(), ApiError> {
    let nodes = system.nodes.len();
    if nodes > config.max_nodes {
        return Err(ApiError::unprocessable(format!(
            "system.nodes: {nodes} nodes; this service takes at most {} (--max-nodes)",
            config.max_nodes
        ))
        .with_field("system.nodes"));
    }
    let dof = degrees_of_freedom(system);
    if dof > config.max_degrees_of_freedom {
        return Err(ApiError::unprocessable(format!(
            "system.pedestals: 2 × ({nodes} nodes + {} pedestals) = {dof} degrees of freedom; this service takes at most {} (--max-degrees-of-freedom)",
            system.pedestals.len(),
            config.max_degrees_of_freedom
        ))
        .with_field("system.pedestals"));
    }
    for (index, bearing) in system.bearings.iter().enumerate() {
        if let BearingKind::Ball { balls, .. } = bearing.kind
            && balls > config.max_balls_per_bearing
        {
            return Err(ApiError::unprocessable(format!(
                "system.bearings[{index}].balls: {balls} balls; this service takes at most {} per bearing (--max-balls-per-bearing)",
                config.max_balls_per_bearing
            ))
            .with_field(format!("system.bearings[{index}].balls")));
        }
    }
    Ok(())
}

fn degrees_of_freedom(system: &RotorSystem) -> usize {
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

/// The estimated wall time of a job on `threads` threads, s.
pub(super) fn estimated_seconds(request: &JobRequest, threads: usize) -> f64 {
    let (system, solver, parallel) = match request {
        JobRequest::Simulation { system, simulation } => (system, &simulation.solver, 1),
        JobRequest::Cascade { system, cascade } => (system, &cascade.solver, threads),
        JobRequest::Diagnosis { system, .. } => (system, &SolverSettings::default(), threads),
    };
    request.simulated_seconds() * evaluations_per_second(solver) * evaluation_seconds(system)
        / parallel.max(1) as f64
}

/// Refuses a job whose estimated wall time is over the service's limit per job.
pub(super) fn check_cost(config: &ServiceConfig, request: &JobRequest) -> Result<(), ApiError> {
    let seconds = estimated_seconds(request, config.max_running());
    if seconds <= config.max_job_seconds {
        return Ok(());
    }
    let field = match request {
        JobRequest::Simulation { simulation, .. } if simulation.solver.method == Method::Rk4 => {
            "solver.fixed_step"
        }
        JobRequest::Diagnosis { .. } => "system",
        _ => "record_time",
    };
    Err(ApiError::unprocessable(format!(
        "{field}: the job would take about {seconds:.0} s (simulated time × steps × degrees of freedom and balls); this service runs a job for at most {} s (--max-job-seconds)",
        config.max_job_seconds
    ))
    .with_field(field))
}

/// Checks one simulation against the service's limits; `parallel` simulations of it may run
/// at once (a cascade's worker threads).
pub(super) fn check_limits(
    state: &AppState,
    simulation: &SimulationRequest,
    channels: usize,
    parallel: usize,
) -> Result<(), ApiError> {
    let limits = &state.config;
    let simulated = simulation.transient_time + simulation.record_time;
    if simulated > limits.max_simulated_seconds {
        return Err(ApiError::unprocessable(format!(
            "record_time: transient_time + record_time is {simulated} s; this service simulates at most {} s per job (per speed, in a cascade)",
            limits.max_simulated_seconds
        ))
        .with_field("record_time"));
    }
    if simulation.sample_count() > limits.max_samples_per_channel {
        return Err(ApiError::unprocessable(format!(
            "sample_rate_hz: {} samples per channel; this service records at most {}",
            simulation.sample_count(),
            limits.max_samples_per_channel
        ))
        .with_field("sample_rate_hz"));
    }
    if channels > limits.max_channels {
        return Err(ApiError::unprocessable(format!(
            "channels: {channels} channels; this service records at most {}",
            limits.max_channels
        ))
        .with_field("channels"));
    }
    // Bytes per recorded sample: the sample, its FFT buffer slot, its spectrum bin.
    const BYTES_PER_SAMPLE: usize = 24;
    let memory = channels
        .saturating_mul(simulation.sample_count())
        .saturating_mul(BYTES_PER_SAMPLE)
        .saturating_mul(parallel.max(1));
    if memory > limits.max_job_memory {
        return Err(ApiError::unprocessable(format!(
            "channels: {channels} channels of {} samples{} need about {memory} bytes; this service allows {} per job",
            simulation.sample_count(),
            if parallel > 1 {
                format!(" on {parallel} threads")
            } else {
                String::new()
            },
            limits.max_job_memory
        ))
        .with_field("channels"));
    }
    Ok(())
}
