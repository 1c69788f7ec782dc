//! What a use case takes on: a rotor system's size, checked before anything else reads it, a
//! simulation's length, samples, channels and memory, and a job's cost, estimated before the
//! job is queued. The service's limits come from its settings (each refusal names the flag);
//! the command line runs on [`Limits::unbounded`]. A job that outruns its estimate is still
//! stopped by the runner's wall-clock limit (`--max-job-seconds`).

use crate::jobs::JobRequest;
use crate::model::{BearingKind, RotorSystem, preset};
use crate::simulation::SimulationRequest;
use crate::simulation::cost::{StepBound, degrees_of_freedom};
use crate::solver::Method;

use super::AppError;

/// The limits a request is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Nodes of a rotor system (`--max-nodes`).
    pub max_nodes: usize,
    /// 2 × (nodes + pedestals) of a rotor system (`--max-degrees-of-freedom`).
    pub max_degrees_of_freedom: usize,
    /// Balls of one ball bearing (`--max-balls-per-bearing`).
    pub max_balls_per_bearing: u32,
    /// `transient_time + record_time` of one simulation, s (`--max-simulated-seconds`).
    pub max_simulated_seconds: f64,
    /// Samples of one channel (`--max-samples-per-channel`).
    pub max_samples_per_channel: usize,
    /// Channels of one simulation.
    pub max_channels: usize,
    /// Bytes a job may hold (`--max-job-memory`).
    pub max_job_memory: usize,
    /// A job's estimated wall time, s (`--max-job-seconds`).
    pub max_job_seconds: f64,
    /// Points of a cascade (`--max-cascade-points`).
    pub max_cascade_points: usize,
    /// Threads a job may run on: a cascade's speeds side by side, at least 1.
    pub threads: usize,
    /// Rigs in the population a model-based verdict is judged against
    /// (`--population-rigs`): its cost, and what a diagnosis job simulates.
    pub population_rigs: usize,
}

impl Limits {
    /// No limit but the core's own, on `threads` threads: the command line's.
    pub fn unbounded(threads: usize) -> Self {
        Self {
            max_nodes: usize::MAX,
            max_degrees_of_freedom: usize::MAX,
            max_balls_per_bearing: u32::MAX,
            max_simulated_seconds: f64::INFINITY,
            max_samples_per_channel: usize::MAX,
            max_channels: usize::MAX,
            max_job_memory: usize::MAX,
            max_job_seconds: f64::INFINITY,
            max_cascade_points: usize::MAX,
            threads: threads.max(1),
            population_rigs: crate::assessment::DEFAULT_RIGS,
        }
    }
}

/// The rotor system of a request: a preset by name, or the system given; exactly one.
#[derive(Debug, Clone, Default)]
pub struct SystemSource {
    /// A preset's name (`dual-rotor-rig`).
    pub preset: Option<String>,
    /// A rotor system.
    pub system: Option<RotorSystem>,
}

impl From<RotorSystem> for SystemSource {
    /// The system itself.
    fn from(system: RotorSystem) -> Self {
        Self {
            preset: None,
            system: Some(system),
        }
    }
}

impl SystemSource {
    /// The system named or given; refused (`preset`) for an unknown preset, or for both or
    /// neither given.
    pub fn resolve(self) -> Result<RotorSystem, AppError> {
        match (self.preset, self.system) {
            (Some(name), None) => preset(&name).ok_or_else(|| {
                AppError::refused("preset", format!("there is no preset named {name:?}"))
            }),
            (None, Some(system)) => Ok(system),
            _ => Err(AppError::refused(
                "preset",
                "give exactly one of preset and system",
            )),
        }
    }

    /// [`Self::resolve`], then its size checked against `limits`.
    pub fn checked(self, limits: &Limits) -> Result<RotorSystem, AppError> {
        let system = self.resolve()?;
        check_size(limits, &system)?;
        Ok(system)
    }
}

