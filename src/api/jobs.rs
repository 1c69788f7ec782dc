//! `GET /v1/jobs`, `GET /v1/jobs/{id}`, `POST /v1/jobs/{id}/cancel`, `DELETE /v1/jobs/{id}`.

use axum::Json;
use axum::extract::{Path, State};
use std::time::Duration;

use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::extract::ApiQuery;
use crate::jobs::{JobRecord, JobState, JobView};
use crate::simulation::SimulationRequest;

/// A job. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct Job {
    /// The job's id, a UUID.
    pub id: String,
    /// What the job does: `simulation`, `cascade` or `diagnosis` (a model-based one).
    pub kind: String,
    /// Where the job is in its life.
    pub state: JobState,
    /// Fraction of the simulated time done, 0 to 1, as the replica running the job last
    /// stored it (every second): the same from every replica.
    pub progress: f64,
    /// When the job was submitted, s since the Unix epoch.
    pub created_at: f64,
    /// When it last started running, s since the Unix epoch.
    pub started_at: Option<f64>,
    /// When it ended, s since the Unix epoch.
    pub finished_at: Option<f64>,
    /// How many times the job has been started (more than 1 after a restart, or after the
    /// replica running it died).
    pub attempts: u32,
    /// The replica that runs the job, or ran it last: its name and a suffix unique to its
    /// start. Absent while the job has never started.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replica: Option<String>,
    /// Why the job failed: a code, the field at fault, the detail, and the integrator's
    /// statistics when it stopped.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<crate::jobs::JobFailure>,
    /// The result once succeeded. For a simulation: per channel the labelled spectrum
    /// (frequencies in Hz, amplitudes in m) and the rub verdict; per limiter the rub statistics
    /// (impacts, contact fraction 0 to 1, largest normal force in N); the solver statistics.
    /// For a cascade: per speed each channel's spectrum on a common grid, and each labelled
    /// line's amplitude against speed. For a diagnosis: its report, the verdict from the
    /// machine's simulated family.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<JobResult>)]
    pub result: Option<serde_json::Value>,
    /// A succeeded simulation run with `include_waveforms`: each channel's samples, served
    /// from their own resource (they are not in `result`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub waveforms: Option<Vec<WaveformLink>>,
    /// Where to poll the job.
    pub href: String,
}

/// Where one channel's recorded samples are.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct WaveformLink {
    /// The node's id.
    pub node: u32,
    /// `x` or `y`.
    pub direction: crate::simulation::Direction,
    /// Samples, displacement in m.
    pub samples: u64,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Time of the first sample, s (the end of the transient).
    pub start_time_s: f64,
    /// `GET` it: little-endian f64 (`application/octet-stream`), or CSV with `Accept: text/csv`.
    pub href: String,
}

/// The waveform links of a succeeded simulation that kept its samples.
pub(super) fn waveform_links(record: &JobRecord) -> Option<Vec<WaveformLink>> {
    if record.kind != "simulation" || record.state != JobState::Succeeded {
        return None;
    }
    let simulation: SimulationRequest =
        serde_json::from_value(record.request.get("simulation")?.clone()).ok()?;
    if !simulation.include_waveforms {
        return None;
    }
    let channels = record.result.as_ref()?.get("channels")?.as_array()?;
    let links = channels.iter().enumerate().filter_map(|(index, channel)| {
        Some(WaveformLink {
            node: u32::try_from(channel.get("node")?.as_u64()?).ok()?,
            direction: serde_json::from_value(channel.get("direction")?.clone()).ok()?,
            samples: simulation.sample_count() as u64,
            sample_rate_hz: simulation.sample_rate_hz,
            start_time_s: simulation.transient_time,
            href: format!("/v1/jobs/{}/waveforms/{index}", record.id),
        })
    });
    Some(links.collect())
}

/// Job `id` once it has succeeded: 404 when there is none, 409 naming `what` (its plots, its
/// waveforms) while it has not succeeded.
pub(super) async fn succeeded_job(
    state: &AppState,
    id: &str,
    what: &str,
) -> Result<JobRecord, ApiError> {
    let record = state
        .runner
        .get(id)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no job with id {id}")))?
        .record;
    if record.state != JobState::Succeeded {
        return Err(ApiError::new(
            Code::JobNotSucceeded,
            format!(
                "job {id} is {}; {what} exist once it has succeeded",
                record.state.as_str()
            ),
        ));
    }
    Ok(record)
}

/// A job's result, as the job's `kind` says: a simulation's or a cascade's.
// It describes `Job::result`, which the store keeps as the JSON the core wrote.
#[derive(Serialize, ToSchema)]
#[serde(untagged)]
#[allow(dead_code, clippy::large_enum_variant)] // Never built: the document is what it is for.
pub enum JobResult {
    Simulation(crate::simulation::SimulationResult),
    Cascade(crate::simulation::CascadeResult),
    Diagnosis(crate::diagnosis::DiagnosisReport),
}

