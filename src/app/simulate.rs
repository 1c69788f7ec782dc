//! A simulation of a rotor system at fixed speeds, run now (the service runs it as a job,
//! through [`crate::jobs`]).

use crate::model::RotorSystem;
use crate::simulation::{Progress, SimulationRequest, SimulationResult};

use super::AppError;

/// A simulation to run: the system and the request.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub system: RotorSystem,
    pub request: SimulationRequest,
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
