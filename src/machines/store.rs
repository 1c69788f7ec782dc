//! Machines and their measurements in the same store as the jobs: [`MachineStore`], with its
//! SQLite implementation on [`SqliteStore`].

use rusqlite::{Connection, OptionalExtension, Transaction, TransactionBehavior, params};
use serde::{Deserialize, Serialize};

use super::measurement::{ReferenceMark, StoredMeasurement};
use super::{Machine, MachineSpec};
use crate::diagnosis::{DiagnosisReport, Reading};
use crate::jobs::{SqliteStore, StoreError, waveform_bytes, waveform_samples};

/// The tables of machines and measurements (schema version 2).
pub const MACHINE_SCHEMA: &str = "
CREATE TABLE machines (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    spec TEXT NOT NULL,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL
);
CREATE TABLE measurements (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    machine_id TEXT NOT NULL,
    sensor TEXT NOT NULL,
    taken_at REAL NOT NULL,
    created_at REAL NOT NULL,
    sample_rate_hz REAL NOT NULL,
    n1_rpm REAL,
    n2_rpm REAL,
    sample_count INTEGER NOT NULL,
    samples BLOB,
    report TEXT NOT NULL,
    reading TEXT NOT NULL,
    probability REAL,
    contact_fraction REAL,
    reference TEXT,
    references_used TEXT NOT NULL
);
CREATE INDEX measurements_by_time ON measurements (machine_id, taken_at);
CREATE INDEX measurements_by_sensor ON measurements (machine_id, sensor, taken_at);
";

/// Schema version 4: a version on each machine, for writes that check it, and the
/// measurements rebuilt with a foreign key to their machine (deleting a machine deletes its
/// measurements). SQLite cannot add a constraint to a table, so the table is copied; rows
/// whose machine is gone, which no request could reach, are not.
pub const MACHINE_INTEGRITY_SCHEMA: &str = "
ALTER TABLE machines ADD COLUMN version INTEGER NOT NULL DEFAULT 1;
CREATE TABLE measurements_keyed (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    machine_id TEXT NOT NULL REFERENCES machines (id) ON DELETE CASCADE,
    sensor TEXT NOT NULL,
    taken_at REAL NOT NULL,
    created_at REAL NOT NULL,
    sample_rate_hz REAL NOT NULL,
    n1_rpm REAL,
    n2_rpm REAL,
    sample_count INTEGER NOT NULL,
    samples BLOB,
    report TEXT NOT NULL,
    reading TEXT NOT NULL,
    probability REAL,
    contact_fraction REAL,
    reference TEXT,
    references_used TEXT NOT NULL
);
INSERT INTO measurements_keyed (seq, id, machine_id, sensor, taken_at, created_at,
    sample_rate_hz, n1_rpm, n2_rpm, sample_count, samples, report, reading, probability,
    contact_fraction, reference, references_used)
SELECT seq, id, machine_id, sensor, taken_at, created_at, sample_rate_hz, n1_rpm, n2_rpm,
    sample_count, samples, report, reading, probability, contact_fraction, reference,
    references_used
FROM measurements WHERE machine_id IN (SELECT id FROM machines);
DROP TABLE measurements;
ALTER TABLE measurements_keyed RENAME TO measurements;
CREATE INDEX measurements_by_time ON measurements (machine_id, taken_at);
CREATE INDEX measurements_by_sensor ON measurements (machine_id, sensor, taken_at);
";

/// A page of a machine's measurements: taken in `[since, until)`, newest first, at most
/// `limit`. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementQuery {
    pub since: Option<f64>,
    pub until: Option<f64>,
    pub limit: u64,
}

/// A measurement in a list: what it read, without its samples or report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MeasurementSummary {
    pub id: String,
    pub sensor: String,
    /// When it was taken, s since the Unix epoch.
    pub taken_at: f64,
    /// `rub`, `marginal` or `healthy`.
    pub reading: Reading,
    /// The model-based probability that the machine is rubbing, 0 to 1.
    pub probability: Option<f64>,
    /// The estimated fraction of time in contact, 0 to 1 (0 when it reads healthy).
    pub contact_fraction: Option<f64>,
    /// Whether it is one of the machine's healthy references.
    pub reference: bool,
    /// Model basis: the verdict's score as a standard score, standard deviations of the
    /// family's healthy scores above their mean (what the sequential test reads).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standard_score: Option<f64>,
    /// Model basis: the speeds its population was simulated at (LP, HP), rpm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population_speeds_rpm: Option<[f64; 2]>,
}

