//! `POST /v1/cascades`: a spectrum cascade over speed as a job.

use axum::Extension;
use axum::extract::{FromRequest, Multipart, Request, State};
use axum::response::Response;
use serde::Deserialize;
use utoipa::ToSchema;

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::extract::{ApiQuery, JsonBody, media_type, off_runtime};
use super::jobs::Job;
use super::runups::{RUNUP_PARTS, RunupUpload, read_runup};
use super::slot::RequestSlot;
use super::submit::{Intake, WaitQuery, checked_wait, submit};
use super::upload::read_parts;
use crate::app::limits::SystemSource;
use crate::app::runup::runup_job;
use crate::app::sweep::cascade_job;
use crate::model::RotorSystem;
use crate::simulation::{CascadeRequest, Channel, SolverSettings, SpeedSweep, Start};

/// A spectrum cascade: the rotor system simulated at every speed of a sweep.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"preset": "dual-rotor-rig",
    "speeds": {"range": {"lp_rpm_start": 1000, "lp_rpm_stop": 3200, "steps": 12, "speed_ratio": 1.58}},
    "transient_time": 1.0, "record_time": 1.0, "channels": [{"node": 5, "direction": "y"}]}))]
pub struct CascadeJobRequest {
    /// A preset's name (`dual-rotor-rig`); give this or `system`.
    pub preset: Option<String>,
    /// A rotor system in SI units, as `GET /v1/presets/{name}` returns one; give this or
    /// `preset`.
    pub system: Option<RotorSystem>,
    /// The speeds: `{"range": {"lp_rpm_start", "lp_rpm_stop", "steps", "speed_ratio"}}` (the
    /// first rotor from start to stop, the second at speed_ratio × the first) or
    /// `{"points": [{"lp": 2000, "hp": 3160}, …]}` (rpm by rotor id).
    pub speeds: SpeedSweep,
    /// Time simulated and discarded before each record, s (default 2).
    #[serde(default = "crate::simulation::defaults::transient_time")]
    #[schema(minimum = 0.0)]
    pub transient_time: f64,
    /// Time recorded at each speed, s (default 2).
    #[serde(default = "crate::simulation::defaults::record_time")]
    #[schema(exclusive_minimum = 0.0)]
    pub record_time: f64,
    /// Sample rate of each record, Hz (default 5000).
    #[serde(default = "crate::simulation::defaults::sample_rate_hz")]
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: f64,
    /// Highest frequency kept in the spectra, Hz (default 250; at most half the sample rate).
    #[serde(default = "crate::simulation::defaults::max_frequency_hz")]
    #[schema(exclusive_minimum = 0.0)]
    pub max_frequency_hz: f64,
    /// Channels to record; empty is x and y of every node that carries an unbalance.
    #[serde(default)]
    pub channels: Vec<Channel>,
    /// Where each speed's integration starts: `rest` (default) or `static_equilibrium`.
    #[serde(default)]
    pub start: Start,
    /// Integrator settings (defaults: Dormand–Prince, rtol 1e-6).
    #[serde(default)]
    pub solver: SolverSettings,
}

impl CascadeJobRequest {
    /// The rotor system named or given, and the sweep.
    fn into_parts(self) -> (SystemSource, CascadeRequest) {
        let source = SystemSource {
            preset: self.preset,
            system: self.system,
        };
        let cascade = CascadeRequest {
            speeds: self.speeds,
            transient_time: self.transient_time,
            record_time: self.record_time,
            sample_rate_hz: self.sample_rate_hz,
            max_frequency_hz: self.max_frequency_hz,
            channels: self.channels,
            start: self.start,
            solver: self.solver,
        };
        (source, cascade)
    }
}

/// Submit a spectrum cascade. Every speed is simulated independently, in parallel on up to
/// the service's running-job limit of threads; the job's progress counts finished speeds.
/// Answers `202 Accepted` with the job and its `Location`; with `?wait=S`, `200` with the
/// ended job if it ends within S seconds. The result holds, per speed, each channel's
/// amplitude spectrum (m) on a common frequency grid, its labelled peaks and verdict; and per
/// labelled component (N1, N2, N2-N1, …) its amplitude against speed.
///
/// Rules beyond the schema, each answered 422 naming the field: those of a simulation, for
/// every speed; every point of `speeds.points` names every rotor; `max_frequency_hz` is at most
/// half the sample rate; speeds × channels × frequency bins × 24 bytes is within
/// `--max-job-memory`; the estimated wall time over the worker threads is within
/// `--max-job-seconds`.
///
/// A `multipart/form-data` upload is a measured run-up (a `file` part, with `channel`, `tach`
/// and the other parts of a diagnosis upload as fields): it is cut into windows and order
/// tracked as `runup` is in a diagnosis, and its cascade is the job's result, in the same
/// shape (each window a point at its mean speeds, amplitudes in the record's units), drawn
/// by the same plots. With a machine (`preset` or `system`) and `node`, the model's cascade
/// is simulated over the windows' speeds, each speed recorded as long as a window, and the
/// result is the model's cascade with the measured one beside it under `measured`; draw
/// that with `?source=measured`. Refused as a diagnosis upload is (422 naming the part), and
/// as a cascade is, over the model's points.
#[utoipa::path(post, path = "/v1/cascades", tag = "simulations", params(WaitQuery, ("Idempotency-Key" = Option<String>, Header, description = super::idempotency::KEY_PARAMETER)),
    request_body(content(
        (CascadeJobRequest = "application/json"),
        (RunupUpload = "multipart/form-data")),
        description = "A sweep to simulate, or a measured run-up's record to analyse (and to simulate the machine over its speeds)"),
    responses(
        (status = 200, description = "The job, ended within the wait", body = Job),
        (status = 202, description = "The job, accepted", body = Job, headers(("Location" = String, description = "The job's URL"))),
        (status = 400, description = "Malformed JSON or query", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A request with this Idempotency-Key is still under way, or the resource it made was deleted since", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An invalid system or sweep, or over a limit", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full", body = Problem, content_type = "application/problem+json", headers(("Retry-After" = u64, description = "Seconds")))))]
pub async fn submit_cascade(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<WaitQuery>,
    slot: Option<Extension<RequestSlot>>,
    intake: Intake,
    request: Request,
) -> Result<Response, ApiError> {
    let wait = checked_wait(&state, query.wait)?;
    let limits = state.config.limits();
    if media_type(request.headers()).as_deref() == Some("multipart/form-data") {
        let multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| ApiError::new(Code::MalformedMultipart, e.body_text()))?;
        let parts = read_parts(multipart, &RUNUP_PARTS, &[]).await?;
        let config = state.config.clone();
        let request = off_runtime(move || {
            let runup = read_runup(parts, &config)?;
            Ok(runup_job(runup, &limits)?)
        })
        .await?;
        return submit(&state, request, wait, slot.as_deref(), intake).await;
    }
    let body = JsonBody::from_request(request, &state).await?;
    let request = off_runtime(move || {
        let (source, cascade) = body.parse::<CascadeJobRequest>()?.into_parts();
        Ok(cascade_job(source, cascade, &limits)?)
    })
    .await?;
    submit(&state, request, wait, slot.as_deref(), intake).await
}
