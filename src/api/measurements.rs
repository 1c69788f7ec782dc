//! `/v1/machines/{id}/measurements`: measurements of a machine, each diagnosed against its
//! model and its healthy references and kept with its report.

use axum::extract::{FromRequest, Multipart, Path, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::AppState;
use super::deadline::Commitment;
use super::diagnoses::TachChannels;
use super::error::{ApiError, Code, Problem};
use super::extract::{
    ApiQuery, JsonBody, is_json, json_bytes, located, media_type, off_runtime, parse_json,
};
use super::idempotency::{self, Fingerprint, ResourceId};
use super::machines::find_machine;
use super::plots::SVG;
use super::upload::{UploadPart, number, read_parts};
use crate::app::AppError;
use crate::app::measure::{self, Bench, MarkRequest, NewMeasurement, kept_samples};
use crate::assessment::PopulationSettings;
use crate::diagnosis::{DiagnosisReport, Reading};
use crate::machines::{
    Machine, MeasurementInput, MeasurementQuery, ReferenceMark, StoredMeasurement, TachRecord,
    parse_rfc3339, rfc3339,
};
use crate::plot::{AmplitudeScale, plot_diagnosis};
use crate::signal::readers::{ReadOptions, signal_from_samples};
use crate::signal::{Spectrum, Window};
use crate::store::now;

/// A measurement as JSON. The same fields, as text parts beside a `file` part, make an upload.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"sensor": "7y", "samples": [0.0, 1.2e-6, 2.1e-6], "sample_rate_hz": 2000.0,
    "n1_rpm": 2000, "n2_rpm": 3160, "taken_at": "2026-12-16T13:04:00Z"}))]
pub struct MeasurementRequest {
    /// The sensor's name on the machine.
    #[schema(min_length = 1)]
    pub sensor: String,
    /// The samples, in the sensor's units.
    pub samples: Vec<f64>,
    /// Sample rate, Hz; default the sensor's.
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: Option<f64>,
    /// Nominal LP speed N1, rpm, refined on the spectrum; with `n2_rpm`, or neither (then both
    /// are estimated from the spectrum).
    #[schema(exclusive_minimum = 0.0)]
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed N2, rpm.
    #[schema(exclusive_minimum = 0.0)]
    pub n2_rpm: Option<f64>,
    /// When it was taken, RFC 3339; default now.
    #[schema(format = DateTime)]
    pub taken_at: Option<String>,
    /// Mark it as a healthy reference of the machine at its speeds.
    pub reference: Option<bool>,
    /// Why it is a healthy reference (with `reference`).
    #[schema(max_length = 500)]
    pub reference_reason: Option<String>,
    /// Mark it as a reference even though its own verdict reads rub, or a probability of rub
    /// above 0.5.
    pub force_reference: Option<bool>,
    /// `true`: the record is a run-up, judged window by window (`report.runup`, the speeds
    /// tracked from the spectrum); an upload's `tach` part makes it one too.
    #[serde(default)]
    pub runup: Option<bool>,
}

/// A measurement as the service answers it: what was measured, and its report.
#[derive(Debug, Serialize, ToSchema)]
pub struct MeasurementView {
    pub id: String,
    pub machine: String,
    pub sensor: String,
    /// RFC 3339.
    pub taken_at: String,
    /// When the service stored it, RFC 3339.
    pub stored_at: String,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    pub sample_count: usize,
    /// Whether its raw samples are still kept (they go after `--raw-retention-days`, except
    /// for references): `rediagnose` and the plot need them.
    pub samples_kept: bool,
    /// The nominal speeds given, rpm (none: estimated).
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    /// Set when it is one of the machine's healthy references.
    pub reference: Option<ReferenceMark>,
    /// The references its verdict was judged with, by measurement id.
    pub references_used: Vec<String>,
    /// The labelled spectrum as SVG.
    pub plot: String,
    /// The report, as `/v1/diagnoses` gives it.
    pub report: DiagnosisReport,
}

