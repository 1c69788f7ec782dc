//! `/v1/machines`: machines the service remembers, and their health for dashboards.

use std::collections::BTreeMap;

use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::AppState;
use super::deadline::Commitment;
use super::error::{ApiError, Code, Problem};
use super::extract::{ApiQuery, JsonBody, off_runtime};
use crate::app::AppError;
use crate::app::limits::check_size;
use crate::diagnosis::{Reading, Verdict};
use crate::machines::{
    EVIDENCE_LOOKBACK, Machine, MachineError, MachineSpec, OperatingRange, Sensor, Written,
    evidence_of, rfc3339,
};
use crate::model::RotorSystem;
use crate::store::now;

/// A machine as the service answers it.
#[derive(Debug, Serialize, ToSchema)]
pub struct MachineView {
    pub id: String,
    pub name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub system: Option<RotorSystem>,
    pub sensors: Vec<Sensor>,
    pub tags: BTreeMap<String, String>,
    pub operating_range: OperatingRange,
    /// RFC 3339.
    pub created_at: String,
    /// RFC 3339.
    pub updated_at: String,
    /// 1 when created, one more on each change; the `ETag` of its answers is this number,
    /// quoted (`"3"`), for `If-Match`.
    pub version: u64,
}

impl From<Machine> for MachineView {
    fn from(machine: Machine) -> Self {
        let spec = machine.spec;
        Self {
            id: machine.id,
            name: spec.name,
            preset: spec.preset,
            system: spec.system,
            sensors: spec.sensors,
            tags: spec.tags,
            operating_range: spec.operating_range,
            created_at: rfc3339(machine.created_at),
            updated_at: rfc3339(machine.updated_at),
            version: machine.version,
        }
    }
}

/// How many times a change is read, applied and written before concurrent changes, each of
/// which got in first, make it give up (409 `edit_conflict`).
const WRITE_ATTEMPTS: usize = 16;

/// A machine's entity tag: its version, strong and quoted.
fn etag(version: u64) -> HeaderValue {
    HeaderValue::from_str(&format!("\"{version}\"")).expect("digits and quotes are a header")
}

/// A machine's answer: its view as JSON, its `ETag`, and a `Location` when it is new.
fn machine_response(status: StatusCode, machine: Machine, location: bool) -> Response {
    let tag = etag(machine.version);
    let view = MachineView::from(machine);
    let mut response = (status, [(header::ETAG, tag)], Json(&view)).into_response();
    if location {
        let url = HeaderValue::from_str(&format!("/v1/machines/{}", view.id))
            .expect("a machine's id is a header");
        response.headers_mut().insert(header::LOCATION, url);
    }
    response
}

/// A request's `If-Match`: `*`, or the entity tags it lists (every `If-Match` line, as
/// given). Compared strongly (RFC 9110): a weak tag, `W/"3"`, never matches.
#[derive(Debug, Clone)]
enum IfMatch {
    Any,
    Tags(Vec<String>),
}

impl IfMatch {
    /// The request's condition, if it has one.
    fn of(headers: &HeaderMap) -> Option<Self> {
        let mut tags = Vec::new();
        let mut present = false;
        for value in headers.get_all(header::IF_MATCH) {
            present = true;
            let text = value.to_str().unwrap_or("");
            tags.extend(
                text.split(',')
                    .map(str::trim)
                    .filter(|t| !t.is_empty())
                    .map(str::to_owned),
            );
        }
        if !present {
            None
        } else if tags.iter().any(|t| t == "*") {
            Some(Self::Any)
        } else {
            Some(Self::Tags(tags))
        }
    }

    /// Whether a machine at `version` may be changed; 412 `version_mismatch` naming both
    /// versions if not.
    fn check(&self, version: u64) -> Result<(), ApiError> {
        let tags = match self {
            Self::Any => return Ok(()),
            Self::Tags(tags) => tags,
        };
        let current = format!("\"{version}\"");
        if tags.contains(&current) {
            return Ok(());
        }
        let given = if tags.is_empty() {
            "no entity tag".to_owned()
        } else {
            tags.join(", ")
        };
        Err(ApiError::new(
            Code::VersionMismatch,
            format!(
                "If-Match: {given} names no version the machine is at; it is at version {version} now (ETag {current}): read it again and make the change on that"
            ),
        )
        .with_field("If-Match"))
    }
}

