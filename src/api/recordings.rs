//! `POST /v1/recordings/channels`: the channels of an uploaded recording, by name, with their
//! sample rates and units, for a client to offer them (the page's run-up form).

use axum::Json;
use axum::extract::{FromRequest, Multipart, Request, State};
use serde::Serialize;
use utoipa::ToSchema;

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::extract::off_runtime;
use super::upload::{UploadPart, number, read_parts};
use crate::signal::readers::{Format, ReadOptions, read_recording};

/// One channel of a recording.
#[derive(Debug, Serialize, ToSchema)]
pub struct ChannelListing {
    /// The channel as `channel` and `tach` name it: `group/name` where the file has groups.
    pub name: String,
    /// The group it belongs to (a TDMS group, a MAT struct), if any.
    pub group: Option<String>,
    /// Its sample rate, Hz, when the file gives it (or `sample_rate_hz` was given).
    pub sample_rate_hz: Option<f64>,
    /// Its unit, when the file gives it.
    pub unit: Option<String>,
    /// How many samples it holds.
    pub samples: usize,
    /// Its first sample's time as the file writes it.
    pub start_time: Option<String>,
}

/// A recording's channels.
#[derive(Debug, Serialize, ToSchema)]
pub struct ChannelList {
    /// The file's format: `csv`, `wav`, `json`, `tdms`, `mat` or `uff`.
    pub format: String,
    /// The channels in the file's order.
    pub channels: Vec<ChannelListing>,
}

/// An upload of a recording: its file, and a sample rate for one that carries none.
#[derive(Debug, serde::Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // Never built: the document is what it is for.
pub struct RecordingUpload {
    /// The recording: CSV, WAV, JSON, TDMS, MAT or UFF 58.
    #[schema(value_type = String, format = Binary)]
    file: Vec<u8>,
    /// Sample rate, Hz, for a file that carries none.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    sample_rate_hz: Option<f64>,
}

/// List a recording's channels: each by the name `channel` and `tach` take, with its sample
/// rate, unit, length and start where the file carries them. Nothing is stored. A file that
/// cannot be read is answered 422 naming the channel, the group or the byte offset, as a
/// diagnosis upload is.
#[utoipa::path(post, path = "/v1/recordings/channels", tag = "diagnoses",
    request_body(content((RecordingUpload = "multipart/form-data")), description = "A recording"),
    responses(
        (status = 200, description = "Its channels", body = ChannelList),
        (status = 400, description = "Malformed multipart", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A file that cannot be read", body = Problem, content_type = "application/problem+json")))]
pub async fn list_channels(
    State(state): State<AppState>,
    request: Request,
) -> Result<Json<ChannelList>, ApiError> {
    let cap = state.config.max_signal_samples;
    let multipart = Multipart::from_request(request, &state)
        .await
        .map_err(|e| ApiError::new(Code::MalformedMultipart, e.body_text()))?;
    let parts = read_parts(multipart, &["file", "sample_rate_hz"], &[]).await?;
    let list = off_runtime(move || listing(&parts, cap)).await?;
    Ok(Json(list))
}

fn listing(parts: &[UploadPart], cap: usize) -> Result<ChannelList, ApiError> {
    let mut options = ReadOptions {
        max_samples: cap,
        ..ReadOptions::default()
    };
    if let Some(part) = parts.iter().find(|p| p.name == "sample_rate_hz") {
        options.sample_rate_hz = Some(number(&part.name, &String::from_utf8_lossy(&part.bytes))?);
    }
    let file = parts.iter().find(|p| p.name == "file").ok_or_else(|| {
        ApiError::unprocessable("file: the upload has no file part").with_field("file")
    })?;
    let format = file
        .file_name
        .as_deref()
        .and_then(Format::from_name)
        .unwrap_or_else(|| Format::sniff(&file.bytes));
    let recording = read_recording(&file.bytes, format, &options).map_err(|e| {
        let api = ApiError::from(e);
        let field = api.field.clone().unwrap_or_else(|| "file".to_owned());
        api.with_field(field)
    })?;
    Ok(ChannelList {
        format: format!("{format:?}").to_ascii_lowercase(),
        channels: recording
            .channels
            .iter()
            .map(|c| ChannelListing {
                name: c.qualified_name(),
                group: c.group.clone(),
                sample_rate_hz: c.sample_rate_hz.or(options.sample_rate_hz),
                unit: c.unit.clone(),
                samples: c.samples.len(),
                start_time: c.start_time.clone(),
            })
            .collect(),
    })
}
