//! The path every job takes in: the rotor system named or given, `?wait=` checked, the job
//! submitted and answered 202, or 200 once it ends within the wait.

use std::time::Duration;

use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;
use utoipa::IntoParams;

use super::AppState;
use super::error::{ApiError, Code};
use super::extract::located;
use super::jobs::Job;
use super::slot::RequestSlot;
use crate::jobs::JobRequest;
use crate::model::{RotorSystem, preset};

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
