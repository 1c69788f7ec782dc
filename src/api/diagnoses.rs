//! `POST /v1/diagnoses`: a measured signal, as a JSON body or a multipart upload, diagnosed at
//! once.

use axum::Json;
use axum::extract::{FromRequest, Multipart, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::{IntoParams, ToSchema};

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::extract::{body_bytes, is_json, media_type, parse_json};
use super::plots::SVG;
use crate::diagnosis::{
    DEFAULT_MAX_ORDER, DEFAULT_SPEED_WINDOW, DiagnosisOptions, DiagnosisReport,
    diagnose_keeping_spectrum,
};
use crate::model::{Model, preset};
use crate::plot::{AmplitudeScale, plot_diagnosis};
use crate::signal::readers::{Format, ReadOptions, Signal, read_signal, signal_from_samples};
use crate::simulation::bearing_geometries;

/// A signal given as numbers.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SignalBody {
    /// The samples, in the signal's units (m for displacement).
    pub samples: Vec<f64>,
    /// Sample rate, Hz.
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: f64,
}

/// How to diagnose: the fields of a JSON body, or the form fields of an upload.
#[derive(Debug, Default)]
pub struct DiagnosisParameters {
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    pub speed_window: Option<f64>,
    pub max_order: Option<u32>,
    pub resolution_hz: Option<f64>,
    pub preset: Option<String>,
}

/// A diagnosis request as a JSON body (the form fields of an upload have the same names).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"samples": [0.0, 1.2e-6, 2.1e-6, 1.1e-6, -0.4e-6, -1.9e-6, -2.2e-6, -1.0e-6,
    0.3e-6, 1.8e-6, 2.3e-6, 1.2e-6, -0.2e-6, -1.7e-6, -2.2e-6, -1.3e-6], "sample_rate_hz": 16.0,
    "resolution_hz": 1.0, "n1_rpm": 120, "n2_rpm": 190}))]
pub struct DiagnosisJsonRequest {
    /// The samples, in the signal's units (m for displacement).
    pub samples: Vec<f64>,
    /// Sample rate, Hz.
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: f64,
    /// A healthy signal at the same speeds to judge against.
    pub baseline: Option<SignalBody>,
    /// Nominal LP speed N1, rpm, refined on the spectrum; give both speeds or neither
    /// (then they are estimated).
    #[schema(exclusive_minimum = 0.0)]
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed N2, rpm.
    #[schema(exclusive_minimum = 0.0)]
    pub n2_rpm: Option<f64>,
    /// How far a nominal speed may be refined, as a fraction of it (default 0.02).
    #[schema(minimum = 0.0, maximum = 0.5)]
    pub speed_window: Option<f64>,
    /// Highest |m| and |n| of a combination line m·N1 + n·N2 (default 4, at most 10).
    #[schema(minimum = 1, maximum = 10)]
    pub max_order: Option<u32>,
    /// The finest frequency resolution needed, Hz (default 1): shorter signals are refused.
    #[schema(exclusive_minimum = 0.0)]
    pub resolution_hz: Option<f64>,
    /// A preset whose ball bearings' VC lines are to be labelled (`dual-rotor-rig`).
    pub preset: Option<String>,
}

/// A diagnosis request as an upload: the signal as a file, optionally a baseline file, and the
/// parameters of a JSON body as text fields of the same names. Each part at most once.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // Never built: the document is what it is for.
pub struct DiagnosisUpload {
    /// The signal: CSV, WAV, or JSON (an array of samples, or `{samples, sample_rate_hz}`).
    #[schema(value_type = String, format = Binary)]
    file: Vec<u8>,
    /// A healthy signal at the same speeds, in any of the same formats.
    #[schema(value_type = Option<String>, format = Binary, nullable = false)]
    baseline: Option<Vec<u8>>,
    /// Sample rate, Hz, for a file that carries none (a CSV without a time column, a bare
    /// JSON array).
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    sample_rate_hz: Option<f64>,
    /// As in a JSON body.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n1_rpm: Option<f64>,
    /// As in a JSON body.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n2_rpm: Option<f64>,
    /// As in a JSON body.
    #[schema(minimum = 0.0, maximum = 0.5, nullable = false)]
    speed_window: Option<f64>,
    /// As in a JSON body.
    #[schema(minimum = 1, maximum = 10, nullable = false)]
    max_order: Option<u32>,
    /// As in a JSON body.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    resolution_hz: Option<f64>,
    /// As in a JSON body.
    #[schema(nullable = false)]
    preset: Option<String>,
    /// The CSV column (by header, or from 0) or WAV channel (from 0) holding the signal;
    /// default the first value column.
    #[schema(nullable = false)]
    channel: Option<String>,
}

