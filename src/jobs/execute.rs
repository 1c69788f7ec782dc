//! A job's computation on the blocking pool: the simulation, cascade or diagnosis it asks
//! for, with progress and cancellation through the engine's hooks, its result counted against
//! the size cap as it is written.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use serde::Serialize;

use super::failure::{FailureCode, JobFailure};
use super::request::JobRequest;
use crate::assessment::{
    AssessmentError, PopulationCache, PopulationSettings, diagnose_against_model_cached,
};
use crate::simulation::{CascadeError, Progress, SimulationError, cascade, simulate};

/// What a running job's computation reads and writes while it runs.
pub(crate) struct Controls {
    /// Set to stop the computation at its next step.
    pub cancel: AtomicBool,
    /// Fraction done, as f64 bits.
    pub progress: AtomicU64,
}

/// How a job's computation ended without a result.
pub(crate) enum Failure {
    Cancelled,
    Error(JobFailure),
}

impl From<SimulationError> for Failure {
    fn from(error: SimulationError) -> Self {
        match error {
            error if error.is_cancelled() => Self::Cancelled,
            other => Self::Error((&other).into()),
        }
    }
}

impl From<AssessmentError> for Failure {
    fn from(error: AssessmentError) -> Self {
        match error {
            error if error.is_cancelled() => Self::Cancelled,
            AssessmentError::Simulation(e) => e.into(),
            other => Self::Error((&other).into()),
        }
    }
}

impl From<CascadeError> for Failure {
    fn from(error: CascadeError) -> Self {
        match error {
            CascadeError::Simulation(e) => e.into(),
            other => Self::Error((&other).into()),
        }
    }
}

/// A job's computation done: its result as JSON, and the waveforms kept apart from it.
pub(crate) struct Computed {
    pub result: serde_json::Value,
    pub waveforms: Vec<Vec<f64>>,
}

/// The model's cascade over a measured run-up's speeds, with the run-up's cascade beside it
/// under `measured`.
#[derive(Serialize)]
struct Compared<'m> {
    #[serde(flatten)]
    model: crate::simulation::CascadeResult,
    measured: &'m crate::simulation::CascadeResult,
}

/// Counts the bytes written to it.
struct ByteCount(usize);

impl std::io::Write for ByteCount {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0 += bytes.len();
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A result as JSON, once its size, counted as it is written, is within `max_bytes`.
fn kept_result(result: &impl Serialize, max_bytes: usize) -> Result<serde_json::Value, Failure> {
    let mut count = ByteCount(0);
    serde_json::to_writer(&mut count, result).expect("results serialise");
    if count.0 > max_bytes {
        return Err(Failure::Error(JobFailure::new(
            FailureCode::ResultTooLarge,
            format!(
                "the result is {} bytes of JSON; this service keeps at most {max_bytes} per job (--max-job-memory)",
                count.0
            ),
        )));
    }
    Ok(serde_json::to_value(result).expect("results serialise"))
}

/// What a job's computation may use: its threads, the largest result it may keep, and the
/// replica's populations kept for model-based verdicts.
pub(crate) struct Budget<'a> {
    pub threads: usize,
    pub max_result_bytes: usize,
    pub populations: &'a PopulationCache,
}

/// Runs a job's computation within `budget`.
pub(crate) fn execute(
    request: &JobRequest,
    live: &Controls,
    budget: &Budget<'_>,
) -> Result<Computed, Failure> {
    let &Budget {
        threads,
        max_result_bytes,
        populations,
    } = budget;
    let mut report = |fraction: f64| {
        live.progress.store(fraction.to_bits(), Ordering::Relaxed);
    };
    let progress = Progress {
        report: &mut report,
        cancel: &live.cancel,
    };
    let mut waveforms = Vec::new();
    let result = match request {
        JobRequest::Simulation { system, simulation } => {
            let mut result = simulate(system, simulation, progress)?;
            // Samples are kept apart, as binary, and served from their own resource.
            waveforms = result
                .channels
                .iter_mut()
                .filter_map(|c| c.samples.take())
                .collect();
            kept_result(&result, max_result_bytes)?
        }
        JobRequest::Cascade {
            system,
            cascade: c,
            measured,
        } => {
            let model = cascade(system, c, threads, progress)?;
            match measured {
                None => kept_result(&model, max_result_bytes)?,
                Some(measured) => kept_result(&Compared { model, measured }, max_result_bytes)?,
            }
        }
        JobRequest::MeasuredCascade { measured } => kept_result(measured, max_result_bytes)?,
        JobRequest::Diagnosis {
            system,
            diagnosis,
            rigs,
        } => {
            let settings = PopulationSettings {
                threads,
                rigs: *rigs,
                ..PopulationSettings::default()
            };
            let report =
                diagnose_against_model_cached(system, diagnosis, settings, progress, populations)?;
            kept_result(&report, max_result_bytes)?
        }
    };
    Ok(Computed { result, waveforms })
}