impl From<StoredMeasurement> for MeasurementView {
    fn from(m: StoredMeasurement) -> Self {
        let plot = format!(
            "/v1/machines/{}/measurements/{}/plots/spectrum",
            m.machine_id, m.id
        );
        Self {
            plot,
            id: m.id,
            machine: m.machine_id,
            sensor: m.sensor,
            taken_at: rfc3339(m.taken_at),
            stored_at: rfc3339(m.created_at),
            sample_rate_hz: m.sample_rate_hz,
            sample_count: m.sample_count,
            samples_kept: m.samples.is_some(),
            n1_rpm: m.n1_rpm,
            n2_rpm: m.n2_rpm,
            reference: m.reference,
            references_used: m.references_used,
            report: m.report,
        }
    }
}

/// A measurement upload: the signal as a file and the fields of the JSON form as text parts.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // Never built: the document is what it is for.
pub struct MeasurementUpload {
    /// The signal: CSV, WAV, or JSON.
    #[schema(value_type = String, format = Binary)]
    file: Vec<u8>,
    sensor: String,
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    sample_rate_hz: Option<f64>,
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n1_rpm: Option<f64>,
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n2_rpm: Option<f64>,
    #[schema(nullable = false, format = DateTime)]
    taken_at: Option<String>,
    /// `true` or `false`.
    #[schema(nullable = false)]
    reference: Option<bool>,
    #[schema(nullable = false)]
    reference_reason: Option<String>,
    #[schema(nullable = false)]
    force_reference: Option<bool>,
    /// The CSV column or WAV channel holding the signal.
    #[schema(nullable = false)]
    channel: Option<String>,
    /// The file's tach channels as JSON text, `{"lp": "tach_lp", "hp": "tach_hp",
    /// "pulses_per_rev": 1}`: the record is a run-up, its speeds from their pulses.
    #[schema(value_type = Option<TachChannels>, nullable = false)]
    tach: Option<String>,
    /// `true`: the record is a run-up (speeds tracked from the spectrum without `tach`).
    #[schema(nullable = false)]
    runup: Option<bool>,
}

const MEASUREMENT_PARTS: [&str; 12] = [
    "tach",
    "runup",
    "file",
    "sensor",
    "sample_rate_hz",
    "n1_rpm",
    "n2_rpm",
    "taken_at",
    "reference",
    "reference_reason",
    "force_reference",
    "channel",
];

/// A measurement's body, read but not parsed.
enum MeasurementBody {
    Json(JsonBody),
    Upload(Vec<UploadPart>),
}

impl MeasurementBody {
    /// Its fingerprint for an Idempotency-Key: the JSON's bytes, or the upload's parts.
    fn fingerprint(&self, scope: &str) -> Fingerprint {
        let mut fingerprint = Fingerprint::new(scope);
        match self {
            Self::Json(json) => fingerprint.add("json", &json.0),
            Self::Upload(parts) => {
                for part in parts {
                    fingerprint.add(&part.name, &part.bytes);
                }
            }
        }
        fingerprint
    }
}

fn flag(name: &str, text: &str) -> Result<bool, ApiError> {
    match text.trim() {
        "true" => Ok(true),
        "false" => Ok(false),
        other => Err(
            ApiError::unprocessable(format!("{name}: {other:?} is not true or false"))
                .with_field(name),
        ),
    }
}

/// The text fields of an upload as a request without samples.
fn upload_fields(parts: &[UploadPart]) -> Result<MeasurementRequest, ApiError> {
    let mut request = MeasurementRequest {
        sensor: String::new(),
        samples: Vec::new(),
        sample_rate_hz: None,
        n1_rpm: None,
        n2_rpm: None,
        taken_at: None,
        reference: None,
        reference_reason: None,
        force_reference: None,
        runup: None,
    };
    for part in parts
        .iter()
        .filter(|p| !["file", "channel", "tach"].contains(&p.name.as_str()))
    {
        let text = String::from_utf8_lossy(&part.bytes).into_owned();
        let name = part.name.as_str();
        match name {
            "sensor" => request.sensor = text,
            "sample_rate_hz" => request.sample_rate_hz = Some(number(name, &text)?),
            "n1_rpm" => request.n1_rpm = Some(number(name, &text)?),
            "n2_rpm" => request.n2_rpm = Some(number(name, &text)?),
            "taken_at" => request.taken_at = Some(text),
            "reference" => request.reference = Some(flag(name, &text)?),
            "reference_reason" => request.reference_reason = Some(text),
            "runup" => request.runup = Some(flag(name, &text)?),
            _ => request.force_reference = Some(flag(name, &text)?),
        }
    }
    Ok(request)
}

