//! `GET /v1/jobs/{id}/waveforms/{channel}`: one channel's recorded samples, kept apart from the
//! job's JSON.

use std::fmt::Write;

use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::jobs::{succeeded_job, waveform_links};
use crate::store::waveform_bytes;

const OCTETS: &str = "application/octet-stream";
const CSV: &str = "text/csv";

/// One channel's samples of a succeeded simulation run with `include_waveforms`: displacement
/// in m, as little-endian IEEE-754 f64 (`application/octet-stream`, the default, 8 bytes a
/// sample), or as CSV `time_s,displacement_m` when `Accept` names `text/csv`. The job's
/// `waveforms` list the channels with their sample rate and start time; the headers
/// `x-sample-rate-hz` and `x-start-time-s` repeat them. A channel holds at most the service's
/// `--max-samples-per-channel` samples (default 1 000 000, 8 MB).
#[utoipa::path(get, path = "/v1/jobs/{id}/waveforms/{channel}", tag = "jobs",
    params(
        ("id" = String, Path, description = "The job's id"),
        ("channel" = u32, Path, description = "The channel, counted from 0 in the job's `waveforms`", maximum = 4095)),
    responses(
        (status = 200, description = "The samples", content((Vec<u8> = "application/octet-stream"), (String = "text/csv"))),
        (status = 400, description = "A channel that is not a count", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such job or channel", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded, or kept no waveforms", body = Problem, content_type = "application/problem+json")))]
pub async fn get_waveform(
    State(state): State<AppState>,
    Path((id, channel)): Path<(String, String)>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let channel: u32 = channel.parse().map_err(|_| {
        ApiError::new(
            Code::BadQuery,
            format!("channel: {channel:?} is not a channel number (0, 1, …)"),
        )
        .with_field("channel")
    })?;
    let record = succeeded_job(&state, &id, "its waveforms").await?;
    let links = waveform_links(&record).ok_or_else(|| {
        ApiError::new(
            Code::JobNotSucceeded,
            format!("job {id} kept no waveforms: run a simulation with include_waveforms"),
        )
    })?;
    let link = links.get(channel as usize).ok_or_else(|| {
        ApiError::not_found(format!(
            "channel: job {id} has {} channels, counted from 0; got {channel}",
            links.len()
        ))
        .with_field("channel")
    })?;
    let (rate, start) = (link.sample_rate_hz, link.start_time_s);
    let store = state.runner.store().clone();
    let csv = wants_csv(&headers);
    let body = tokio::task::spawn_blocking(move || {
        let samples = store
            .waveform(&id, channel as usize)?
            .ok_or_else(|| ApiError::internal(format!("job {id}: waveform {channel} missing")))?;
        Ok::<_, ApiError>(if csv {
            as_csv(&samples, rate, start).into_bytes()
        } else {
            waveform_bytes(&samples)
        })
    })
    .await
    .map_err(ApiError::internal)??;
    let media = if csv { CSV } else { OCTETS };
    let number = |x: f64| HeaderValue::from_str(&x.to_string()).map_err(ApiError::internal);
    Ok((
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(media)),
            (
                header::HeaderName::from_static("x-sample-rate-hz"),
                number(rate)?,
            ),
            (
                header::HeaderName::from_static("x-start-time-s"),
                number(start)?,
            ),
        ],
        body,
    )
        .into_response())
}

/// Whether `Accept` names CSV.
fn wants_csv(headers: &HeaderMap) -> bool {
    headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|accept| accept.to_ascii_lowercase().contains(CSV))
}

fn as_csv(samples: &[f64], rate: f64, start: f64) -> String {
    let mut text = String::with_capacity(32 * samples.len() + 32);
    text.push_str("time_s,displacement_m\n");
    for (k, x) in samples.iter().enumerate() {
        let _ = writeln!(text, "{},{x:e}", start + k as f64 / rate);
    }
    text
}