/// The machine changed under a request on each of its attempts.
fn edit_conflict() -> ApiError {
    ApiError::new(
        Code::EditConflict,
        format!(
            "the machine was changed by other requests {WRITE_ATTEMPTS} times while this one tried to change it; send it again"
        ),
    )
}

/// Every machine, by name.
#[derive(Debug, Serialize, ToSchema)]
pub struct MachineList {
    pub machines: Vec<MachineView>,
}

/// Changes to a machine: each field given replaces the machine's (`preset` or `system`
/// replaces the rotor system whichever it had). Measurements already taken keep their reports;
/// `rediagnose` judges one again with the machine as it is.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MachinePatch {
    #[schema(schema_with = crate::machines::schema::patch_name)]
    pub name: Option<String>,
    pub preset: Option<String>,
    pub system: Option<RotorSystem>,
    #[schema(min_items = 1, max_items = 32)]
    pub sensors: Option<Vec<Sensor>>,
    #[schema(schema_with = crate::machines::schema::patch_tags)]
    pub tags: Option<BTreeMap<String, String>>,
    pub operating_range: Option<OperatingRange>,
}

impl From<MachineError> for ApiError {
    fn from(error: MachineError) -> Self {
        ApiError::unprocessable(error.to_string()).with_field(error.field)
    }
}

/// Normalises a machine's names and checks it as the service takes it: its own rules, then
/// the size limits.
fn checked(spec: &mut MachineSpec, state: &AppState) -> Result<(), ApiError> {
    spec.normalise()?;
    let system = spec.check()?;
    Ok(check_size(&state.config.limits(), &system)?)
}

fn no_machine(id: &str) -> ApiError {
    ApiError::not_found(format!("there is no machine with id {id:?}"))
}

/// The machine `id`, or 404.
pub(super) fn find_machine(state: &AppState, id: &str) -> Result<Machine, ApiError> {
    state.machines.machine(id)?.ok_or_else(|| no_machine(id))
}

/// Add a machine: a name, a rotor system (preset or system, with its uncertainty), sensors.
///
/// Rules beyond the schema, each 422 naming the field: exactly one of `preset` and `system`;
/// the system is valid and has two rotors and a rub limiter (a model-based verdict needs
/// them); each sensor's node exists in it; sensor names are unique; `units` is a displacement
/// (`m`, `mm`, `um`: velocity and acceleration are refused); names (the machine's, its
/// sensors', tag keys and values) are trimmed and normalised to NFC, then 1 to 100 characters
/// with no control or format character (the 422 names its code point), at most 32 tags, no two
/// tag keys that are one key once normalised (`tags`, naming both); a range has 0 < min_rpm ≤ max_rpm. A name already
/// taken is 409 `name_taken`. At most `--max-machines` (default 1000) machines, counted in
/// the same transaction as the insert, so concurrent requests never store more.
#[utoipa::path(post, path = "/v1/machines", tag = "machines",
    request_body(content = MachineSpec, content_type = "application/json"),
    responses(
        (status = 201, description = "Created", body = MachineView, headers(
            ("Location" = String, description = "The machine's URL"),
            ("ETag" = String, description = "The machine's version, quoted: `\"1\"`"))),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The name is taken", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An invalid machine, or too many machines", body = Problem, content_type = "application/problem+json")))]
pub async fn create_machine(
    State(state): State<AppState>,
    commitment: Option<Extension<Commitment>>,
    body: JsonBody,
) -> Result<Response, ApiError> {
    let commitment = committed_by(commitment);
    let machine = off_runtime(move || {
        let mut spec: MachineSpec = body.parse()?;
        checked(&mut spec, &state)?;
        let time = now();
        let machine = Machine {
            id: uuid::Uuid::new_v4().to_string(),
            spec,
            created_at: time,
            updated_at: time,
            version: 1,
        };
        let limit = u64::try_from(state.config.max_machines).unwrap_or(u64::MAX);
        commit(&commitment)?;
        if !state.machines.create_machine(&machine, limit)? {
            return Err(ApiError::unprocessable(format!(
                "name: the service keeps at most {} machines (--max-machines); delete one first",
                state.config.max_machines
            ))
            .with_field("name"));
        }
        Ok(machine)
    })
    .await?;
    Ok(machine_response(StatusCode::CREATED, machine, true))
}

/// A request's commitment to write (none outside the timeout middleware: always commits).
fn committed_by(commitment: Option<Extension<Commitment>>) -> Commitment {
    commitment.map_or_else(Commitment::unbounded, |c| c.0)
}

