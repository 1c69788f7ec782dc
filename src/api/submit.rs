//! The path every job takes in: `?wait=` checked, the job submitted and answered 202, or 200
//! once it ends within the wait.

use std::time::Duration;

use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;
use utoipa::IntoParams;

use axum::extract::FromRequestParts;
use axum::http::request::Parts;

use super::AppState;
use super::deadline::Commitment;
use super::error::{ApiError, Code};
use super::extract::located;
use super::idempotency::{self, Fingerprint, replayed, resource_id};
use super::jobs::Job;
use super::slot::RequestSlot;
use crate::app::AppError;
use crate::jobs::{JobRequest, JobView};

/// `?wait=S`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct WaitQuery {
    /// Wait up to this many seconds (capped by the service's `--max-wait`, default 30) for
    /// the job to end; answered 200 with the ended job if it does, 202 otherwise.
    #[param(minimum = 0.0)]
    pub wait: Option<f64>,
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

/// What a job submission brings beside its body: its Idempotency-Key and its commitment to
/// the write (the request timeout's).
pub(super) struct Intake {
    key: Option<String>,
    commitment: Commitment,
}

impl<S: Send + Sync> FromRequestParts<S> for Intake {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(Self {
            key: idempotency::key_of(&parts.headers)?,
            commitment: parts
                .extensions
                .get::<Commitment>()
                .cloned()
                .unwrap_or_else(Commitment::unbounded),
        })
    }
}

/// The route a job kind is submitted to, as idempotency keys are scoped.
fn route(request: &JobRequest) -> &'static str {
    match request {
        JobRequest::Simulation { .. } => "POST /v1/simulations",
        JobRequest::Cascade { .. } | JobRequest::MeasuredCascade { .. } => "POST /v1/cascades",
        JobRequest::Diagnosis { .. } => "POST /v1/diagnoses",
    }
}

/// Submits a job and answers 202 with it, or 200 once it has ended within `wait` seconds.
/// With an Idempotency-Key, a request sent again with the same body is answered with the job
/// the first one queued (`Idempotent-Replayed: true`); a request abandoned at its deadline
/// before the job was queued queues nothing.
///
/// The request gives up its place under the concurrency bound before it waits.
pub(super) async fn submit(
    state: &AppState,
    request: JobRequest,
    wait: Option<f64>,
    slot: Option<&RequestSlot>,
    intake: Intake,
) -> Result<Response, ApiError> {
    let scope = route(&request);
    let mut fingerprint = Fingerprint::new(scope);
    fingerprint.add(
        "request",
        &serde_json::to_vec(&request).map_err(ApiError::internal)?,
    );
    let resource = resource_id(
        state,
        scope.to_owned(),
        intake.key,
        fingerprint,
        &intake.commitment,
    )
    .await?;
    if resource.keyed()
        && let Some(view) = state.runner.get(&resource.id).await?
    {
        resource.stored().await;
        return replay(state, view, wait, slot, &intake.commitment).await;
    }
    resource.check_not_gone("job")?;
    if !intake.commitment.commit() {
        return Err(AppError::Abandoned.into());
    }
    let record = match state.runner.submit_as(resource.id.clone(), request).await {
        Ok(record) => record,
        // Two requests raced with one key (one of them past a stale claim): the other queued it.
        Err(error) => match state.runner.get(&resource.id).await? {
            Some(view) if resource.keyed() => {
                resource.stored().await;
                return replay(state, view, wait, slot, &intake.commitment).await;
            }
            _ => {
                resource.unstored().await;
                return Err(error.into());
            }
        },
    };
    resource.stored().await;
    answer(
        state,
        Job::from_record(record, 0.0),
        wait,
        slot,
        &intake.commitment,
    )
    .await
}

/// The earlier request's job answered again, marked as a replay.
async fn replay(
    state: &AppState,
    view: JobView,
    wait: Option<f64>,
    slot: Option<&RequestSlot>,
    commitment: &Commitment,
) -> Result<Response, ApiError> {
    answer(state, Job::from(view), wait, slot, commitment)
        .await
        .map(replayed)
}

/// Answers a queued job: 202 with it, or 200 once it has ended within `wait` seconds (and
/// before the request's deadline).
async fn answer(
    state: &AppState,
    queued: Job,
    wait: Option<f64>,
    slot: Option<&RequestSlot>,
    commitment: &Commitment,
) -> Result<Response, ApiError> {
    if let (Some(slot), Some(_)) = (slot, wait) {
        slot.release();
    }
    let mut status = if queued.state.is_final() {
        StatusCode::OK
    } else {
        StatusCode::ACCEPTED
    };
    let mut job = queued;
    if let Some(seconds) = wait.filter(|_| status == StatusCode::ACCEPTED) {
        // A committed request is answered with its job even past its deadline: it waits no
        // longer than the deadline leaves.
        let seconds = Duration::from_secs_f64(seconds).min(commitment.remaining());
        if state.runner.wait(&job.id, seconds).await
            && let Some(view) = state.runner.get(&job.id).await?
        {
            if view.record.state.is_final() {
                status = StatusCode::OK;
            }
            job = Job::from(view);
        }
    }
    let location = job.href.clone();
    located(status, &location, job)
}