/// The body read against the machine: the sensor known, the samples in metres at a known
/// sample rate, the time parsed.
fn arrival(
    body: MeasurementBody,
    machine: &Machine,
    cap: usize,
) -> Result<NewMeasurement, ApiError> {
    let (request, parts) = match body {
        MeasurementBody::Json(json) => (json.parse::<MeasurementRequest>()?, None),
        MeasurementBody::Upload(parts) => (upload_fields(&parts)?, Some(parts)),
    };
    let sensor = machine.spec.sensor(&request.sensor).ok_or_else(|| {
        let known: Vec<&str> = machine
            .spec
            .sensors
            .iter()
            .map(|s| s.name.as_str())
            .collect();
        ApiError::unprocessable(format!(
            "sensor: the machine has no sensor {:?} (it has {})",
            request.sensor,
            known.join(", ")
        ))
        .with_field("sensor")
    })?;
    let read = ReadOptions {
        sample_rate_hz: request.sample_rate_hz.or(sensor.sample_rate_hz),
        channel: None,
        resolution_hz: Some(1.0),
        max_samples: cap,
    };
    let mut tach = None;
    let signal = match parts {
        None => {
            let rate = read.sample_rate_hz.ok_or_else(|| {
                ApiError::unprocessable(
                    "sample_rate_hz: give it, or give the sensor a sample_rate_hz",
                )
                .with_field("sample_rate_hz")
            })?;
            signal_from_samples(request.samples, Some(rate), &read)?
        }
        Some(parts) => {
            let channel = parts.iter().find(|p| p.name == "channel");
            let read = ReadOptions {
                channel: channel.map(|p| String::from_utf8_lossy(&p.bytes).into_owned()),
                ..read
            };
            let file = parts.iter().find(|p| p.name == "file").ok_or_else(|| {
                ApiError::unprocessable("file: the upload has no file part").with_field("file")
            })?;
            if let Some(part) = parts.iter().find(|p| p.name == "tach") {
                let channels =
                    parse_json::<TachChannels>(&part.bytes).map_err(|e| e.with_field("tach"))?;
                let (lp, hp) = file.tach_channels(&read, &channels.lp, &channels.hp)?;
                tach = Some(TachRecord {
                    lp,
                    hp,
                    pulses_per_rev: channels.pulses_per_rev,
                });
            }
            file.signal(&read, "", "file")?
        }
    };
    let factor = sensor.metres_per_unit().map_err(|reason| {
        ApiError::unprocessable(format!("sensor: {reason}")).with_field("sensor")
    })?;
    let taken_at = match request.taken_at.as_deref() {
        None => now(),
        Some(text) => parse_rfc3339(text).map_err(|reason| {
            ApiError::unprocessable(format!("taken_at: {reason}")).with_field("taken_at")
        })?,
    };
    let mark = match (request.reference, request.reference_reason) {
        (Some(true), reason) => Some(MarkRequest {
            reason: reason.unwrap_or_else(|| "marked healthy when it was taken".to_owned()),
            force: request.force_reference.unwrap_or(false),
        }),
        (_, Some(_)) => {
            return Err(
                ApiError::unprocessable("reference_reason: only with reference: true")
                    .with_field("reference_reason"),
            );
        }
        _ => None,
    };
    Ok(NewMeasurement {
        input: MeasurementInput {
            sensor: sensor.name.clone(),
            samples: signal.samples.iter().map(|x| x * factor).collect(),
            sample_rate_hz: signal.sample_rate_hz,
            n1_rpm: request.n1_rpm,
            n2_rpm: request.n2_rpm,
            taken_at,
            runup: request.runup.unwrap_or(false),
            tach,
        },
        mark,
    })
}