/// Commits the request to its write: refused (nothing written) once it was abandoned at its
/// deadline or by its client.
fn commit(commitment: &Commitment) -> Result<(), ApiError> {
    if commitment.commit() {
        Ok(())
    } else {
        Err(AppError::Abandoned.into())
    }
}

/// Every machine, by name.
#[utoipa::path(get, path = "/v1/machines", tag = "machines",
    responses((status = 200, description = "The machines", body = MachineList)))]
pub async fn list_machines(State(state): State<AppState>) -> Result<Json<MachineList>, ApiError> {
    let machines = off_runtime(move || Ok(state.machines.machines()?)).await?;
    Ok(Json(MachineList {
        machines: machines.into_iter().map(MachineView::from).collect(),
    }))
}

/// One machine.
#[utoipa::path(get, path = "/v1/machines/{id}", tag = "machines",
    params(("id" = String, Path, description = "The machine's id")),
    responses(
        (status = 200, description = "The machine", body = MachineView, headers(
            ("ETag" = String, description = "The machine's version, quoted (`\"3\"`): give it as `If-Match` to change the machine only as read"))),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json")))]
pub async fn get_machine(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let machine = off_runtime(move || find_machine(&state, &id)).await?;
    Ok(machine_response(StatusCode::OK, machine, false))
}

impl MachinePatch {
    /// The fields given, over `spec`.
    fn apply(&self, spec: &mut MachineSpec) {
        if self.preset.is_some() || self.system.is_some() {
            spec.preset.clone_from(&self.preset);
            spec.system.clone_from(&self.system);
        }
        if let Some(name) = &self.name {
            spec.name.clone_from(name);
        }
        if let Some(sensors) = &self.sensors {
            spec.sensors.clone_from(sensors);
        }
        if let Some(tags) = &self.tags {
            spec.tags.clone_from(tags);
        }
        if let Some(range) = self.operating_range {
            spec.operating_range = range;
        }
    }
}

/// The `If-Match` parameter of the operations that change a machine.
const IF_MATCH: &str = "The machine's `ETag` as read (`\"3\"`), or `*`: the change is made only while the machine is at that version, else 412 `version_mismatch`";

/// Change a machine: the fields given replace its own, and the whole is checked as on
/// creation (422 naming the field; 409 for a name taken).
///
/// With `If-Match`, the change is made only to the version named (412 `version_mismatch`,
/// field `If-Match`, otherwise). Without it, concurrent changes of a machine are never lost:
/// each is applied to the machine as the one before left it, read and written again when
/// another got in between (409 `edit_conflict` if that happens 16 times in a row).
#[utoipa::path(patch, path = "/v1/machines/{id}", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"),
        ("If-Match" = Option<String>, Header, nullable = false, description = IF_MATCH)),
    request_body(content = MachinePatch, content_type = "application/json"),
    responses(
        (status = 200, description = "The machine as changed", body = MachineView, headers(
            ("ETag" = String, description = "The machine's new version, quoted"))),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The name is taken, or concurrent changes won every attempt", body = Problem, content_type = "application/problem+json"),
        (status = 412, description = "`If-Match` names another version", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An invalid machine", body = Problem, content_type = "application/problem+json")))]
pub async fn patch_machine(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    commitment: Option<Extension<Commitment>>,
    body: JsonBody,
) -> Result<Response, ApiError> {
    let condition = IfMatch::of(&headers);
    let commitment = committed_by(commitment);
    let machine = off_runtime(move || {
        let patch: MachinePatch = body.parse()?;
        for _ in 0..WRITE_ATTEMPTS {
            let mut machine = find_machine(&state, &id)?;
            if let Some(condition) = &condition {
                condition.check(machine.version)?;
            }
            patch.apply(&mut machine.spec);
            checked(&mut machine.spec, &state)?;
            machine.updated_at = now();
            commit(&commitment)?;
            // Written only if nothing was written since the read; else read again.
            match state.machines.update_machine(&machine)? {
                Written::Done => {
                    machine.version += 1;
                    return Ok(machine);
                }
                Written::Missing => return Err(no_machine(&id)),
                Written::Stale => {}
            }
        }
        Err(edit_conflict())
    })
    .await?;
    Ok(machine_response(StatusCode::OK, machine, false))
}

/// Delete a machine with all its measurements, references and reports.
///
/// They go in the same transaction: a measurement posted meanwhile is stored first and
/// deleted with the machine, or refused 404. With `If-Match`, only the version named is
/// deleted (412 `version_mismatch` otherwise).
#[utoipa::path(delete, path = "/v1/machines/{id}", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"),
        ("If-Match" = Option<String>, Header, nullable = false, description = IF_MATCH)),
    responses(
        (status = 204, description = "Deleted"),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Concurrent changes won every attempt", body = Problem, content_type = "application/problem+json"),
        (status = 412, description = "`If-Match` names another version", body = Problem, content_type = "application/problem+json")))]
