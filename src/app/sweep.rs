//! A spectrum cascade over speed, every speed simulated independently on a pool of threads,
//! run now (the service runs it as a job, through [`crate::jobs`]).

use crate::model::RotorSystem;
use crate::simulation::{CascadeRequest, CascadeResult, Progress, SpeedSweep, cascade};

use super::AppError;

/// A cascade to run: the system, the request and the worker threads.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub system: RotorSystem,
    pub request: CascadeRequest,
    /// Worker threads, at least 1.
    pub threads: usize,
}

impl Sweep {
    /// How many speeds the sweep asks for.
    pub fn speeds(&self) -> usize {
        match &self.request.speeds {
            SpeedSweep::Range { steps, .. } => *steps,
            SpeedSweep::Points(points) => points.len(),
        }
    }
}

/// Runs the cascade, reporting the fraction of speeds done.
pub fn sweep(sweep: &Sweep, progress: Progress<'_>) -> Result<CascadeResult, AppError> {
    if sweep.threads == 0 {
        return Err(AppError::refused("threads", "must be at least 1"));
    }
    Ok(cascade(
        &sweep.system,
        &sweep.request,
        sweep.threads,
        progress,
    )?)
}
