//! `POST /v1/simulations`: a simulation as a job.

use std::collections::BTreeMap;
use std::time::Duration;

use axum::Extension;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;
use utoipa::{IntoParams, ToSchema};

use super::AppState;
use super::admission::{check_cost, check_size};
use super::error::{ApiError, Code, Problem};
use super::extract::{ApiQuery, JsonBody, located, off_runtime};
use super::jobs::Job;
use super::openapi::RequestSlot;
use crate::jobs::JobRequest;
use crate::model::{RotorSystem, preset};
use crate::simulation::{Channel, SimulationRequest, SolverSettings, Start, prepare};

/// A simulation of a rotor system at fixed speeds.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160},
    "transient_time": 1.0, "record_time": 1.0, "channels": [{"node": 7, "direction": "y"}]}))]
pub struct SimulationJobRequest {
    /// A preset's name (`dual-rotor-rig`); give this or `system`.
    pub preset: Option<String>,
    /// A rotor system in SI units (m, kg, s, N/m, N·s/m, Pa, rad), as `GET /v1/presets/{name}`
    /// returns one; give this or `preset`.
    pub system: Option<RotorSystem>,
    /// Speed of every rotor, rpm, by rotor id.
    #[schema(example = json!({"lp": 2000, "hp": 3160}))]
    pub speeds_rpm: BTreeMap<String, f64>,
    /// Time simulated and discarded before the record, s (default 2).
    #[serde(default = "crate::simulation::defaults::transient_time")]
    #[schema(minimum = 0.0)]
    pub transient_time: f64,
    /// Time recorded, s (default 2).
    #[serde(default = "crate::simulation::defaults::record_time")]
    #[schema(exclusive_minimum = 0.0)]
    pub record_time: f64,
    /// Sample rate of the record, Hz (default 5000).
    #[serde(default = "crate::simulation::defaults::sample_rate_hz")]
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: f64,
    /// Channels to record: `{"node": 7, "direction": "y"}`; empty is x and y of every node
    /// that carries an unbalance.
    #[serde(default)]
    pub channels: Vec<Channel>,
    /// Where the integration starts: `rest` at X = 0 (the default) or `static_equilibrium`
    /// under gravity.
    #[serde(default)]
    pub start: Start,
    /// Integrator settings (defaults: Dormand–Prince, rtol 1e-6).
    #[serde(default)]
    pub solver: SolverSettings,
    /// Whether each channel's samples (m) are returned.
    #[serde(default)]
    pub include_waveforms: bool,
}

/// `?wait=S`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct WaitQuery {
    /// Wait up to this many seconds (capped by the service's `--max-wait`, default 30) for
    /// the job to end; answered 200 with the ended job if it does, 202 otherwise.
    #[param(minimum = 0.0)]
    pub wait: Option<f64>,
}