/// Refuses `field` when `value` is over `limit`, for the reason `reason` gives.
pub fn within<T: PartialOrd>(
    field: impl Into<String>,
    value: T,
    limit: T,
    reason: impl FnOnce() -> String,
) -> Result<(), AppError> {
    if value > limit {
        return Err(AppError::refused(field, reason()));
    }
    Ok(())
}

/// Checks a rotor system's size against the limits. It counts only, in O(n), so it runs
/// before the system is laid out.
pub fn check_size(limits: &Limits, system: &RotorSystem) -> Result<(), AppError> {
    let nodes = system.nodes.len();
    within("system.nodes", nodes, limits.max_nodes, || {
        format!(
            "{nodes} nodes; this service takes at most {} (--max-nodes)",
            limits.max_nodes
        )
    })?;
    let dof = degrees_of_freedom(system);
    within(
        "system.pedestals",
        dof,
        limits.max_degrees_of_freedom,
        || {
            format!(
                "2 × ({nodes} nodes + {} pedestals) = {dof} degrees of freedom; this service takes at most {} (--max-degrees-of-freedom)",
                system.pedestals.len(),
                limits.max_degrees_of_freedom
            )
        },
    )?;
    for (index, bearing) in system.bearings.iter().enumerate() {
        if let BearingKind::Ball { balls, .. } = bearing.kind {
            let field = format!("system.bearings[{index}].balls");
            within(field, balls, limits.max_balls_per_bearing, || {
                format!(
                    "{balls} balls; this service takes at most {} per bearing (--max-balls-per-bearing)",
                    limits.max_balls_per_bearing
                )
            })?;
        }
    }
    Ok(())
}

/// Refuses a job whose estimated wall time is over the limit per job, naming what bounds its
/// steps: the fixed step, the tolerance, or the system's stiffest mode (then with its
/// frequency, its body and the stable step it allows).
pub fn check_cost(limits: &Limits, request: &JobRequest) -> Result<(), AppError> {
    if limits.max_job_seconds == f64::INFINITY {
        return Ok(());
    }
    let estimate = request.estimate(limits.threads);
    let seconds = estimate.wall_seconds;
    if seconds <= limits.max_job_seconds {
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
    Err(AppError::refused(
        field,
        format!(
            "the job would take about {seconds:.0} s ({} simulated s; {why}); this service runs a job for at most {} s (--max-job-seconds)",
            request.simulated_seconds(),
            limits.max_job_seconds
        ),
    ))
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

/// Checks one simulation against the limits; `parallel` simulations of it may run at once (a
/// cascade's worker threads).
pub fn check_simulation(
    limits: &Limits,
    simulation: &SimulationRequest,
    channels: usize,
    parallel: usize,
) -> Result<(), AppError> {
    let simulated = simulation.transient_time + simulation.record_time;
    within(
        "record_time",
        simulated,
        limits.max_simulated_seconds,
        || {
            format!(
                "transient_time + record_time is {simulated} s; this service simulates at most {} s per job (per speed, in a cascade)",
                limits.max_simulated_seconds
            )
        },
    )?;
    let samples = simulation.sample_count();
    within(
        "sample_rate_hz",
        samples,
        limits.max_samples_per_channel,
        || {
            format!(
                "{samples} samples per channel; this service records at most {}",
                limits.max_samples_per_channel
            )
        },
    )?;
    within("channels", channels, limits.max_channels, || {
        format!(
            "{channels} channels; this service records at most {}",
            limits.max_channels
        )
    })?;
    // Bytes per recorded sample: the sample, its FFT buffer slot, its spectrum bin.
    const BYTES_PER_SAMPLE: usize = 24;
    let memory = channels
        .saturating_mul(samples)
        .saturating_mul(BYTES_PER_SAMPLE)
        .saturating_mul(parallel.max(1));
    within("channels", memory, limits.max_job_memory, || {
        let threads = if parallel > 1 {
            format!(" on {parallel} threads")
        } else {
            String::new()
        };
        format!(
            "{channels} channels of {samples} samples{threads} need about {memory} bytes; this service allows {} per job",
            limits.max_job_memory
        )
    })?;
    Ok(())
}
