//! `POST /v1/diagnoses`: a measured signal, as a JSON body or a multipart upload, diagnosed at
//! once.

use axum::extract::{FromRequest, Multipart, Request, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::error::{ApiError, Code, Problem};
use super::extract::{ApiQuery, is_json, json_bytes, media_type, off_runtime, parse_json};
use super::jobs::Job;
use super::plots::SVG;
use super::slot::RequestSlot;
use super::submit::{Intake, checked_wait, submit};
use super::upload::{SENSOR_PARTS, UploadPart, number, read_parts, sensor_part};
use super::{AppState, ServiceConfig};
use crate::app::diagnose::{
    Diagnosed, MachineDiagnosis, SignalDiagnosis, Tach, check_reference_count, diagnose_signal,
    model_job,
};
use crate::app::limits::SystemSource;
use crate::assessment::{Reference, SensorRecord};
use crate::diagnosis::{DEFAULT_MAX_ORDER, DEFAULT_SPEED_WINDOW, DiagnosisReport};
use crate::jobs::JobRequest;
use crate::model::RotorSystem;
use crate::plot::{AmplitudeScale, plot_diagnosis};
use crate::signal::readers::{ReadOptions, Signal, signal_from_samples};
use crate::simulation::{Channel, Direction};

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
pub(super) struct DiagnosisParameters {
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    pub speed_window: Option<f64>,
    pub max_order: Option<u32>,
    pub resolution_hz: Option<f64>,
    pub preset: Option<String>,
    pub system: Option<RotorSystem>,
    pub node: Option<u32>,
    pub direction: Option<Direction>,
    /// Healthy references of the machine at their own speeds (a model-based diagnosis).
    pub references: Vec<Reference>,
    /// The record's other sensors (a model-based diagnosis).
    pub other_channels: Vec<SensorRecord>,
    /// An upload's tach channels, read from its file: LP, HP, pulses per revolution.
    pub tach: Option<(Signal, Signal, u32)>,
    /// An upload's `runup`: the record is a run-up whether its speeds vary or not.
    pub runup: bool,
}

/// An upload's `tach` part: the file's tach channels by name.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TachChannels {
    /// The LP tach channel, named as `channel` is.
    pub lp: String,
    /// The HP tach channel.
    pub hp: String,
    /// Pulses per revolution of both (default 1).
    #[serde(default = "one")]
    #[schema(minimum = 1)]
    pub pulses_per_rev: u32,
}

fn one() -> u32 {
    1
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
    /// The machine, as a preset (`dual-rotor-rig`): its ball bearings' VC lines are labelled
    /// and, with `node`, the verdict is judged against its simulated family.
    pub preset: Option<String>,
    /// The machine, as a rotor system (with its `uncertainty`, or the default family);
    /// instead of `preset`.
    pub system: Option<RotorSystem>,
    /// The node the signal was measured at. With a machine, the diagnosis becomes a job
    /// (202 + Location, `?wait=`) whose verdict comes from the machine's physics.
    pub node: Option<u32>,
    /// The direction measured at `node`: `x` or `y` (default `y`).
    pub direction: Option<Direction>,
    /// A model-based diagnosis (with `node`): healthy references of the same machine, each at
    /// its own speeds (given, or estimated from it), which narrow what healthy means for this
    /// machine. Each within ±30% of the measurement's N1 and ±10% of its speed ratio.
    #[schema(max_items = 8)]
    pub references: Option<Vec<Reference>>,
    /// A model-based diagnosis (with `node`): the record's other sensors, each
    /// `{node, direction, samples}` with as many samples as `samples` at the same rate. All
    /// the sensors are judged together in `verdict`, and each alone in `channel_verdicts`;
    /// every reference then carries the same sensors in its own `channels`, in this order.
    #[schema(max_items = 15)]
    pub channels: Option<Vec<SensorRecord>>,
}