impl MeasurementSummary {
    /// The measurement as a look of the sequential test: none for a reference, a verdict
    /// that is not model-based, or one that reads unlike the model (evidence of neither).
    pub fn look(&self) -> Option<crate::assessment::Look> {
        if self.reference || self.reading == Reading::UnlikeModel {
            return None;
        }
        Some(crate::assessment::Look {
            standard_score: self.standard_score?,
            speeds_rpm: self.population_speeds_rpm?,
        })
    }
}

/// Measurements a sensor's evidence over time looks back through for the latest operating
/// point's window.
pub const EVIDENCE_LOOKBACK: u64 = 50;

/// A sensor's evidence over time: the sequential test ([`crate::assessment::SequentialTest`])
/// over its latest measurements at the latest's operating point; none before the first
/// model-based measurement.
pub fn sensor_evidence(
    store: &dyn MachineStore,
    machine_id: &str,
    sensor: &str,
) -> Result<Option<crate::assessment::SequentialReading>, StoreError> {
    let looks: Vec<_> = store
        .trend(machine_id, sensor, EVIDENCE_LOOKBACK)?
        .iter()
        .filter_map(MeasurementSummary::look)
        .collect();
    Ok(crate::assessment::SequentialTest::shared().judge(&looks))
}

/// The standard score and population speeds from the report's figures as the stores read
/// them: the indicator, the rub and healthy thresholds, and the LP and HP speeds.
pub(crate) fn model_figures(figures: [Option<f64>; 5]) -> (Option<f64>, Option<[f64; 2]>) {
    let [indicator, rub, healthy, lp, hp] = figures;
    let score = indicator
        .zip(rub.zip(healthy))
        .and_then(|(i, (r, h))| crate::diagnosis::standard_score(i, r, h));
    (score, lp.zip(hp).map(|(lp, hp)| [lp, hp]))
}

/// One point of a sensor's health trend.
pub type TrendPoint = MeasurementSummary;

/// What a write conditional on a machine's version found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// Written: an update moved the machine to the next version; a delete removed it.
    Done,
    /// There is no such machine.
    Missing,
    /// The machine is no longer at the version the write named: nothing was written.
    Stale,
}