pub async fn delete_machine(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    commitment: Option<Extension<Commitment>>,
) -> Result<StatusCode, ApiError> {
    let condition = IfMatch::of(&headers);
    let commitment = committed_by(commitment);
    off_runtime(move || {
        for _ in 0..WRITE_ATTEMPTS {
            let version = match &condition {
                None => None,
                Some(condition) => {
                    let machine = find_machine(&state, &id)?;
                    condition.check(machine.version)?;
                    Some(machine.version)
                }
            };
            commit(&commitment)?;
            match state.machines.delete_machine(&id, version)? {
                Written::Done => return Ok(StatusCode::NO_CONTENT),
                Written::Missing => return Err(no_machine(&id)),
                // Changed since the read: read again, and check the condition on that.
                Written::Stale => {}
            }
        }
        Err(edit_conflict())
    })
    .await
}

/// One point of a sensor's trend.
#[derive(Debug, Serialize, ToSchema)]
pub struct TrendView {
    /// RFC 3339.
    pub taken_at: String,
    /// The model-based probability of rub, 0 to 1.
    pub probability: Option<f64>,
    /// The estimated fraction of time in contact, 0 to 1 (0 when it reads healthy).
    pub contact_fraction: Option<f64>,
    /// `rub`, `marginal` or `healthy`.
    pub reading: crate::diagnosis::Reading,
    /// The measurement's id.
    pub measurement: String,
}

/// One sensor's health: its latest verdict and its trend.
#[derive(Debug, Serialize, ToSchema)]
pub struct SensorHealth {
    pub sensor: String,
    /// The latest measurement's verdict, as in its report; none before the first.
    pub latest: Option<Verdict>,
    /// When the latest was taken, RFC 3339.
    pub latest_taken_at: Option<String>,
    /// The latest measurement's id.
    pub latest_measurement: Option<String>,
    /// The newest `trend` measurements (default 100), oldest first.
    pub trend: Vec<TrendView>,
    /// Evidence over time: the sequential test over the latest measurements at the latest's
    /// operating point (references and `unlike_model` readings left out). What the alerting
    /// rules read; none before the first model-based measurement.
    pub evidence: Option<crate::assessment::SequentialReading>,
    /// The rub's speed band of the sensor's latest run-up measurement (its
    /// `report.runup.rub_speed_range_rpm`): lowest and highest N1 of the windows that read
    /// rub, rpm; null when that run-up has none, or the sensor has no run-up.
    #[schema(min_items = 2, max_items = 2)]
    pub rub_speed_range_rpm: Option<[f64; 2]>,
    /// The latest run-up measurement's id, whether or not it found a band.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latest_runup: Option<String>,
}

/// A machine's health.
#[derive(Debug, Serialize, ToSchema)]
pub struct MachineHealth {
    pub machine: String,
    pub name: String,
    /// The machine's combined reading: `rub` when any sensor's evidence reads rub (each
    /// sensor's test holds its own false-alarm rate), else `marginal` when any reads
    /// marginal, else `healthy`; none before any sensor has evidence.
    pub reading: Option<crate::diagnosis::Reading>,
    /// The sensors whose evidence reads rub.
    pub rubbing_sensors: Vec<String>,
    /// The rub's speed band over the sensors' latest run-ups: from the lowest to the highest
    /// N1 of their bands, rpm; null when none found one.
    #[schema(min_items = 2, max_items = 2)]
    pub rub_speed_range_rpm: Option<[f64; 2]>,
    pub sensors: Vec<SensorHealth>,
}

/// The fleet's health: every machine's, each sensor's latest verdict with a short trend.
#[derive(Debug, Serialize, ToSchema)]
pub struct FleetHealth {
    pub machines: Vec<MachineHealth>,
}

/// `?trend=` of a health request.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct HealthQuery {
    /// How many of the newest measurements each sensor's trend shows (default 100 for one
    /// machine, 10 for the fleet).
    #[param(minimum = 0, maximum = 10000)]
    pub trend: Option<u64>,
}