/// A diagnosis request as an upload: the signal as a file, optionally a baseline file, and the
/// parameters of a JSON body as text fields of the same names. Each part at most once.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // Never built: the document is what it is for.
pub struct DiagnosisUpload {
    /// The signal: CSV, WAV, JSON (an array of samples, or `{samples, sample_rate_hz}`),
    /// TDMS, MAT or UFF 58.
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
    /// As in a JSON body: the rotor system, a JSON part (its text is read as JSON).
    #[schema(value_type = Option<crate::model::RotorSystem>, nullable = false)]
    system: Option<String>,
    /// As in a JSON body.
    #[schema(nullable = false)]
    node: Option<u32>,
    /// As in a JSON body.
    #[schema(nullable = false)]
    direction: Option<Direction>,
    /// The CSV column (by header, or from 0) or WAV channel (from 0) holding the signal;
    /// default the first value column.
    #[schema(nullable = false)]
    channel: Option<String>,
    /// A model-based diagnosis: healthy references of the machine, one file per part, the part
    /// repeated for each (at most 8); read as `file` is.
    #[schema(value_type = Option<Vec<String>>, nullable = false)]
    reference: Option<Vec<Vec<u8>>>,
    /// The speeds of each `reference`, in order, as `N1_RPM:N2_RPM` (`2000:3160`); empty, or
    /// fewer parts than references, and the rest are estimated from their spectra.
    #[schema(nullable = false)]
    reference_rpm: Option<Vec<String>>,
    /// The file's tach channels as JSON text, `{"lp": "tach_lp", "hp": "tach_hp",
    /// "pulses_per_rev": 1}`: the speeds come from their pulses (`speeds.source` `tach`).
    #[schema(value_type = Option<TachChannels>, nullable = false)]
    tach: Option<String>,
    /// `true`: the record is a run-up (`runup` in the report) even if its speeds vary by less
    /// than the speed window.
    #[schema(nullable = false)]
    runup: Option<bool>,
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
            system: self.system.clone(),
            node: self.node,
            direction: self.direction,
            references: self.references.clone().unwrap_or_default(),
            other_channels: self.channels.clone().unwrap_or_default(),
            ..DiagnosisParameters::default()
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
/// `--max-signal-samples`; `n1_rpm` and `n2_rpm` come together or not at all; given speeds lie,
/// with their refinement window, below the record's Nyquist frequency, and N1 and N2 are apart
/// by more than their windows and the resolution (`n2_rpm`); a file's sample rate agrees with a
/// `sample_rate_hz` given beside it. Request bodies in flight share `--body-bytes-in-flight`
/// (default 256 MiB): one that does not fit is answered 503 with Retry-After.
///
/// With `node` and a machine (`preset` or `system`) the verdict is judged against the
/// machine's physics: the default population (128 rigs) drawn from its declared uncertainty,
/// each simulated healthy and rubbing at the measured speeds (seconds on two cores). That runs as a job: 202 with its
/// `Location`, or 200 with the ended job within `?wait=`; its progress is the population's.
/// Further rules, each 422 naming the field: exactly one of `preset` and `system`; the system
/// is valid, has two rotors and a rub limiter, and `node` exists in it; the record lasts at
/// least 4 periods of the beat N2 − N1 (`samples`). `references` (JSON) or repeated
/// `reference` parts (with `reference_rpm` parts `N1:N2` in the same order) are healthy
/// records of the same machine at their own speeds, at most 8: the rigs of the population
/// that read like them there weigh more. Each reference's N1 is within ±30% of the
/// measurement's and its speed ratio within ±10% (`references[i].n1_rpm`), and it lasts 4 of
/// its beat periods (`references[i].samples`). A `baseline` is one reference at the
/// measurement's speeds. The record's other sensors come as `channels` (JSON) or as upload
/// parts named by sensor (`7x`, `5y`: a node id, then x or y), each a file of one channel at
/// the file's rate and length (`channels[k].…`, the file being `channels[0]`).
#[utoipa::path(post, path = "/v1/diagnoses", tag = "diagnoses", params(DiagnosisPlotQuery, ("Idempotency-Key" = Option<String>, Header, description = super::idempotency::KEY_PARAMETER)),
    request_body(content(
        (DiagnosisJsonRequest = "application/json"),
        (DiagnosisUpload = "multipart/form-data")),
        description = "A signal as JSON, or an uploaded file"),
    responses(
        (status = 200, description = "The report: speeds, labelled peaks, verdict; or, when the request's Accept prefers image/svg+xml, the labelled spectrum drawn as SVG (add ?scale=log for a log amplitude axis). A model-based diagnosis (with node) that ended within ?wait= answers its job",
            content((DiagnosisAnswer = "application/json"), (String = "image/svg+xml"))),
        (status = 202, description = "A model-based diagnosis (with node and a machine), accepted as a job", body = Job, headers(("Location" = String, description = "The job's URL"))),
        (status = 400, description = "Malformed JSON or multipart", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A request with this Idempotency-Key is still under way, or the resource it made was deleted since", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body or signal too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Neither JSON nor multipart", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A bad signal or parameter", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "A model-based diagnosis finds the job queue full", body = Problem, content_type = "application/problem+json", headers(("Retry-After" = u64, description = "Seconds")))))]
pub async fn create_diagnosis(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<DiagnosisPlotQuery>,
    slot: Option<Extension<RequestSlot>>,
    intake: Intake,
    request: Request,
) -> Result<Response, ApiError> {
    // Checked whether or not this diagnosis becomes a job, as the document says.
    let wait = checked_wait(&state, query.wait)?;
    let scale: AmplitudeScale = query.scale.as_deref().unwrap_or("linear").parse()?;
    let svg = prefers_svg(request.headers());
    let config = state.config.clone();
    let body = if is_json(request.headers()) {
        DiagnosisBody::Json(json_bytes(request, config.json_body_limit).await?)
    } else if media_type(request.headers()).as_deref() == Some("multipart/form-data") {
        let multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| ApiError::new(Code::MalformedMultipart, e.body_text()))?;
        DiagnosisBody::Upload(upload_parts(multipart).await?)
    } else {
        return Err(ApiError::unsupported_media_type(
            "send the signal as application/json or multipart/form-data",
        ));
    };
    // Parsing, the spectrum and the drawing are work for the blocking pool.
    let answer = off_runtime(move || {
        let (signal, baseline, mut parameters) = body.read(config.max_signal_samples)?;
        if let Some(node) = parameters.node {
            if let Some(baseline) = baseline {
                // A baseline at the measurement's speeds is one reference more.
                parameters.references.push(Reference {
                    samples: baseline.samples,
                    sample_rate_hz: baseline.sample_rate_hz,
                    n1_rpm: parameters.n1_rpm,
                    n2_rpm: parameters.n2_rpm,
                    other_channels: Vec::new(),
                });
            }
            let request = model_request(parameters, node, signal, &config)?;
            return Ok(Answer::Job(Box::new(request)));
        }
        let request = signal_diagnosis(parameters, signal, baseline, &config)?;
        let Diagnosed {
            report, spectrum, ..
        } = diagnose_signal(&request)?;
        Ok(Answer::Now(if svg {
            let drawing = plot_diagnosis(&report, &spectrum, scale)?;
            (
                [(header::CONTENT_TYPE, HeaderValue::from_static(SVG))],
                drawing,
            )
                .into_response()
        } else {
            Json(report).into_response()
        }))
    })
    .await?;
    match answer {
        Answer::Now(response) => Ok(response),
        Answer::Job(request) => submit(&state, *request, wait, slot.as_deref(), intake).await,
    }
}

/// A diagnosis request's body, read but not yet parsed.
enum DiagnosisBody {
    Json(axum::body::Bytes),
    Upload(Vec<UploadPart>),
}

/// A diagnosis answered at once, or a model-based one to run as a job.
enum Answer {
    Now(Response),
    Job(Box<JobRequest>),
}

impl DiagnosisBody {
    /// The signal, the baseline and the parameters.
    fn read(self, cap: usize) -> Result<(Signal, Option<Signal>, DiagnosisParameters), ApiError> {
        match self {
            Self::Json(bytes) => {
                let body: DiagnosisJsonRequest = parse_json(&bytes)?;
                let parameters = body.parameters();
                let read = read_options(&parameters, None, cap);
                let signal = signal_from_samples(body.samples, Some(body.sample_rate_hz), &read)?;
                let baseline = body
                    .baseline
                    .map(|b| signal_from_samples(b.samples, Some(b.sample_rate_hz), &read))
                    .transpose()
                    .map_err(|e| ApiError::from(e).with_field("baseline"))?;
                Ok((signal, baseline, parameters))
            }
            Self::Upload(parts) => read_upload(parts, cap),
        }
    }
}

/// What a diagnosis answers 200 with: its report, or the ended job of a model-based one.
#[derive(Serialize, ToSchema)]
#[serde(untagged)]
// Never built (the document is what it is for), so its variants' sizes do not matter.
#[allow(dead_code, clippy::large_enum_variant)]
pub enum DiagnosisAnswer {
    Report(DiagnosisReport),
    Job(Job),
}

/// `?scale=` of an SVG answer; `?wait=` of a model-based diagnosis.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct DiagnosisPlotQuery {
    /// Amplitude axis of the SVG spectrum: `linear` (default) or `log`.
    #[param(value_type = Option<crate::plot::AmplitudeScale>)]
    pub scale: Option<String>,
    /// A model-based diagnosis (with `node`): wait up to this many seconds (capped by the
    /// service's `--max-wait`) for its job to end; answered 200 with the ended job if it
    /// does, 202 otherwise.
    #[param(minimum = 0.0)]
    pub wait: Option<f64>,
}

/// The job of a model-based diagnosis: the machine, the sensor and the signal, checked.
fn model_request(
    parameters: DiagnosisParameters,
    node: u32,
    signal: Signal,
    config: &ServiceConfig,
) -> Result<JobRequest, ApiError> {
    check_reference_count(parameters.references.len())?;
    if parameters.preset.is_none() && parameters.system.is_none() {
        return Err(ApiError::unprocessable(
            "node: a model-based verdict needs the machine; give preset or system with node",
        )
        .with_field("node"));
    }
    let source = SystemSource {
        preset: parameters.preset,
        system: parameters.system,
    };
    let request = MachineDiagnosis {
        signal,
        sensor: Channel {
            node,
            direction: parameters.direction.unwrap_or(Direction::Y),
        },
        n1_rpm: parameters.n1_rpm,
        n2_rpm: parameters.n2_rpm,
        speed_window: parameters.speed_window.unwrap_or(DEFAULT_SPEED_WINDOW),
        max_order: parameters.max_order.unwrap_or(DEFAULT_MAX_ORDER),
        references: parameters.references,
        other_channels: parameters.other_channels,
    };
    Ok(model_job(source, request, &config.limits())?)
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

/// The index diagnosis the parameters ask for: the machine, when named, checked against the
/// service's size limits.
pub(super) fn signal_diagnosis(
    parameters: DiagnosisParameters,
    signal: Signal,
    baseline: Option<Signal>,
    config: &ServiceConfig,
) -> Result<SignalDiagnosis, ApiError> {
    let machine = match (parameters.preset, parameters.system) {
        (None, None) => None,
        (preset, system) => Some(SystemSource { preset, system }.checked(&config.limits())?),
    };
    Ok(SignalDiagnosis {
        signal,
        baseline,
        n1_rpm: parameters.n1_rpm,
        n2_rpm: parameters.n2_rpm,
        speed_window: parameters.speed_window.unwrap_or(DEFAULT_SPEED_WINDOW),
        max_order: parameters.max_order.unwrap_or(DEFAULT_MAX_ORDER),
        machine,
        tach: parameters.tach.map(|(lp, hp, pulses_per_rev)| Tach {
            lp,
            hp,
            pulses_per_rev,
        }),
        runup: parameters.runup,
    })
}

/// The `system` part of an upload: a rotor system as JSON text. A part that is not one is a
/// bad field value (422), not a malformed request.
fn system_part(bytes: &[u8]) -> Result<RotorSystem, ApiError> {
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
        let path = error.path().to_string();
        let at = if path == "." {
            String::new()
        } else {
            format!(" at {path}")
        };
        ApiError::unprocessable(format!(
            "system: not a rotor system as JSON{at}: {}",
            error.into_inner()
        ))
        .with_field("system")
    })
}