/// Persistence of machines and their measurements.
///
/// Every rule that concurrent requests could break is kept inside the store's write: the
/// version a change was read at, the number of machines, and that a measurement's machine
/// exists (a foreign key, with `ON DELETE CASCADE`).
pub trait MachineStore: Send + Sync {
    /// Adds a machine (at version 1) unless `max_machines` are stored already: false, and
    /// nothing written, then; the count and the insert are one transaction.
    /// [`StoreError::Conflict`] when its name is taken.
    fn create_machine(&self, machine: &Machine, max_machines: u64) -> Result<bool, StoreError>;
    /// Replaces a machine's spec and `updated_at` if it is still at `machine.version`, the
    /// version it was read at, which then goes one up; [`Written::Stale`] and nothing written
    /// if another write came first. [`StoreError::Conflict`] when its new name is taken.
    fn update_machine(&self, machine: &Machine) -> Result<Written, StoreError>;
    fn machine(&self, id: &str) -> Result<Option<Machine>, StoreError>;
    /// Every machine, by name.
    fn machines(&self) -> Result<Vec<Machine>, StoreError>;
    /// Removes a machine and all its measurements, if it is at `version` when one is given.
    fn delete_machine(&self, id: &str, version: Option<u64>) -> Result<Written, StoreError>;
    /// Adds a new measurement if its machine exists, checked in the same write: false, and
    /// nothing written, when the machine is gone.
    fn add_measurement(&self, measurement: &StoredMeasurement) -> Result<bool, StoreError>;
    /// Replaces a stored measurement's report and the references it was judged with (nothing
    /// else of it); false when it is gone.
    fn update_report(&self, measurement: &StoredMeasurement) -> Result<bool, StoreError>;
    /// Sets or clears a stored measurement's reference mark (nothing else of it); false when
    /// it is gone.
    fn set_reference(
        &self,
        machine_id: &str,
        id: &str,
        mark: Option<&ReferenceMark>,
    ) -> Result<bool, StoreError>;
    fn measurement(
        &self,
        machine_id: &str,
        id: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError>;
    /// A page of a machine's measurements, newest first.
    fn measurements(
        &self,
        machine_id: &str,
        query: &MeasurementQuery,
    ) -> Result<Vec<MeasurementSummary>, StoreError>;
    /// The marked references of one sensor, with their samples.
    fn references(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Vec<StoredMeasurement>, StoreError>;
    /// The newest `limit` measurements of one sensor, oldest first.
    fn trend(
        &self,
        machine_id: &str,
        sensor: &str,
        limit: u64,
    ) -> Result<Vec<TrendPoint>, StoreError>;
    /// The newest measurement of one sensor, without its samples.
    fn latest(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError>;
    /// The newest measurement of every machine's every sensor, without samples, in one query
    /// (what `/metrics` exports).
    fn latest_everywhere(&self) -> Result<Vec<StoredMeasurement>, StoreError>;
    /// Drops the samples of measurements stored before `stored_before` (references keep
    /// theirs); returns how many.
    fn expire_samples(&self, stored_before: f64) -> Result<u64, StoreError>;
}

pub(super) fn corrupt(error: impl std::fmt::Display) -> StoreError {
    StoreError::Corrupt(error.to_string())
}

/// A unique-name violation as [`StoreError::Conflict`].
fn name_conflict(error: rusqlite::Error, name: &str) -> StoreError {
    match &error {
        rusqlite::Error::SqliteFailure(e, _)
            if e.code == rusqlite::ErrorCode::ConstraintViolation =>
        {
            StoreError::Conflict(format!("a machine named {name:?} exists"))
        }
        _ => StoreError::Database(error),
    }
}

fn row_to_machine(row: &rusqlite::Row<'_>) -> rusqlite::Result<(Machine, String)> {
    Ok((
        Machine {
            id: row.get(0)?,
            spec: MachineSpec {
                name: String::new(),
                preset: None,
                system: None,
                sensors: Vec::new(),
                tags: Default::default(),
                operating_range: Default::default(),
            },
            created_at: row.get(2)?,
            updated_at: row.get(3)?,
            version: version_from(row.get(4)?),
        },
        row.get(1)?,
    ))
}

/// The columns [`row_to_machine`] reads.
const MACHINE_COLUMNS: &str = "id, spec, created_at, updated_at, version";

/// A version as the database's signed integer, and back.
pub(super) fn version_column(version: u64) -> i64 {
    i64::try_from(version).unwrap_or(i64::MAX)
}

pub(super) fn version_from(column: i64) -> u64 {
    u64::try_from(column).unwrap_or(0)
}

/// Writes that check a machine's version found nothing: whether the machine is missing, or
/// at another version.
fn missing_or_stale(c: &Connection, id: &str) -> Result<Written, StoreError> {
    let exists = c
        .query_row("SELECT 1 FROM machines WHERE id = ?1", [id], |_| Ok(()))
        .optional()?
        .is_some();
    Ok(if exists {
        Written::Stale
    } else {
        Written::Missing
    })
}

fn complete_machine((mut machine, spec): (Machine, String)) -> Result<Machine, StoreError> {
    machine.spec = serde_json::from_str(&spec).map_err(corrupt)?;
    Ok(machine)
}

const MEASUREMENT_COLUMNS: &str = "id, machine_id, sensor, taken_at, created_at, sample_rate_hz, \
    n1_rpm, n2_rpm, sample_count, samples, report, reference, references_used";

/// A stored measurement from a row of [`MEASUREMENT_COLUMNS`] (the samples column may be
/// selected as NULL).
fn row_to_measurement(row: &rusqlite::Row<'_>) -> rusqlite::Result<RawMeasurement> {
    Ok(RawMeasurement {
        id: row.get(0)?,
        machine_id: row.get(1)?,
        sensor: row.get(2)?,
        taken_at: row.get(3)?,
        created_at: row.get(4)?,
        sample_rate_hz: row.get(5)?,
        n1_rpm: row.get(6)?,
        n2_rpm: row.get(7)?,
        sample_count: row.get(8)?,
        samples: row.get(9)?,
        report: row.get(10)?,
        reference: row.get(11)?,
        references_used: row.get(12)?,
    })
}

/// A measurement's row as read, its JSON and blobs not yet decoded.
struct RawMeasurement {
    id: String,
    machine_id: String,
    sensor: String,
    taken_at: f64,
    created_at: f64,
    sample_rate_hz: f64,
    n1_rpm: Option<f64>,
    n2_rpm: Option<f64>,
    sample_count: i64,
    samples: Option<Vec<u8>>,
    report: String,
    reference: Option<String>,
    references_used: String,
}

impl RawMeasurement {
    fn decode(self) -> Result<StoredMeasurement, StoreError> {
        let report: DiagnosisReport = serde_json::from_str(&self.report).map_err(corrupt)?;
        let reference: Option<ReferenceMark> = self
            .reference
            .map(|r| serde_json::from_str(&r).map_err(corrupt))
            .transpose()?;
        Ok(StoredMeasurement {
            id: self.id,
            machine_id: self.machine_id,
            sensor: self.sensor,
            taken_at: self.taken_at,
            created_at: self.created_at,
            sample_rate_hz: self.sample_rate_hz,
            n1_rpm: self.n1_rpm,
            n2_rpm: self.n2_rpm,
            sample_count: usize::try_from(self.sample_count).unwrap_or(0),
            samples: self.samples.map(|b| waveform_samples(&b)).transpose()?,
            report,
            reference,
            references_used: serde_json::from_str(&self.references_used).map_err(corrupt)?,
        })
    }
}

/// The probability and contact fraction a report's verdict gives.
pub fn verdict_figures(report: &DiagnosisReport) -> (Option<f64>, Option<f64>) {
    let verdict = &report.verdict;
    let contact = match (&verdict.estimate, verdict.reading) {
        (Some(estimate), _) => Some(estimate.contact_fraction.value),
        (None, Reading::Healthy) => Some(0.0),
        (None, _) => None,
    };
    (verdict.probability, contact)
}

pub(crate) fn reading_text(reading: Reading) -> &'static str {
    reading.as_str()
}

/// A stored reading back; anything else reads healthy, as [`reading_text`] never writes it.
pub(crate) fn reading_from_text(text: &str) -> Reading {
    match text {
        "rub" => Reading::Rub,
        "marginal" => Reading::Marginal,
        "unlike_model" => Reading::UnlikeModel,
        _ => Reading::Healthy,
    }
}

fn row_to_summary(row: &rusqlite::Row<'_>) -> rusqlite::Result<MeasurementSummary> {
    let reading: String = row.get(3)?;
    let figures = [
        row.get(7)?,
        row.get(8)?,
        row.get(9)?,
        row.get(10)?,
        row.get(11)?,
    ];
    let (standard_score, population_speeds_rpm) = model_figures(figures);
    Ok(MeasurementSummary {
        id: row.get(0)?,
        sensor: row.get(1)?,
        taken_at: row.get(2)?,
        reading: reading_from_text(&reading),
        probability: row.get(4)?,
        contact_fraction: row.get(5)?,
        reference: row.get::<_, Option<String>>(6)?.is_some(),
        standard_score,
        population_speeds_rpm,
    })
}

const SUMMARY_COLUMNS: &str =
    "id, sensor, taken_at, reading, probability, contact_fraction, reference,
     json_extract(report, '$.verdict.indicator'),
     json_extract(report, '$.verdict.population.rub_threshold'),
     json_extract(report, '$.verdict.population.healthy_threshold'),
     json_extract(report, '$.verdict.population.speeds_rpm[0]'),
     json_extract(report, '$.verdict.population.speeds_rpm[1]')";

fn measurements_where(
    c: &Connection,
    condition: &str,
    arguments: &[&dyn rusqlite::ToSql],
    with_samples: bool,
) -> Result<Vec<StoredMeasurement>, StoreError> {
    let columns = if with_samples {
        MEASUREMENT_COLUMNS.to_owned()
    } else {
        MEASUREMENT_COLUMNS.replace("samples,", "NULL,")
    };
    let mut statement = c.prepare(&format!(
        "SELECT {columns} FROM measurements WHERE {condition}"
    ))?;
    statement
        .query_map(arguments, row_to_measurement)?
        .map(|row| {
            row.map_err(StoreError::from)
                .and_then(RawMeasurement::decode)
        })
        .collect()
}

impl MachineStore for SqliteStore {
    fn create_machine(&self, machine: &Machine, max_machines: u64) -> Result<bool, StoreError> {
        let spec = serde_json::to_string(&machine.spec).expect("a machine serialises");
        self.with(|c| {
            // BEGIN IMMEDIATE: the write lock before the count, so that no other connection
            // to the file inserts between the count and the insert.
            let transaction = Transaction::new_unchecked(c, TransactionBehavior::Immediate)?;
            let count: i64 =
                transaction.query_row("SELECT count(*) FROM machines", [], |r| r.get(0))?;
            if u64::try_from(count).unwrap_or(0) >= max_machines {
                return Ok(false);
            }
            transaction
                .execute(
                    "INSERT INTO machines (id, name, spec, created_at, updated_at, version)
                     VALUES (?1, ?2, ?3, ?4, ?5, 1)",
                    params![
                        machine.id,
                        machine.spec.name,
                        spec,
                        machine.created_at,
                        machine.updated_at
                    ],
                )
                .map_err(|e| name_conflict(e, &machine.spec.name))?;
            transaction.commit()?;
            Ok(true)
        })
    }

    fn update_machine(&self, machine: &Machine) -> Result<Written, StoreError> {
        let spec = serde_json::to_string(&machine.spec).expect("a machine serialises");
        self.with(|c| {
            let changed = c
                .execute(
                    "UPDATE machines SET name = ?2, spec = ?3, updated_at = ?4, version = version + 1
                     WHERE id = ?1 AND version = ?5",
                    params![
                        machine.id,
                        machine.spec.name,
                        spec,
                        machine.updated_at,
                        version_column(machine.version)
                    ],
                )
                .map_err(|e| name_conflict(e, &machine.spec.name))?;
            if changed > 0 {
                Ok(Written::Done)
            } else {
                missing_or_stale(c, &machine.id)
            }
        })
    }

    fn machine(&self, id: &str) -> Result<Option<Machine>, StoreError> {
        self.with(|c| {
            c.query_row(
                &format!("SELECT {MACHINE_COLUMNS} FROM machines WHERE id = ?1"),
                [id],
                row_to_machine,
            )
            .optional()?
            .map(complete_machine)
            .transpose()
        })
    }

    fn machines(&self) -> Result<Vec<Machine>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare(&format!(
                "SELECT {MACHINE_COLUMNS} FROM machines ORDER BY name"
            ))?;
            statement
                .query_map([], row_to_machine)?
                .map(|row| row.map_err(StoreError::from).and_then(complete_machine))
                .collect()
        })
    }

    fn delete_machine(&self, id: &str, version: Option<u64>) -> Result<Written, StoreError> {
        self.with(|c| {
            // Its measurements go with it (ON DELETE CASCADE).
            let removed = c.execute(
                "DELETE FROM machines WHERE id = ?1 AND (?2 IS NULL OR version = ?2)",
                params![id, version.map(version_column)],
            )? > 0;
            if !removed {
                return missing_or_stale(c, id);
            }
            c.execute_batch("PRAGMA incremental_vacuum")?;
            Ok(Written::Done)
        })
    }

    fn add_measurement(&self, m: &StoredMeasurement) -> Result<bool, StoreError> {
        let report = serde_json::to_string(&m.report).expect("a report serialises");
        let reference = m
            .reference
            .as_ref()
            .map(|r| serde_json::to_string(r).expect("a mark serialises"));
        let used = serde_json::to_string(&m.references_used).expect("ids serialise");
        let (probability, contact) = verdict_figures(&m.report);
        self.with(|c| {
            // One statement, so one write: stored only if the machine is there as it runs
            // (and the foreign key would refuse it otherwise).
            let stored = c.execute(
                "INSERT INTO measurements (id, machine_id, sensor, taken_at, created_at, sample_rate_hz,
                     n1_rpm, n2_rpm, sample_count, samples, report, reading, probability,
                     contact_fraction, reference, references_used)
                 SELECT ?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16
                 WHERE EXISTS (SELECT 1 FROM machines WHERE id = ?2)",
                params![
                    m.id,
                    m.machine_id,
                    m.sensor,
                    m.taken_at,
                    m.created_at,
                    m.sample_rate_hz,
                    m.n1_rpm,
                    m.n2_rpm,
                    i64::try_from(m.sample_count).unwrap_or(i64::MAX),
                    m.samples.as_deref().map(waveform_bytes),
                    report,
                    reading_text(m.report.verdict.reading),
                    probability,
                    contact,
                    reference,
                    used,
                ],
            )?;
            Ok(stored > 0)
        })
    }

    fn update_report(&self, m: &StoredMeasurement) -> Result<bool, StoreError> {
        let report = serde_json::to_string(&m.report).expect("a report serialises");
        let used = serde_json::to_string(&m.references_used).expect("ids serialise");
        let (probability, contact) = verdict_figures(&m.report);
        self.with(|c| {
            let changed = c.execute(
                "UPDATE measurements SET report = ?3, reading = ?4, probability = ?5,
                     contact_fraction = ?6, references_used = ?7
                 WHERE machine_id = ?1 AND id = ?2",
                params![
                    m.machine_id,
                    m.id,
                    report,
                    reading_text(m.report.verdict.reading),
                    probability,
                    contact,
                    used
                ],
            )?;
            Ok(changed > 0)
        })
    }

    fn set_reference(
        &self,
        machine_id: &str,
        id: &str,
        mark: Option<&ReferenceMark>,
    ) -> Result<bool, StoreError> {
        let mark = mark.map(|r| serde_json::to_string(r).expect("a mark serialises"));
        self.with(|c| {
            let changed = c.execute(
                "UPDATE measurements SET reference = ?3 WHERE machine_id = ?1 AND id = ?2",
                params![machine_id, id, mark],
            )?;
            Ok(changed > 0)
        })
    }

    fn measurement(
        &self,
        machine_id: &str,
        id: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        self.with(|c| {
            let found =
                measurements_where(c, "machine_id = ?1 AND id = ?2", &[&machine_id, &id], true)?;
            Ok(found.into_iter().next())
        })
    }

    fn measurements(
        &self,
        machine_id: &str,
        query: &MeasurementQuery,
    ) -> Result<Vec<MeasurementSummary>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare(&format!(
                "SELECT {SUMMARY_COLUMNS} FROM measurements
                 WHERE machine_id = ?1 AND taken_at >= ?2 AND taken_at < ?3
                 ORDER BY taken_at DESC, seq DESC LIMIT ?4"
            ))?;
            let rows = statement.query_map(
                params![
                    machine_id,
                    query.since.unwrap_or(f64::NEG_INFINITY),
                    query.until.unwrap_or(f64::INFINITY),
                    i64::try_from(query.limit).unwrap_or(i64::MAX)
                ],
                row_to_summary,
            )?;
            Ok(rows.collect::<Result<_, _>>()?)
        })
    }

    fn references(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Vec<StoredMeasurement>, StoreError> {
        self.with(|c| {
            measurements_where(
                c,
                "machine_id = ?1 AND sensor = ?2 AND reference IS NOT NULL ORDER BY taken_at",
                &[&machine_id, &sensor],
                true,
            )
        })
    }

    fn trend(
        &self,
        machine_id: &str,
        sensor: &str,
        limit: u64,
    ) -> Result<Vec<TrendPoint>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare(&format!(
                "SELECT {SUMMARY_COLUMNS} FROM measurements WHERE machine_id = ?1 AND sensor = ?2
                 ORDER BY taken_at DESC, seq DESC LIMIT ?3"
            ))?;
            let rows = statement.query_map(
                params![machine_id, sensor, i64::try_from(limit).unwrap_or(i64::MAX)],
                row_to_summary,
            )?;
            let mut points: Vec<TrendPoint> = rows.collect::<Result<_, _>>()?;
            points.reverse();
            Ok(points)
        })
    }

    fn latest(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        self.with(|c| {
            let found = measurements_where(
                c,
                "machine_id = ?1 AND sensor = ?2 ORDER BY taken_at DESC, seq DESC LIMIT 1",
                &[&machine_id, &sensor],
                false,
            )?;
            Ok(found.into_iter().next())
        })
    }

    fn latest_everywhere(&self) -> Result<Vec<StoredMeasurement>, StoreError> {
        self.with(|c| {
            measurements_where(
                c,
                "seq IN (SELECT seq FROM (SELECT seq, ROW_NUMBER() OVER (
                     PARTITION BY machine_id, sensor ORDER BY taken_at DESC, seq DESC) AS rank
                     FROM measurements) WHERE rank = 1)",
                &[],
                false,
            )
        })
    }

    fn expire_samples(&self, stored_before: f64) -> Result<u64, StoreError> {
        self.with(|c| {
            let dropped = c.execute(
                "UPDATE measurements SET samples = NULL
                 WHERE created_at < ?1 AND reference IS NULL AND samples IS NOT NULL",
                [stored_before],
            )?;
            if dropped > 0 {
                c.execute_batch("PRAGMA incremental_vacuum")?;
            }
            Ok(dropped as u64)
        })
    }
}