/// Where the service judges measurements: its store, its populations, `--population-rigs`
/// rigs on the service's threads.
fn bench(state: &AppState) -> Bench<'_> {
    Bench {
        store: state.machines.as_ref(),
        populations: state.runner.populations(),
        settings: PopulationSettings {
            rigs: state.config.population_rigs,
            threads: state.config.max_running().clamp(1, 4),
            ..PopulationSettings::default()
        },
        max_measurements: u64::try_from(state.config.max_measurements_per_machine)
            .unwrap_or(u64::MAX),
    }
}

/// A refused reference, naming the request's field that forces it (`force_field`).
fn reference_refusal(error: AppError, force_field: &str) -> ApiError {
    match error {
        AppError::TooLikeRub { .. } => ApiError::unprocessable(format!(
            "{force_field}: {error}. Give {force_field}: true to mark it anyway"
        ))
        .with_field(force_field),
        other => other.into(),
    }
}

/// Add a measurement of the machine: it is diagnosed against the machine's model and its
/// references at nearby speeds (the model-based verdict), and stored with its report and raw
/// samples.
///
/// Takes `application/json` (`sensor`, `samples`, `sample_rate_hz`, `n1_rpm`, `n2_rpm`,
/// `taken_at`, `reference`, …) or `multipart/form-data` (a `file` part in CSV, WAV or JSON and
/// the same fields as text parts, `channel` to pick a column). Samples are in the sensor's
/// units. Rules beyond the schema, each 422 naming the field: the sensor is one of the
/// machine's (`sensor`); a sample rate is given or the sensor has one; the speeds, given or
/// estimated, lie in the machine's operating range (`n1_rpm`, `n2_rpm`); the record lasts
/// 4 periods of N2 − N1 and at least `1 / 1 Hz`; a measurement marked `reference` whose own
/// verdict reads rub, or a probability of rub above 0.5, is refused unless
/// `force_reference` (`force_reference`). A refused
/// measurement is not stored. The first measurement near a new operating point simulates
/// the machine's population there (seconds); the next ones reuse it.
#[utoipa::path(post, path = "/v1/machines/{id}/measurements", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("Idempotency-Key" = Option<String>, Header, description = super::idempotency::KEY_PARAMETER)),
    request_body(content(
        (MeasurementRequest = "application/json"),
        (MeasurementUpload = "multipart/form-data")),
        description = "A measurement as JSON, or an uploaded file"),
    responses(
        (status = 201, description = "Stored, with its report", body = MeasurementView, headers(("Location" = String, description = "The measurement's URL"))),
        (status = 400, description = "Malformed JSON or multipart", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A request with this Idempotency-Key is still under way, or the resource it made was deleted since", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body or signal too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Neither JSON nor multipart", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A bad measurement", body = Problem, content_type = "application/problem+json")))]
pub async fn create_measurement(
    State(state): State<AppState>,
    Path(id): Path<String>,
    request: Request,
) -> Result<Response, ApiError> {
    let key = idempotency::key_of(request.headers())?;
    let commitment = committing(&request);
    let body = if is_json(request.headers()) {
        MeasurementBody::Json(JsonBody(
            json_bytes(request, state.config.json_body_limit).await?,
        ))
    } else if media_type(request.headers()).as_deref() == Some("multipart/form-data") {
        let multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| ApiError::new(Code::MalformedMultipart, e.body_text()))?;
        MeasurementBody::Upload(read_parts(multipart, &MEASUREMENT_PARTS, &[]).await?)
    } else {
        return Err(ApiError::unsupported_media_type(
            "send the measurement as application/json or multipart/form-data",
        ));
    };
    let scope = format!("POST /v1/machines/{id}/measurements");
    let fingerprint = body.fingerprint(&scope);
    let resource = idempotency::resource_id(&state, scope, key, fingerprint, &commitment).await?;
    if let Some(answer) = replay(&state, &id, &resource).await? {
        resource.stored().await;
        return Ok(answer);
    }
    resource.check_not_gone("measurement")?;
    // Diagnoses simulate: as many at once as jobs run. The permit moves into the work, which
    // holds it until it ends, whatever happens to the request meanwhile.
    let permit = state.diagnoses.acquire().await?;
    let working = state.clone();
    let (machine_id, measurement_id) = (id.clone(), resource.id.clone());
    let stored = off_runtime(move || {
        let state = working;
        let _running = state.diagnoses.running(&permit);
        let machine = find_machine(&state, &machine_id)?;
        let arrival = arrival(body, &machine, state.config.max_signal_samples)?;
        let stored = bench(&state)
            .measure(&machine, arrival, measurement_id, &|| commitment.commit())
            .map_err(|e| reference_refusal(e, "force_reference"))?;
        Ok(MeasurementView::from(stored))
    })
    .await;
    let view = match stored {
        Ok(view) => view,
        // Two requests raced with one key (one of them past a stale claim): the other stored it.
        Err(error) => match replay(&state, &id, &resource).await? {
            Some(answer) => {
                resource.stored().await;
                return Ok(answer);
            }
            None => {
                resource.unstored().await;
                return Err(error);
            }
        },
    };
    resource.stored().await;
    created(view)
}

/// A stored measurement answered as its creation was: 201 with its `Location`.
fn created(view: MeasurementView) -> Result<Response, ApiError> {
    let location = format!("/v1/machines/{}/measurements/{}", view.machine, view.id);
    located(StatusCode::CREATED, &location, view)
}

/// The earlier answer of a request with the same Idempotency-Key, when its measurement was
/// stored.
async fn replay(
    state: &AppState,
    machine: &str,
    resource: &ResourceId,
) -> Result<Option<Response>, ApiError> {
    if !resource.keyed() {
        return Ok(None);
    }
    let (store, machine, mid) = (
        state.machines.clone(),
        machine.to_owned(),
        resource.id.clone(),
    );
    let found = off_runtime(move || Ok(store.measurement(&machine, &mid)?)).await?;
    found
        .map(|m| created(MeasurementView::from(m)).map(idempotency::replayed))
        .transpose()
}

/// The request's commitment to its write (one outside the timeout middleware always commits).
pub(super) fn committing(request: &Request) -> Commitment {
    request
        .extensions()
        .get::<Commitment>()
        .cloned()
        .unwrap_or_else(Commitment::unbounded)
}

/// `?since=&until=&limit=` of a measurement list.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct MeasurementListQuery {
    /// Taken at or after, RFC 3339.
    #[param(format = DateTime)]
    pub since: Option<String>,
    /// Taken before, RFC 3339 (the `next` page moves it).
    #[param(format = DateTime)]
    pub until: Option<String>,
    /// At most this many (default 100).
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<u64>,
}