fn trend_length(query: &HealthQuery, default: u64) -> Result<u64, ApiError> {
    match query.trend {
        Some(n) if n > 10_000 => Err(ApiError::new(
            Code::BadQuery,
            format!("trend: at most 10000, got {n}"),
        )
        .with_field("trend")),
        n => Ok(n.unwrap_or(default)),
    }
}

fn machine_health(
    state: &AppState,
    machine: &Machine,
    trend: u64,
) -> Result<MachineHealth, ApiError> {
    let mut sensors = Vec::new();
    for sensor in &machine.spec.sensors {
        let latest = state.machines.latest(&machine.id, &sensor.name)?;
        let runup = state.machines.latest_runup(&machine.id, &sensor.name)?;
        // One query for the trend shown and the evidence's look-back.
        let mut points =
            state
                .machines
                .trend(&machine.id, &sensor.name, trend.max(EVIDENCE_LOOKBACK))?;
        let evidence = evidence_of(&points);
        let shown = points
            .len()
            .min(usize::try_from(trend).unwrap_or(usize::MAX));
        points.drain(..points.len() - shown);
        sensors.push(SensorHealth {
            rub_speed_range_rpm: runup
                .as_ref()
                .and_then(|m| m.report.runup.as_ref())
                .and_then(|r| r.rub_speed_range_rpm),
            latest_runup: runup.map(|m| m.id),
            evidence,
            sensor: sensor.name.clone(),
            latest_taken_at: latest.as_ref().map(|m| rfc3339(m.taken_at)),
            latest_measurement: latest.as_ref().map(|m| m.id.clone()),
            latest: latest.map(|m| m.report.verdict),
            trend: points
                .into_iter()
                .map(|p| TrendView {
                    taken_at: rfc3339(p.taken_at),
                    probability: p.probability,
                    contact_fraction: p.contact_fraction,
                    reading: p.reading,
                    measurement: p.id,
                })
                .collect(),
        });
    }
    let readings: Vec<Reading> = sensors
        .iter()
        .filter_map(|s| s.evidence.as_ref().map(|e| e.reading))
        .collect();
    let reading = [Reading::Rub, Reading::Marginal, Reading::Healthy]
        .into_iter()
        .find(|r| readings.contains(r));
    let rubbing_sensors = sensors
        .iter()
        .filter(|s| {
            s.evidence
                .as_ref()
                .is_some_and(|e| e.reading == Reading::Rub)
        })
        .map(|s| s.sensor.clone())
        .collect();
    let rub_speed_range_rpm = sensors
        .iter()
        .filter_map(|s| s.rub_speed_range_rpm)
        .reduce(|[low, high], [l, h]| [low.min(l), high.max(h)]);
    Ok(MachineHealth {
        machine: machine.id.clone(),
        name: machine.spec.name.clone(),
        rub_speed_range_rpm,
        reading,
        rubbing_sensors,
        sensors,
    })
}

/// A machine's health: per sensor the latest verdict and the trend of the rub probability and
/// the estimated contact fraction.
#[utoipa::path(get, path = "/v1/machines/{id}/health", tag = "machines",
    params(("id" = String, Path, description = "The machine's id"), HealthQuery),
    responses(
        (status = 200, description = "Its health", body = MachineHealth),
        (status = 400, description = "A bad query", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such machine", body = Problem, content_type = "application/problem+json")))]
pub async fn get_machine_health(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(query): ApiQuery<HealthQuery>,
) -> Result<Json<MachineHealth>, ApiError> {
    let trend = trend_length(&query, 100)?;
    let health = off_runtime(move || {
        let machine = find_machine(&state, &id)?;
        machine_health(&state, &machine, trend)
    })
    .await?;
    Ok(Json(health))
}

/// The fleet's health: every machine, by name, each sensor's latest verdict and trend.
#[utoipa::path(get, path = "/v1/machines/health", tag = "machines",
    params(HealthQuery),
    responses(
        (status = 200, description = "Every machine's health", body = FleetHealth),
        (status = 400, description = "A bad query", body = Problem, content_type = "application/problem+json")))]
pub async fn get_fleet_health(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<HealthQuery>,
) -> Result<Json<FleetHealth>, ApiError> {
    let trend = trend_length(&query, 10)?;
    let machines = off_runtime(move || {
        state
            .machines
            .machines()?
            .iter()
            .map(|m| machine_health(&state, m, trend))
            .collect::<Result<Vec<_>, _>>()
    })
    .await?;
    Ok(Json(FleetHealth { machines }))
}
