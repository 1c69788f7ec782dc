//! What the service takes on: a rotor system's size, checked before anything else reads it,
//! and a job's cost, estimated before the job is queued. A job that outruns its estimate is
//! still stopped by the runner's wall-clock limit (`--max-job-seconds`).

use super::error::ApiError;
use super::{AppState, ServiceConfig};
use crate::jobs::JobRequest;
use crate::model::{BearingKind, RotorSystem};
use crate::simulation::SimulationRequest;
use crate::simulation::cost::{StepBound, degrees_of_freedom};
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

/// Refuses a job whose estimated wall time is over the service's limit per job, naming what
/// bounds its steps: the fixed step, the tolerance, or the system's stiffest mode (then with
/// its frequency, its body and the stable step it allows).
pub(super) fn check_cost(config: &ServiceConfig, request: &JobRequest) -> Result<(), ApiError> {
    let estimate = request.estimate(config.max_running());
    let seconds = estimate.wall_seconds;
    if seconds <= config.max_job_seconds {
        return Ok(());
    }
    let stiff = estimate.bound == StepBound::Stiffness;
    let field = match request {
        _ if stiff => "system",
        JobRequest::Simulation { simulation, .. } if simulation.solver.method == Method::Rk4 => {
            "solver.fixed_step"
        }
        JobRequest::Diagnosis { .. } => "system",
        _ => "record_time",
    };
    let why = match estimate.stiffest.filter(|_| stiff) {
        Some(mode) => format!(
            "its stiffest mode, on {} (ω ≥ {:.3e} rad/s, from the stiffness of its springs, bearings and contacts over its mass), bounds an explicit step to {:.3e} s, {:.3e} right-hand-side evaluations per simulated second of {:.2e} s each",
            request.system().map_or_else(
                || mode.body.to_string(),
                |system| body_name(system, mode.body)
            ),
            mode.omega,
            mode.stable_step,
            estimate.evaluations_per_second,
            estimate.evaluation_seconds,
        ),
        None => format!(
            "simulated time × {:.3e} right-hand-side evaluations per simulated second × {:.2e} s each, from the degrees of freedom and balls",
            estimate.evaluations_per_second, estimate.evaluation_seconds,
        ),
    };
    Err(ApiError::unprocessable(format!(
        "{field}: the job would take about {seconds:.0} s ({} simulated s; {why}); this service runs a job for at most {} s (--max-job-seconds)",
        request.simulated_seconds(),
        config.max_job_seconds
    ))
    .with_field(field))
}

/// A body of `system` as the request names it: `node 3`, `pedestal w`.
fn body_name(system: &RotorSystem, body: usize) -> String {
    match system.nodes.get(body) {
        Some(node) => format!("node {}", node.id),
        None => system
            .pedestals
            .get(body - system.nodes.len())
            .map_or_else(|| format!("body {body}"), |p| format!("pedestal {}", p.id)),
    }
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