/// A measurement in a list.
#[derive(Debug, Serialize, ToSchema)]
pub struct MeasurementItem {
    pub id: String,
    pub sensor: String,
    /// RFC 3339.
    pub taken_at: String,
    pub reading: Reading,
    pub probability: Option<f64>,
    pub contact_fraction: Option<f64>,
    pub reference: bool,
}

/// A page of measurements, newest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct MeasurementPage {
    pub measurements: Vec<MeasurementItem>,
    /// The next (older) page's URL, when this one is full.
    pub next: Option<String>,
}

fn time_query(name: &str, text: Option<&str>) -> Result<Option<f64>, ApiError> {
    text.map(|t| {
        parse_rfc3339(t).map_err(|reason| {
            ApiError::new(Code::BadQuery, format!("{name}: {reason}")).with_field(name)
        })
    })
    .transpose()
}

/// A machine's measurements taken in `[since, until)`, newest first, a page at a time.
#[utoipa::path(get, path = "/v1/machines/{id}/measurements", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), MeasurementListQuery),
    responses(
        (status = 200, description = "A page of measurements", body = MeasurementPage),
        (status = 400, description = "A bad query", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json")))]
pub async fn list_measurements(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(query): ApiQuery<MeasurementListQuery>,
) -> Result<Json<MeasurementPage>, ApiError> {
    let limit = query.limit.unwrap_or(100);
    if !(1..=1000).contains(&limit) {
        return Err(
            ApiError::new(Code::BadQuery, format!("limit: 1 to 1000, got {limit}"))
                .with_field("limit"),
        );
    }
    let since = time_query("since", query.since.as_deref())?;
    let until = time_query("until", query.until.as_deref())?;
    let page = off_runtime(move || {
        let machine = find_machine(&state, &id)?;
        let found = state.machines.measurements(
            &machine.id,
            &MeasurementQuery {
                since,
                until,
                limit,
            },
        )?;
        let next = (found.len() as u64 == limit).then(|| {
            let oldest = found.last().map_or(0.0, |m| m.taken_at);
            let mut next = format!(
                "/v1/machines/{}/measurements?limit={limit}&until={}",
                machine.id,
                rfc3339(oldest)
            );
            if let Some(since) = query.since.as_deref() {
                next.push_str(&format!("&since={since}"));
            }
            next
        });
        let measurements = found
            .into_iter()
            .map(|m| MeasurementItem {
                id: m.id,
                sensor: m.sensor,
                taken_at: rfc3339(m.taken_at),
                reading: m.reading,
                probability: m.probability,
                contact_fraction: m.contact_fraction,
                reference: m.reference,
            })
            .collect();
        Ok(MeasurementPage { measurements, next })
    })
    .await?;
    Ok(Json(page))
}

fn find_measurement(
    state: &AppState,
    id: &str,
    mid: &str,
) -> Result<(Machine, StoredMeasurement), ApiError> {
    let machine = find_machine(state, id)?;
    let measurement = state
        .machines
        .measurement(&machine.id, mid)?
        .ok_or_else(|| {
            ApiError::not_found(format!("the machine has no measurement with id {mid:?}"))
        })?;
    Ok((machine, measurement))
}

/// One measurement with its report.
#[utoipa::path(get, path = "/v1/machines/{id}/measurements/{mid}", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("mid" = String, Path, description = "The measurement's id")),
    responses(
        (status = 200, description = "The measurement", body = MeasurementView),
        (status = 404, description = "No such machine or measurement", body = Problem, content_type = "application/problem+json")))]
