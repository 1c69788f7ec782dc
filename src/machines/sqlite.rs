//! [`MachineStore`] on the embedded [`SqliteStore`]: machines and measurements, specs and
//! reports as JSON text, samples as little-endian f64 blobs.

use rusqlite::{Connection, OptionalExtension, Transaction, TransactionBehavior, params};

use super::measurement::{ReferenceMark, StoredMeasurement};
use super::store::{
    Added, MachineStore, MeasurementQuery, MeasurementSummary, TrendPoint, Written, model_figures,
    reading_from_text, reading_text, verdict_figures, version_column, version_from,
};
use super::{Machine, MachineSpec};
use crate::diagnosis::DiagnosisReport;
use crate::store::{SqliteStore, StoreError, corrupt, waveform_bytes, waveform_samples};

/// A unique-name violation as [`StoreError::Conflict`].
fn name_conflict(error: rusqlite::Error, name: &str) -> StoreError {
    match &error {
        rusqlite::Error::SqliteFailure(e, _)
            if e.code == rusqlite::ErrorCode::ConstraintViolation =>
        {
            StoreError::Conflict(format!("a machine named {name:?} exists"))
        }
        _ => StoreError::from(error),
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
    let row = format!("machine {}", machine.id);
    machine.spec = serde_json::from_str(&spec).map_err(|e| corrupt(&row, e))?;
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
        let row = format!("measurement {} of machine {}", self.id, self.machine_id);
        let corrupt = |e| corrupt(&row, e);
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

/// The newest measurement of a sensor that meets `also` (SQL, `AND …`, or empty), without
/// its samples.
fn newest(
    c: &Connection,
    machine_id: &str,
    sensor: &str,
    also: &str,
) -> Result<Option<StoredMeasurement>, StoreError> {
    let condition =
        format!("machine_id = ?1 AND sensor = ?2 {also} ORDER BY taken_at DESC, seq DESC LIMIT 1");
    let found = measurements_where(c, &condition, &[&machine_id, &sensor], false)?;
    Ok(found.into_iter().next())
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

    fn add_measurement(
        &self,
        m: &StoredMeasurement,
        max_per_machine: u64,
    ) -> Result<Added, StoreError> {
        let report = serde_json::to_string(&m.report).expect("a report serialises");
        let reference = m
            .reference
            .as_ref()
            .map(|r| serde_json::to_string(r).expect("a mark serialises"));
        let used = serde_json::to_string(&m.references_used).expect("ids serialise");
        let (probability, contact) = verdict_figures(&m.report);
        self.with(|c| {
            // BEGIN IMMEDIATE: the write lock before the checks, so that no other connection
            // deletes the machine or adds to its count between them and the insert (and the
            // foreign key would refuse a measurement without its machine anyway).
            let transaction = Transaction::new_unchecked(c, TransactionBehavior::Immediate)?;
            let held: Option<i64> = transaction
                .query_row(
                    "SELECT (SELECT count(*) FROM measurements WHERE machine_id = ?1)
                     FROM machines WHERE id = ?1",
                    [&m.machine_id],
                    |r| r.get(0),
                )
                .optional()?;
            match held {
                None => return Ok(Added::MachineGone),
                Some(n) if n.unsigned_abs() >= max_per_machine => return Ok(Added::Full),
                Some(_) => {}
            }
            transaction.execute(
                "INSERT INTO measurements (id, machine_id, sensor, taken_at, created_at, sample_rate_hz,
                     n1_rpm, n2_rpm, sample_count, samples, report, reading, probability,
                     contact_fraction, reference, references_used)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)",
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
            transaction.commit()?;
            Ok(Added::Stored)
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
        self.with(|c| newest(c, machine_id, sensor, ""))
    }

    fn latest_runup(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        self.with(|c| {
            newest(
                c,
                machine_id,
                sensor,
                "AND json_type(report, '$.runup') = 'object'",
            )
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