impl DiagnosisJsonRequest {
    fn parameters(&self) -> DiagnosisParameters {
        DiagnosisParameters {
            n1_rpm: self.n1_rpm,
            n2_rpm: self.n2_rpm,
            speed_window: self.speed_window,
            max_order: self.max_order,
            resolution_hz: self.resolution_hz,
            preset: self.preset.clone(),
        }
    }
}

/// Diagnose a measured signal: its spectrum, shaft speeds, labelled peaks and rub verdict.
///
/// Takes `application/json` (`samples`, `sample_rate_hz`, optional `n1_rpm` and `n2_rpm`,
/// `baseline`, `max_order`, …) or `multipart/form-data` (a `file` part in CSV, WAV or JSON, an
/// optional `baseline` part, the other parameters as form fields of the same names, and
/// `channel` to pick a CSV column or WAV channel).
///
/// Rules beyond the schema, each answered 422 naming the field: the signal holds at least
/// `sample_rate_hz / resolution_hz` samples (16 at least) and at most the service's
/// `--max-signal-samples`; `n1_rpm` and `n2_rpm` come together or not at all; a file's sample
/// rate agrees with a `sample_rate_hz` given beside it.
#[utoipa::path(post, path = "/v1/diagnoses", tag = "diagnoses", params(DiagnosisPlotQuery),
    request_body(content(
        (DiagnosisJsonRequest = "application/json"),
        (DiagnosisUpload = "multipart/form-data")),
        description = "A signal as JSON, or an uploaded file"),
    responses(
        (status = 200, description = "The report: speeds, labelled peaks, verdict; or, when the request's Accept prefers image/svg+xml, the labelled spectrum drawn as SVG (add ?scale=log for a log amplitude axis)",
            content((DiagnosisReport = "application/json"), (String = "image/svg+xml"))),
        (status = 400, description = "Malformed JSON or multipart", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body or signal too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Neither JSON nor multipart", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A bad signal or parameter", body = Problem, content_type = "application/problem+json")))]
pub async fn create_diagnosis(
    State(state): State<AppState>,
    query: Result<Query<DiagnosisPlotQuery>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::new(Code::BadQuery, e.body_text()))?;
    let scale: AmplitudeScale = query.scale.as_deref().unwrap_or("linear").parse()?;
    let svg = prefers_svg(request.headers());
    let config = state.config.clone();
    let (signal, baseline, parameters) = if is_json(request.headers()) {
        let bytes = body_bytes(request, &state).await?;
        if bytes.len() > config.json_body_limit {
            return Err(ApiError::payload_too_large(config.json_body_limit));
        }
        let body: DiagnosisJsonRequest = parse_json(&bytes)?;
        let parameters = body.parameters();
        let read = read_options(&parameters, None, config.max_signal_samples);
        let signal = signal_from_samples(body.samples, Some(body.sample_rate_hz), &read)?;
        let baseline = body
            .baseline
            .map(|b| signal_from_samples(b.samples, Some(b.sample_rate_hz), &read))
            .transpose()
            .map_err(|e| ApiError::from(e).with_field("baseline"))?;
        (signal, baseline, parameters)
    } else if media_type(request.headers()).as_deref() == Some("multipart/form-data") {
        let multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| ApiError::new(Code::MalformedMultipart, e.body_text()))?;
        read_upload(multipart, config.max_signal_samples).await?
    } else {
        return Err(ApiError::unsupported_media_type(
            "send the signal as application/json or multipart/form-data",
        ));
    };
    let options = diagnosis_options(&parameters)?;
    let answer = tokio::task::spawn_blocking(move || -> Result<Response, ApiError> {
        let (report, spectrum) = diagnose_keeping_spectrum(
            &signal.samples,
            signal.sample_rate_hz,
            baseline
                .as_ref()
                .map(|b| (b.samples.as_slice(), b.sample_rate_hz)),
            &options,
        )?;
        if svg {
            let drawing = plot_diagnosis(&report, &spectrum, scale)?;
            Ok((
                [(header::CONTENT_TYPE, HeaderValue::from_static(SVG))],
                drawing,
            )
                .into_response())
        } else {
            Ok(Json(report).into_response())
        }
    })
    .await
    .map_err(ApiError::internal)??;
    Ok(answer)
}

/// `?scale=` of an SVG answer.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct DiagnosisPlotQuery {
    /// Amplitude axis of the SVG spectrum: `linear` (default) or `log`.
    #[param(value_type = Option<crate::plot::AmplitudeScale>)]
    pub scale: Option<String>,
}

/// Whether `Accept` ranks image/svg+xml above application/json (a tie, or neither, is JSON).
fn prefers_svg(headers: &HeaderMap) -> bool {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let (mut json, mut svg) = (-1.0f64, -1.0f64);
    for range in accept.split(',') {
        let mut parts = range.split(';');
        let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let q = parts
            .filter_map(|p| p.trim().strip_prefix("q="))
            .find_map(|q| q.trim().parse::<f64>().ok())
            .unwrap_or(1.0);
        match media.as_str() {
            "image/svg+xml" | "image/*" => svg = svg.max(q),
            "application/json" | "application/*" | "*/*" => json = json.max(q),
            _ => {}
        }
    }
    svg > 0.0 && svg > json
}