pub async fn get_measurement(
    State(state): State<AppState>,
    Path((id, mid)): Path<(String, String)>,
) -> Result<Json<MeasurementView>, ApiError> {
    let (_, measurement) = off_runtime(move || find_measurement(&state, &id, &mid)).await?;
    Ok(Json(measurement.into()))
}

/// Diagnose a measurement again, with the machine and its references as they are now (never
/// itself): its report is replaced. A reference keeps its mark.
#[utoipa::path(post, path = "/v1/machines/{id}/measurements/{mid}/rediagnose", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("mid" = String, Path, description = "The measurement's id")),
    responses(
        (status = 200, description = "The measurement with its new report", body = MeasurementView),
        (status = 404, description = "No such machine or measurement", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Its raw samples are no longer kept", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "It cannot be diagnosed against the machine as it is now", body = Problem, content_type = "application/problem+json")))]
pub async fn rediagnose_measurement(
    State(state): State<AppState>,
    Path((id, mid)): Path<(String, String)>,
    commitment: Option<Extension<Commitment>>,
) -> Result<Json<MeasurementView>, ApiError> {
    let commitment = commitment.map_or_else(Commitment::unbounded, |c| c.0);
    let permit = state.diagnoses.acquire().await?;
    let view = off_runtime(move || {
        let _running = state.diagnoses.running(&permit);
        let (machine, measurement) = find_measurement(&state, &id, &mid)?;
        let measurement =
            bench(&state).rediagnose(&machine, measurement, &|| commitment.commit())?;
        Ok(MeasurementView::from(measurement))
    })
    .await?;
    Ok(Json(view))
}

/// A reference mark's request.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ReferenceRequest {
    /// Why the measurement is healthy.
    #[schema(min_length = 1, max_length = 500)]
    pub reason: String,
    /// Mark it although its verdict reads rub, or a probability of rub above 0.5.
    pub force: Option<bool>,
}

/// Mark a measurement as a healthy reference of its machine, with a reason. One that reads
/// rub, or a probability of rub above 0.5, is refused (422, field `force`) unless `force` is
/// true.
#[utoipa::path(put, path = "/v1/machines/{id}/measurements/{mid}/reference", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("mid" = String, Path, description = "The measurement's id")),
    request_body(content = ReferenceRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The measurement, marked", body = MeasurementView),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine or measurement", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Its raw samples are no longer kept, so it cannot serve as a reference", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "It reads like rub and force is not set", body = Problem, content_type = "application/problem+json")))]
pub async fn mark_reference(
    State(state): State<AppState>,
    Path((id, mid)): Path<(String, String)>,
    body: JsonBody,
) -> Result<Json<MeasurementView>, ApiError> {
    let view = off_runtime(move || {
        let request: ReferenceRequest = body.parse()?;
        let mark = MarkRequest::new(request.reason, request.force.unwrap_or(false))?;
        let (_, measurement) = find_measurement(&state, &id, &mid)?;
        let marked = measure::mark_reference(state.machines.as_ref(), measurement, mark)
            .map_err(|e| reference_refusal(e, "force"))?;
        Ok(MeasurementView::from(marked))
    })
    .await?;
    Ok(Json(view))
}

/// Unmark a reference: later diagnoses no longer use it (its raw samples then follow the
/// retention).
#[utoipa::path(delete, path = "/v1/machines/{id}/measurements/{mid}/reference", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("mid" = String, Path, description = "The measurement's id")),
    responses(
        (status = 200, description = "The measurement, unmarked", body = MeasurementView),
        (status = 404, description = "No such machine or measurement", body = Problem, content_type = "application/problem+json")))]