/// A form field as a direction.
fn direction(text: &str) -> Result<Direction, ApiError> {
    match text.trim() {
        "x" => Ok(Direction::X),
        "y" => Ok(Direction::Y),
        other => Err(ApiError::unprocessable(format!(
            "direction: {other:?} is not a direction (x or y)"
        ))
        .with_field("direction")),
    }
}

/// The parts of an upload as they arrive, each name at most once (reading them is all this
/// does on the runtime).
async fn upload_parts(multipart: Multipart) -> Result<Vec<UploadPart>, ApiError> {
    read_parts(multipart, &UPLOAD_PARTS, &REPEATABLE_PARTS).await
}

/// The parts an upload may repeat.
const REPEATABLE_PARTS: [&str; 2] = ["reference", "reference_rpm"];

/// The parts an upload takes; a part named as a sensor (`7x`) is a further channel.
const UPLOAD_PARTS: [&str; 18] = [
    SENSOR_PARTS,
    "tach",
    "runup",
    "file",
    "baseline",
    "sample_rate_hz",
    "n1_rpm",
    "n2_rpm",
    "speed_window",
    "max_order",
    "resolution_hz",
    "preset",
    "system",
    "node",
    "direction",
    "channel",
    "reference",
    "reference_rpm",
];

/// The parts of an upload read: the signal, the baseline, the parameters.
pub(super) fn read_upload(
    parts: Vec<UploadPart>,
    cap: usize,
) -> Result<(Signal, Option<Signal>, DiagnosisParameters), ApiError> {
    let mut parameters = DiagnosisParameters::default();
    let (mut channel, mut sample_rate, mut tach) = (None, None, None);
    let mut reference_rpm = Vec::new();
    let is_data = |name: &str| is_file_part(name) || sensor_part(name).is_some();
    for UploadPart { name, bytes, .. } in parts.iter().filter(|p| !is_data(&p.name)) {
        let text = || String::from_utf8_lossy(bytes).into_owned();
        match name.as_str() {
            "reference_rpm" => reference_rpm.push(speed_pair(reference_rpm.len(), &text())?),
            "sample_rate_hz" => sample_rate = Some(number::<f64>(name, &text())?),
            "n1_rpm" => parameters.n1_rpm = Some(number(name, &text())?),
            "n2_rpm" => parameters.n2_rpm = Some(number(name, &text())?),
            "speed_window" => parameters.speed_window = Some(number(name, &text())?),
            "max_order" => parameters.max_order = Some(number(name, &text())?),
            "resolution_hz" => parameters.resolution_hz = Some(number(name, &text())?),
            "preset" => parameters.preset = Some(text()),
            "system" => parameters.system = Some(system_part(bytes)?),
            "node" => parameters.node = Some(number(name, &text())?),
            "direction" => parameters.direction = Some(direction(&text())?),
            "tach" => {
                tach = Some(parse_json::<TachChannels>(bytes).map_err(|e| e.with_field("tach"))?)
            }
            "runup" => parameters.runup = number(name, &text())?,
            _ => channel = Some(text()),
        }
    }
    let mut read = read_options(&parameters, channel, cap);
    read.sample_rate_hz = sample_rate;
    let find = |name: &str| parts.iter().find(|p| p.name == name);
    let signal = find("file")
        .map(|part| part.signal(&read, "", "file"))
        .transpose()?
        .ok_or_else(|| {
            ApiError::unprocessable("file: the upload has no file part").with_field("file")
        })?;
    let baseline = find("baseline")
        .map(|part| part.signal(&read, "baseline.", "file"))
        .transpose()?;
    if let (Some(t), Some(file)) = (tach, find("file")) {
        let (lp, hp) = file.tach_channels(&read, &t.lp, &t.hp)?;
        parameters.tach = Some((lp, hp, t.pulses_per_rev));
    }
    parameters.other_channels = sensor_channels(&parts, &read, &signal)?;
    let references = parts.iter().filter(|p| p.name == "reference");
    for (index, part) in references.enumerate() {
        let record = part.signal(&read, &format!("references[{index}]."), "samples")?;
        let (n1_rpm, n2_rpm) = reference_rpm.get(index).copied().unwrap_or((None, None));
        parameters.references.push(Reference {
            samples: record.samples,
            sample_rate_hz: record.sample_rate_hz,
            n1_rpm,
            n2_rpm,
            other_channels: Vec::new(),
        });
    }
    Ok((signal, baseline, parameters))
}