/// The rotor system of a job request: a preset by name, or the system given.
pub(super) fn resolve_system(
    preset_name: Option<String>,
    system: Option<RotorSystem>,
) -> Result<RotorSystem, ApiError> {
    match (preset_name, system) {
        (Some(name), None) => preset(&name).ok_or_else(|| {
            ApiError::unprocessable(format!("preset: there is no preset named {name:?}"))
                .with_field("preset")
        }),
        (None, Some(system)) => Ok(system),
        _ => Err(
            ApiError::unprocessable("preset: give exactly one of preset and system")
                .with_field("preset"),
        ),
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

impl SimulationJobRequest {
    /// The rotor system and the simulation, checked against the service's limits.
    fn into_job(self, state: &AppState) -> Result<JobRequest, ApiError> {
        let system = resolve_system(self.preset, self.system)?;
        check_size(&state.config, &system)?;
        let simulation = SimulationRequest {
            speeds_rpm: self.speeds_rpm,
            transient_time: self.transient_time,
            record_time: self.record_time,
            sample_rate_hz: self.sample_rate_hz,
            channels: self.channels,
            start: self.start,
            solver: self.solver,
            include_waveforms: self.include_waveforms,
        };
        // The request's own checks first, so that the limits compare sound numbers.
        let prepared = prepare(&system, &simulation)?;
        check_limits(state, &simulation, prepared.channel_count(), 1)?;
        let job = JobRequest::Simulation { system, simulation };
        check_cost(&state.config, &job)?;
        Ok(job)
    }
}

/// Submit a simulation. Answers `202 Accepted` with the job and its `Location`; with
/// `?wait=S`, `200` with the ended job if it ends within S seconds.
///
/// Rules beyond the schema, each answered 422 naming the field: the rotor system is
/// consistent (ids unique, segments join nodes of one rotor, bearings and unbalances name
/// nodes and supports that exist, every number physical); `speeds_rpm` gives every rotor a
/// speed and names no other; each channel's node exists; `transient_time + record_time` is at
/// most the service's `--max-simulated-seconds` (default 60); `record_time × sample_rate_hz`
/// is between 16 and the service's `--max-samples-per-channel` (default 1 000 000) samples;
/// `sample_rate_hz` is more than twice every rotor's frequency;
/// channels × samples × 24 bytes is within `--max-job-memory` (default 1 GiB); the system has
/// at most `--max-nodes` nodes (default 200), 2 × (nodes + pedestals) ≤
/// `--max-degrees-of-freedom` (default 500) and `--max-balls-per-bearing` balls per bearing
/// (default 64); the job's estimated wall time (simulated time × right-hand-side evaluations
/// per second × the cost of one, from its degrees of freedom and balls) is within
/// `--max-job-seconds` (default 600), which also stops a job that runs longer. A static
/// equilibrium start is solved in the job: one that is not found fails the job (`start`).
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations", params(WaitQuery),
    request_body = SimulationJobRequest,
    responses(
        (status = 200, description = "The job, ended within the wait", body = Job),
        (status = 202, description = "The job, accepted", body = Job, headers(("Location" = String, description = "The job's URL"))),
        (status = 400, description = "Malformed JSON or query", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An invalid system or simulation, or over a limit", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full", body = Problem, content_type = "application/problem+json", headers(("Retry-After" = u64, description = "Seconds")))))]
pub async fn submit_simulation(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<WaitQuery>,
    slot: Option<Extension<RequestSlot>>,
    body: JsonBody,
) -> Result<Response, ApiError> {
    let wait = checked_wait(&state, query.wait)?;
    let checking = state.clone();
    let request = off_runtime(move || {
        let body: SimulationJobRequest = body.parse()?;
        body.into_job(&checking)
    })
    .await?;
    submit(&state, request, wait, slot.as_deref()).await
}

/// `wait` seconds checked (not negative, finite) and capped by the service.
pub(super) fn checked_wait(state: &AppState, wait: Option<f64>) -> Result<Option<f64>, ApiError> {
    match wait {
        None => Ok(None),
        Some(s) if s.is_finite() && s >= 0.0 => Ok(Some(s.min(state.config.max_wait))),
        Some(s) => Err(ApiError::new(
            Code::BadQuery,
            format!("wait: must be a non-negative number of seconds, got {s}"),
        )
        .with_field("wait")),
    }
}

/// Submits a job and answers 202 with it, or 200 once it has ended within `wait` seconds.
///
/// The request gives up its place under the concurrency bound before it waits.
pub(super) async fn submit(
    state: &AppState,
    request: JobRequest,
    wait: Option<f64>,
    slot: Option<&RequestSlot>,
) -> Result<Response, ApiError> {
    let record = state.runner.submit(request).await?;
    if let (Some(slot), Some(_)) = (slot, wait) {
        slot.release();
    }
    let mut status = StatusCode::ACCEPTED;
    let job = match wait {
        Some(seconds)
            if state
                .runner
                .wait(&record.id, Duration::from_secs_f64(seconds))
                .await =>
        {
            let view = state.runner.get(&record.id).await?;
            match view {
                Some(view) if view.record.state.is_final() => {
                    status = StatusCode::OK;
                    Job::from(view)
                }
                Some(view) => Job::from(view),
                None => Job::from_record(record, 0.0),
            }
        }
        _ => Job::from_record(record, 0.0),
    };
    let location = job.href.clone();
    located(status, &location, job)
}