pub async fn unmark_reference(
    State(state): State<AppState>,
    Path((id, mid)): Path<(String, String)>,
) -> Result<Json<MeasurementView>, ApiError> {
    let view = off_runtime(move || {
        let (_, measurement) = find_measurement(&state, &id, &mid)?;
        let unmarked = measure::unmark_reference(state.machines.as_ref(), measurement)?;
        Ok(MeasurementView::from(unmarked))
    })
    .await?;
    Ok(Json(view))
}

/// `?scale=` of a measurement's spectrum.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct MeasurementPlotQuery {
    /// Amplitude axis: `linear` (default) or `log`.
    #[param(value_type = Option<crate::plot::AmplitudeScale>)]
    pub scale: Option<String>,
}

/// A measurement's labelled spectrum as SVG, drawn as `/v1/diagnoses` draws one.
#[utoipa::path(get, path = "/v1/machines/{id}/measurements/{mid}/plots/spectrum", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), ("mid" = String, Path, description = "The measurement's id"), MeasurementPlotQuery),
    responses(
        (status = 200, description = "The spectrum", body = String, content_type = "image/svg+xml"),
        (status = 400, description = "A bad scale", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine or measurement", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Its raw samples are no longer kept", body = Problem, content_type = "application/problem+json")))]
pub async fn measurement_plot(
    State(state): State<AppState>,
    Path((id, mid)): Path<(String, String)>,
    ApiQuery(query): ApiQuery<MeasurementPlotQuery>,
) -> Result<Response, ApiError> {
    let scale: AmplitudeScale = query.scale.as_deref().unwrap_or("linear").parse()?;
    let svg = off_runtime(move || {
        let (_, measurement) = find_measurement(&state, &id, &mid)?;
        let spectrum = Spectrum::new(
            kept_samples(&measurement).map_err(ApiError::from)?,
            measurement.sample_rate_hz,
            Window::Hann,
        );
        Ok(plot_diagnosis(&measurement.report, &spectrum, scale)?)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, HeaderValue::from_static(SVG))], svg).into_response())
}