impl Job {
    pub fn from_record(record: JobRecord, progress: f64) -> Self {
        Self {
            waveforms: waveform_links(&record),
            href: format!("/v1/jobs/{}", record.id),
            id: record.id,
            kind: record.kind,
            state: record.state,
            progress,
            created_at: record.created_at,
            started_at: record.started_at,
            finished_at: record.finished_at,
            attempts: record.attempts,
            replica: record.replica,
            error: record.error,
            result: record.result,
        }
    }
}

impl From<JobView> for Job {
    fn from(view: JobView) -> Self {
        Self::from_record(view.record, view.progress)
    }
}

/// A page of jobs, newest first (without their results).
#[derive(Debug, Serialize, Deserialize, ToSchema)]
pub struct JobPage {
    /// This page's jobs.
    pub jobs: Vec<Job>,
    /// Jobs in all.
    pub total: u64,
    /// Jobs skipped before this page.
    pub offset: u64,
    /// Jobs per page.
    pub limit: u64,
    /// The next page, when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub next: Option<String>,
}

/// Paging of `GET /v1/jobs`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct PageQuery {
    /// Jobs to skip (default 0).
    #[serde(default)]
    #[param(minimum = 0, maximum = 9_223_372_036_854_775_807_i64)]
    pub offset: u64,
    /// Jobs per page, 1 to 100 (default 20).
    #[serde(default = "default_limit")]
    #[param(minimum = 1, maximum = 100)]
    pub limit: u64,
}

fn default_limit() -> u64 {
    20
}

/// Largest page.
const MAX_LIMIT: u64 = 100;

/// List recent jobs, newest first.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", params(PageQuery),
    responses(
        (status = 200, description = "A page of jobs", body = JobPage),
        (status = 400, description = "Bad paging", body = Problem, content_type = "application/problem+json")))]
pub async fn list_jobs(
    State(state): State<AppState>,
    ApiQuery(page): ApiQuery<PageQuery>,
) -> Result<Json<JobPage>, ApiError> {
    if !(1..=MAX_LIMIT).contains(&page.limit) {
        return Err(ApiError::new(
            Code::BadQuery,
            format!(
                "limit: must be between 1 and {MAX_LIMIT}, got {}",
                page.limit
            ),
        )
        .with_field("limit"));
    }
    if i64::try_from(page.offset).is_err() {
        return Err(ApiError::new(
            Code::BadQuery,
            format!("offset: must be at most {}, got {}", i64::MAX, page.offset),
        )
        .with_field("offset"));
    }
    let (views, total) = state.runner.list(page.offset, page.limit).await?;
    let jobs: Vec<Job> = views.into_iter().map(Job::from).collect();
    let end = page.offset.saturating_add(jobs.len() as u64);
    Ok(Json(JobPage {
        next: (end < total).then(|| format!("/v1/jobs?offset={end}&limit={}", page.limit)),
        jobs,
        total,
        offset: page.offset,
        limit: page.limit,
    }))
}

/// A job: its state, progress while running, and its result or error.
#[utoipa::path(get, path = "/v1/jobs/{id}", tag = "jobs",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The job", body = Job),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json")))]
pub async fn get_job(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<Job>, ApiError> {
    state
        .runner
        .get(&id)
        .await?
        .map(|view| Json(view.into()))
        .ok_or_else(|| ApiError::not_found(format!("no job with id {id}")))
}

/// Cancel a queued or running job, and keep it. A queued job ends at once; a running one at
/// its next step. The job stays, as `cancelled`, until it is deleted or the retention removes
/// it.
#[utoipa::path(post, path = "/v1/jobs/{id}/cancel", tag = "jobs",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 202, description = "Cancellation under way; the job as it stands", body = Job),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has already ended", body = Problem, content_type = "application/problem+json")))]
pub async fn cancel_job(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<(StatusCode, Json<Job>), ApiError> {
    state.runner.cancel(&id).await?;
    let view = state
        .runner
        .get(&id)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no job with id {id}")))?;
    Ok((StatusCode::ACCEPTED, Json(view.into())))
}

/// How long a delete waits for a running job to stop before it removes the job anyway.
const DELETE_GRACE: Duration = Duration::from_secs(5);

/// Delete a job and its result, cancelling it first if it is queued or running. Afterwards
/// the job answers 404.
#[utoipa::path(delete, path = "/v1/jobs/{id}", tag = "jobs",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 204, description = "The job and its result are gone"),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json")))]
pub async fn delete_job(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    match state.runner.delete(&id, DELETE_GRACE).await? {
        true => Ok(StatusCode::NO_CONTENT),
        false => Err(ApiError::not_found(format!("no job with id {id}"))),
    }
}
