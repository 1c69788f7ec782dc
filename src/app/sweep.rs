//! A spectrum cascade over speed, every speed simulated independently on a pool of threads:
//! checked against the limits, then run now ([`sweep`], the command line) or queued as a job
//! ([`cascade_job`], the service, run through [`crate::jobs`]).

use crate::jobs::JobRequest;
use crate::model::RotorSystem;
use crate::simulation::{
    CascadeRequest, CascadeResult, Progress, SpeedSweep, cascade, prepare_cascade,
};

use super::AppError;
use super::limits::{Limits, SystemSource, check_cost, check_simulation, within};

/// A cascade to run: the system, the request and the worker threads.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub system: RotorSystem,
    pub request: CascadeRequest,
    /// Worker threads, at least 1.
    pub threads: usize,
}

/// Bytes of the result per number, as JSON: every point's spectra.
const BYTES_PER_VALUE: usize = 24;

impl Sweep {
    /// The system named or given and the sweep, checked: the system's size, the cascade's own
    /// rules, at most `max_cascade_points` points, one speed's simulation within the limits
    /// on as many threads as run at once, and the result within `max_job_memory`. It runs on
    /// the limits' threads, or fewer when it has fewer points.
    pub fn checked(
        source: SystemSource,
        request: CascadeRequest,
        limits: &Limits,
    ) -> Result<Self, AppError> {
        let system = source.checked(limits)?;
        let prepared = prepare_cascade(&system, &request)?;
        let points = prepared.point_count();
        let limit = limits.max_cascade_points;
        within("speeds", points, limit, || {
            format!("{points} points; this service simulates at most {limit} per cascade")
        })?;
        let threads = points.min(limits.threads).max(1);
        let channels = prepared.channel_count();
        let first = request.simulation(prepared.first_point().clone());
        check_simulation(limits, &first, channels, threads)?;
        let bins = prepared.frequency_grid().bins;
        let result = points
            .saturating_mul(channels)
            .saturating_mul(bins)
            .saturating_mul(BYTES_PER_VALUE);
        within("max_frequency_hz", result, limits.max_job_memory, || {
            format!(
                "{points} speeds × {channels} channels × {bins} frequency bins make a result of about {result} bytes; this service allows {} per job (lower max_frequency_hz or record_time, or split the sweep)",
                limits.max_job_memory
            )
        })?;
        Ok(Self {
            system,
            request,
            threads,
        })
    }

    /// The sweep as a job whose estimated cost is within the limits; `measured` is a
    /// measured run-up's cascade to put beside the model's in the result.
    pub fn into_job(
        self,
        measured: Option<CascadeResult>,
        limits: &Limits,
    ) -> Result<JobRequest, AppError> {
        let job = JobRequest::Cascade {
            system: self.system,
            cascade: self.request,
            measured: measured.map(Box::new),
        };
        check_cost(limits, &job)?;
        Ok(job)
    }

    /// How many speeds the sweep asks for.
    pub fn speeds(&self) -> usize {
        match &self.request.speeds {
            SpeedSweep::Range { steps, .. } => *steps,
            SpeedSweep::Points(points) => points.len(),
        }
    }
}

/// The sweep checked as [`Sweep::checked`] does, as a job.
pub fn cascade_job(
    source: SystemSource,
    request: CascadeRequest,
    limits: &Limits,
) -> Result<JobRequest, AppError> {
    Sweep::checked(source, request, limits)?.into_job(None, limits)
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