/// The parts named as sensors (`7x`), in their order: each a further channel of the record,
/// at the file's sample rate; its errors are under `channels[k].` (the file is `channels[0]`).
fn sensor_channels(
    parts: &[UploadPart],
    read: &ReadOptions,
    file: &Signal,
) -> Result<Vec<SensorRecord>, ApiError> {
    let sensors = parts
        .iter()
        .filter_map(|p| Some((p, sensor_part(&p.name)?)));
    sensors
        .enumerate()
        .map(|(k, (part, sensor))| {
            let prefix = format!("channels[{}].", k + 1);
            let signal = part.signal(read, &prefix, "samples")?;
            if signal.sample_rate_hz != file.sample_rate_hz {
                return Err(ApiError::unprocessable(format!(
                    "{prefix}sample_rate_hz: the part {:?} is at {} Hz, the file at {} Hz; every channel of a record has the file's rate",
                    part.name, signal.sample_rate_hz, file.sample_rate_hz
                ))
                .with_field(format!("{prefix}sample_rate_hz")));
            }
            Ok(SensorRecord {
                node: sensor.node,
                direction: sensor.direction,
                samples: signal.samples,
            })
        })
        .collect()
}

fn is_file_part(name: &str) -> bool {
    name == "file" || name == "baseline" || name == "reference"
}

/// A `reference_rpm` part: `N1_RPM:N2_RPM`, or empty for speeds estimated from the reference.
fn speed_pair(index: usize, text: &str) -> Result<(Option<f64>, Option<f64>), ApiError> {
    let text = text.trim();
    if text.is_empty() {
        return Ok((None, None));
    }
    let field = format!("references[{index}].n1_rpm");
    let (n1, n2) = text.split_once(':').ok_or_else(|| {
        ApiError::unprocessable(format!(
            "{field}: reference_rpm {text:?} is not N1_RPM:N2_RPM (2000:3160)"
        ))
        .with_field(field.clone())
    })?;
    Ok((Some(number(&field, n1)?), Some(number(&field, n2)?)))
}
