//! A simulation of a rotor system at fixed speeds: checked against the limits, then run now
//! ([`simulate`], the command line) or queued as a job ([`simulation_job`], the service, run
//! through [`crate::jobs`]).

use crate::jobs::JobRequest;
use crate::model::RotorSystem;
use crate::simulation::{Progress, SimulationRequest, SimulationResult, prepare};

use super::AppError;
use super::limits::{Limits, SystemSource, check_cost, check_simulation};

/// A simulation to run: the system and the request.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub system: RotorSystem,
    pub request: SimulationRequest,
}

impl Simulation {
    /// The system named or given and the request, checked: the system's size, the request's
    /// own rules (speeds, channels, times, sample rate, solver), then the limits on one
    /// simulation.
    pub fn checked(
        source: SystemSource,
        request: SimulationRequest,
        limits: &Limits,
    ) -> Result<Self, AppError> {
        let system = source.checked(limits)?;
        // The request's own checks first, so that the limits compare sound numbers.
        let prepared = prepare(&system, &request)?;
        check_simulation(limits, &request, prepared.channel_count(), 1)?;
        Ok(Self { system, request })
    }
}

/// The simulation checked as [`Simulation::checked`] does, as a job whose estimated cost is
/// within the limits.
pub fn simulation_job(
    source: SystemSource,
    request: SimulationRequest,
    limits: &Limits,
) -> Result<JobRequest, AppError> {
    let Simulation { system, request } = Simulation::checked(source, request, limits)?;
    let job = JobRequest::Simulation {
        system,
        simulation: request,
    };
    check_cost(limits, &job)?;
    Ok(job)
}

/// Runs the simulation; its samples are kept in the result only if `request.include_waveforms`.
pub fn simulate(
    simulation: &Simulation,
    progress: Progress<'_>,
) -> Result<SimulationResult, AppError> {
    Ok(crate::simulation::simulate(
        &simulation.system,
        &simulation.request,
        progress,
    )?)
}
