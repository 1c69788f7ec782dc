//! `POST /v1/simulations`: a simulation as a job.

use std::collections::BTreeMap;

use axum::Extension;
use axum::extract::State;
use axum::response::Response;
use serde::Deserialize;
use utoipa::ToSchema;

use super::AppState;
use super::error::{ApiError, Problem};
use super::extract::{ApiQuery, JsonBody, off_runtime};
use super::jobs::Job;
use super::slot::RequestSlot;
use super::submit::{Intake, WaitQuery, checked_wait, submit};
use crate::app::limits::SystemSource;
use crate::app::simulate::simulation_job;
use crate::model::RotorSystem;
use crate::simulation::{Channel, SimulationRequest, SolverSettings, Start};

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

impl SimulationJobRequest {
    /// The rotor system named or given, and the simulation.
    fn into_parts(self) -> (SystemSource, SimulationRequest) {
        let source = SystemSource {
            preset: self.preset,
            system: self.system,
        };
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
        (source, simulation)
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
/// per second × the cost of one, from its degrees of freedom and balls; the evaluations at
/// least what the stiffest mode's explicit stability limit, 2.8 / ω, allows, or the 422 names
/// `system` with ω and the step) is within
/// `--max-job-seconds` (default 600), which also stops a job that runs longer. A static
/// equilibrium start is solved in the job: one that is not found fails the job (`start`).
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations", params(WaitQuery, ("Idempotency-Key" = Option<String>, Header, description = super::idempotency::KEY_PARAMETER)),
    request_body = SimulationJobRequest,
    responses(
        (status = 200, description = "The job, ended within the wait", body = Job),
        (status = 202, description = "The job, accepted", body = Job, headers(("Location" = String, description = "The job's URL"))),
        (status = 400, description = "Malformed JSON or query", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A request with this Idempotency-Key is still under way, or the resource it made was deleted since", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An invalid system or simulation, or over a limit", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full", body = Problem, content_type = "application/problem+json", headers(("Retry-After" = u64, description = "Seconds")))))]
pub async fn submit_simulation(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<WaitQuery>,
    slot: Option<Extension<RequestSlot>>,
    intake: Intake,
    body: JsonBody,
) -> Result<Response, ApiError> {
    let wait = checked_wait(&state, query.wait)?;
    let limits = state.config.limits();
    let request = off_runtime(move || {
        let (source, simulation) = body.parse::<SimulationJobRequest>()?.into_parts();
        Ok(simulation_job(source, simulation, &limits)?)
    })
    .await?;
    submit(&state, request, wait, slot.as_deref(), intake).await
}