fn read_options(
    parameters: &DiagnosisParameters,
    channel: Option<String>,
    cap: usize,
) -> ReadOptions {
    ReadOptions {
        sample_rate_hz: None,
        channel,
        resolution_hz: Some(parameters.resolution_hz.unwrap_or(1.0)),
        max_samples: cap,
    }
}

fn diagnosis_options(parameters: &DiagnosisParameters) -> Result<DiagnosisOptions, ApiError> {
    let bearings = match &parameters.preset {
        None => Vec::new(),
        Some(name) => {
            let system = preset(name).ok_or_else(|| {
                ApiError::unprocessable(format!("preset: there is no preset named {name:?}"))
                    .with_field("preset")
            })?;
            bearing_geometries(&Model::new(&system).map_err(ApiError::internal)?)
        }
    };
    Ok(DiagnosisOptions::checked(
        parameters.n1_rpm,
        parameters.n2_rpm,
        parameters.speed_window.unwrap_or(DEFAULT_SPEED_WINDOW),
        parameters.max_order.unwrap_or(DEFAULT_MAX_ORDER),
        bearings,
    )?)
}

/// A form field as a number.
fn number<T: std::str::FromStr>(name: &str, text: &str) -> Result<T, ApiError> {
    text.trim().parse().map_err(|_| {
        ApiError::unprocessable(format!("{name}: {text:?} is not a number")).with_field(name)
    })
}

/// The parts of an upload: the signal, the baseline, the parameters.
async fn read_upload(
    mut multipart: Multipart,
    cap: usize,
) -> Result<(Signal, Option<Signal>, DiagnosisParameters), ApiError> {
    let malformed = |e: axum::extract::multipart::MultipartError| {
        if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(Code::PayloadTooLarge, e.body_text())
        } else {
            ApiError::new(Code::MalformedMultipart, e.body_text())
        }
    };
    let mut parameters = DiagnosisParameters::default();
    let mut files: Vec<(String, Option<String>, axum::body::Bytes)> = Vec::new();
    let (mut channel, mut sample_rate) = (None, None);
    let mut seen: Vec<String> = Vec::new();
    while let Some(field) = multipart.next_field().await.map_err(malformed)? {
        let name = field.name().unwrap_or_default().to_owned();
        if seen.contains(&name) {
            return Err(ApiError::new(
                Code::DuplicatePart,
                format!("{name:?}: given twice; each part of an upload is taken once"),
            )
            .with_field(name));
        }
        seen.push(name.clone());
        let file_name = field.file_name().map(str::to_owned);
        let bytes = field.bytes().await.map_err(malformed)?;
        let text = || String::from_utf8_lossy(&bytes).into_owned();
        match name.as_str() {
            "file" | "baseline" => files.push((name, file_name, bytes)),
            "sample_rate_hz" => sample_rate = Some(number::<f64>(&name, &text())?),
            "n1_rpm" => parameters.n1_rpm = Some(number(&name, &text())?),
            "n2_rpm" => parameters.n2_rpm = Some(number(&name, &text())?),
            "speed_window" => parameters.speed_window = Some(number(&name, &text())?),
            "max_order" => parameters.max_order = Some(number(&name, &text())?),
            "resolution_hz" => parameters.resolution_hz = Some(number(&name, &text())?),
            "preset" => parameters.preset = Some(text()),
            "channel" => channel = Some(text()),
            other => {
                return Err(ApiError::new(Code::UnknownPart,
                    format!("{other:?}: not a part this upload takes (file, baseline, sample_rate_hz, n1_rpm, n2_rpm, speed_window, max_order, resolution_hz, preset, channel)"),
                )
                .with_field(other.to_owned()));
            }
        }
    }
    let mut read = read_options(&parameters, channel, cap);
    read.sample_rate_hz = sample_rate;
    let parse = |part: &str| -> Result<Option<Signal>, ApiError> {
        let Some((_, file_name, bytes)) = files.iter().find(|(n, _, _)| n == part) else {
            return Ok(None);
        };
        let format = file_name
            .as_deref()
            .and_then(Format::from_name)
            .unwrap_or_else(|| Format::sniff(bytes));
        read_signal(bytes, format, &read).map(Some).map_err(|e| {
            let api = ApiError::from(e);
            let field = api.field.clone().unwrap_or_else(|| "file".to_owned());
            api.with_field(if part == "file" {
                field
            } else {
                format!("baseline.{field}")
            })
        })
    };
    let signal = parse("file")?.ok_or_else(|| {
        ApiError::unprocessable("file: the upload has no file part").with_field("file")
    })?;
    let baseline = parse("baseline")?;
    Ok((signal, baseline, parameters))
}
