//! Machines and their measurements in PostgreSQL: [`MachineStore`] on [`PgStore`], the same
//! queries as SQLite's with jsonb for specs and reports.

use postgres::Row;
use postgres::error::SqlState;
use postgres::types::ToSql;

use super::Machine;
use super::measurement::{ReferenceMark, StoredMeasurement};
use super::store::{
    Added, MachineStore, MeasurementQuery, MeasurementSummary, TrendPoint, Written, model_figures,
    reading_from_text, reading_text, verdict_figures, version_column, version_from,
};
use crate::store::{PgStore, StoreError, bigint, corrupt, waveform_bytes, waveform_samples};

fn json<T: serde::Serialize>(value: &T) -> serde_json::Value {
    serde_json::to_value(value).expect("stored values serialise")
}

/// A unique-name violation as [`StoreError::Conflict`].
fn name_conflict(error: postgres::Error, name: &str) -> StoreError {
    if error.code() == Some(&SqlState::UNIQUE_VIOLATION) {
        StoreError::Conflict(format!("a machine named {name:?} exists"))
    } else {
        StoreError::from(error)
    }
}

fn row_to_machine(row: &Row) -> Result<Machine, StoreError> {
    let id: String = row.try_get(0)?;
    let spec =
        serde_json::from_value(row.try_get(1)?).map_err(|e| corrupt(format!("machine {id}"), e))?;
    Ok(Machine {
        id,
        spec,
        created_at: row.try_get(2)?,
        updated_at: row.try_get(3)?,
        version: version_from(row.try_get(4)?),
    })
}

/// The columns [`row_to_machine`] reads.
const MACHINE_COLUMNS: &str = "id, spec, created_at, updated_at, version";

const MEASUREMENT_COLUMNS: &str = "id, machine_id, sensor, taken_at, created_at, sample_rate_hz, \
    n1_rpm, n2_rpm, sample_count, samples, report, reference, references_used";

fn row_to_measurement(row: &Row) -> Result<StoredMeasurement, StoreError> {
    let samples: Option<Vec<u8>> = row.try_get(9)?;
    let reference: Option<serde_json::Value> = row.try_get(11)?;
    let (id, machine_id): (String, String) = (row.try_get(0)?, row.try_get(1)?);
    let named = format!("measurement {id} of machine {machine_id}");
    let corrupt = |e| corrupt(&named, e);
    Ok(StoredMeasurement {
        id,
        machine_id,
        sensor: row.try_get(2)?,
        taken_at: row.try_get(3)?,
        created_at: row.try_get(4)?,
        sample_rate_hz: row.try_get(5)?,
        n1_rpm: row.try_get(6)?,
        n2_rpm: row.try_get(7)?,
        sample_count: usize::try_from(row.try_get::<_, i64>(8)?).unwrap_or(0),
        samples: samples.map(|b| waveform_samples(&b)).transpose()?,
        report: serde_json::from_value(row.try_get(10)?).map_err(corrupt)?,
        reference: reference
            .map(|r| serde_json::from_value(r).map_err(corrupt))
            .transpose()?,
        references_used: serde_json::from_value(row.try_get(12)?).map_err(corrupt)?,
    })
}

const SUMMARY_COLUMNS: &str =
    "id, sensor, taken_at, reading, probability, contact_fraction, reference IS NOT NULL,
     (report #>> '{verdict,indicator}')::float8,
     (report #>> '{verdict,population,rub_threshold}')::float8,
     (report #>> '{verdict,population,healthy_threshold}')::float8,
     (report #>> '{verdict,population,speeds_rpm,0}')::float8,
     (report #>> '{verdict,population,speeds_rpm,1}')::float8";

fn row_to_summary(row: &Row) -> Result<MeasurementSummary, StoreError> {
    let figures = [
        row.try_get(7)?,
        row.try_get(8)?,
        row.try_get(9)?,
        row.try_get(10)?,
        row.try_get(11)?,
    ];
    let (standard_score, population_speeds_rpm) = model_figures(figures);
    Ok(MeasurementSummary {
        id: row.try_get(0)?,
        sensor: row.try_get(1)?,
        taken_at: row.try_get(2)?,
        reading: reading_from_text(row.try_get(3)?),
        probability: row.try_get(4)?,
        contact_fraction: row.try_get(5)?,
        reference: row.try_get(6)?,
        standard_score,
        population_speeds_rpm,
    })
}

impl PgStore {
    /// Measurements matching `condition` (their samples only `with_samples`).
    fn measurements_where(
        &self,
        condition: &str,
        arguments: &[&(dyn ToSql + Sync)],
        with_samples: bool,
    ) -> Result<Vec<StoredMeasurement>, StoreError> {
        let columns = if with_samples {
            MEASUREMENT_COLUMNS.to_owned()
        } else {
            MEASUREMENT_COLUMNS.replace("samples,", "NULL::bytea,")
        };
        let rows = self.connection()?.query(
            &format!("SELECT {columns} FROM measurements WHERE {condition}"),
            arguments,
        )?;
        rows.iter().map(row_to_measurement).collect()
    }

    /// The newest measurement of a sensor that meets `also` (SQL, `AND …`, or empty), without
    /// its samples.
    fn newest(
        &self,
        machine_id: &str,
        sensor: &str,
        also: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        let condition = format!(
            "machine_id = $1 AND sensor = $2 {also} ORDER BY taken_at DESC, seq DESC LIMIT 1"
        );
        let found = self.measurements_where(&condition, &[&machine_id, &sensor], false)?;
        Ok(found.into_iter().next())
    }

    fn summaries(
        &self,
        query: &str,
        arguments: &[&(dyn ToSql + Sync)],
    ) -> Result<Vec<MeasurementSummary>, StoreError> {
        let rows = self.connection()?.query(query, arguments)?;
        rows.iter().map(row_to_summary).collect()
    }
}

impl PgStore {
    /// Writes that check a machine's version found nothing: whether the machine is missing,
    /// or at another version.
    fn missing_or_stale(&self, id: &str) -> Result<Written, StoreError> {
        let exists = self
            .connection()?
            .query_opt("SELECT 1 FROM machines WHERE id = $1", &[&id])?
            .is_some();
        Ok(if exists {
            Written::Stale
        } else {
            Written::Missing
        })
    }
}

impl MachineStore for PgStore {
    fn create_machine(&self, machine: &Machine, max_machines: u64) -> Result<bool, StoreError> {
        let mut connection = self.connection()?;
        let mut transaction = connection.transaction()?;
        // Creates wait on each other here, so that each counts the ones before it; reads, and
        // the key-share locks of measurements' inserts, are not held up.
        transaction.batch_execute("LOCK TABLE machines IN SHARE ROW EXCLUSIVE MODE")?;
        let count: i64 = transaction
            .query_one("SELECT count(*) FROM machines", &[])?
            .get(0);
        if u64::try_from(count).unwrap_or(0) >= max_machines {
            return Ok(false);
        }
        transaction
            .execute(
                "INSERT INTO machines (id, name, spec, created_at, updated_at, version)
                 VALUES ($1, $2, $3, $4, $5, 1)",
                &[
                    &machine.id,
                    &machine.spec.name,
                    &json(&machine.spec),
                    &machine.created_at,
                    &machine.updated_at,
                ],
            )
            .map_err(|e| name_conflict(e, &machine.spec.name))?;
        transaction.commit()?;
        Ok(true)
    }

    fn update_machine(&self, machine: &Machine) -> Result<Written, StoreError> {
        // A concurrent update of the row makes this one wait, then look at the row as that
        // one left it: its version no longer matches and nothing is written.
        let changed = self
            .connection()?
            .execute(
                "UPDATE machines SET name = $2, spec = $3, updated_at = $4, version = version + 1
                 WHERE id = $1 AND version = $5",
                &[
                    &machine.id,
                    &machine.spec.name,
                    &json(&machine.spec),
                    &machine.updated_at,
                    &version_column(machine.version),
                ],
            )
            .map_err(|e| name_conflict(e, &machine.spec.name))?;
        if changed > 0 {
            Ok(Written::Done)
        } else {
            self.missing_or_stale(&machine.id)
        }
    }

    fn machine(&self, id: &str) -> Result<Option<Machine>, StoreError> {
        self.connection()?
            .query_opt(
                &format!("SELECT {MACHINE_COLUMNS} FROM machines WHERE id = $1"),
                &[&id],
            )?
            .map(|row| row_to_machine(&row))
            .transpose()
    }

    fn machines(&self) -> Result<Vec<Machine>, StoreError> {
        // Byte order, as SQLite sorts, whatever the database's collation.
        let rows = self.connection()?.query(
            &format!("SELECT {MACHINE_COLUMNS} FROM machines ORDER BY name COLLATE \"C\""),
            &[],
        )?;
        rows.iter().map(row_to_machine).collect()
    }

    fn delete_machine(&self, id: &str, version: Option<u64>) -> Result<Written, StoreError> {
        // Its measurements go with it (ON DELETE CASCADE).
        let version = version.map(version_column);
        let removed = self.connection()?.execute(
            "DELETE FROM machines WHERE id = $1 AND ($2::bigint IS NULL OR version = $2)",
            &[&id, &version],
        )? > 0;
        if removed {
            Ok(Written::Done)
        } else {
            self.missing_or_stale(id)
        }
    }

    fn add_measurement(
        &self,
        m: &StoredMeasurement,
        max_per_machine: u64,
    ) -> Result<Added, StoreError> {
        let (probability, contact) = verdict_figures(&m.report);
        let samples = m.samples.as_deref().map(waveform_bytes);
        let count = i64::try_from(m.sample_count).unwrap_or(i64::MAX);
        let reading = reading_text(m.report.verdict.reading);
        let reference = m.reference.as_ref().map(json);
        let mut connection = self.connection()?;
        let mut transaction = connection.transaction()?;
        // The machine's row, locked against a delete and against the other inserts of its
        // measurements (FOR NO KEY UPDATE): a delete waits for this insert and then takes the
        // measurement with it, or came first and the machine is not found; the inserts count
        // one after the other.
        let machine = transaction.query_opt(
            "SELECT 1 FROM machines WHERE id = $1 FOR NO KEY UPDATE",
            &[&m.machine_id],
        )?;
        if machine.is_none() {
            return Ok(Added::MachineGone);
        }
        let held: i64 = transaction
            .query_one(
                "SELECT count(*) FROM measurements WHERE machine_id = $1",
                &[&m.machine_id],
            )?
            .get(0);
        if held.unsigned_abs() >= max_per_machine {
            return Ok(Added::Full);
        }
        let inserted = transaction.execute(
            "INSERT INTO measurements (id, machine_id, sensor, taken_at, created_at, sample_rate_hz,
                 n1_rpm, n2_rpm, sample_count, samples, report, reading, probability,
                 contact_fraction, reference, references_used)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16)",
            &[
                &m.id,
                &m.machine_id,
                &m.sensor,
                &m.taken_at,
                &m.created_at,
                &m.sample_rate_hz,
                &m.n1_rpm,
                &m.n2_rpm,
                &count,
                &samples,
                &json(&m.report),
                &reading,
                &probability,
                &contact,
                &reference,
                &json(&m.references_used),
            ],
        );
        match inserted {
            Ok(_) => {}
            // The foreign key's own check, should the lock above ever not hold.
            Err(e) if e.code() == Some(&SqlState::FOREIGN_KEY_VIOLATION) => {
                return Ok(Added::MachineGone);
            }
            Err(e) => return Err(e.into()),
        }
        transaction.commit()?;
        Ok(Added::Stored)
    }

    fn update_report(&self, m: &StoredMeasurement) -> Result<bool, StoreError> {
        let (probability, contact) = verdict_figures(&m.report);
        let reading = reading_text(m.report.verdict.reading);
        let changed = self.connection()?.execute(
            "UPDATE measurements SET report = $3, reading = $4, probability = $5,
                 contact_fraction = $6, references_used = $7
             WHERE machine_id = $1 AND id = $2",
            &[
                &m.machine_id,
                &m.id,
                &json(&m.report),
                &reading,
                &probability,
                &contact,
                &json(&m.references_used),
            ],
        )?;
        Ok(changed > 0)
    }

    fn set_reference(
        &self,
        machine_id: &str,
        id: &str,
        mark: Option<&ReferenceMark>,
    ) -> Result<bool, StoreError> {
        let mark = mark.map(json);
        let changed = self.connection()?.execute(
            "UPDATE measurements SET reference = $3 WHERE machine_id = $1 AND id = $2",
            &[&machine_id, &id, &mark],
        )?;
        Ok(changed > 0)
    }

    fn measurement(
        &self,
        machine_id: &str,
        id: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        let found =
            self.measurements_where("machine_id = $1 AND id = $2", &[&machine_id, &id], true)?;
        Ok(found.into_iter().next())
    }

    fn measurements(
        &self,
        machine_id: &str,
        query: &MeasurementQuery,
    ) -> Result<Vec<MeasurementSummary>, StoreError> {
        let (since, until) = (
            query.since.unwrap_or(f64::NEG_INFINITY),
            query.until.unwrap_or(f64::INFINITY),
        );
        self.summaries(
            &format!(
                "SELECT {SUMMARY_COLUMNS} FROM measurements
                 WHERE machine_id = $1 AND taken_at >= $2 AND taken_at < $3
                 ORDER BY taken_at DESC, seq DESC LIMIT $4"
            ),
            &[&machine_id, &since, &until, &bigint(query.limit)],
        )
    }

    fn references(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Vec<StoredMeasurement>, StoreError> {
        self.measurements_where(
            "machine_id = $1 AND sensor = $2 AND reference IS NOT NULL ORDER BY taken_at",
            &[&machine_id, &sensor],
            true,
        )
    }

    fn trend(
        &self,
        machine_id: &str,
        sensor: &str,
        limit: u64,
    ) -> Result<Vec<TrendPoint>, StoreError> {
        let mut points = self.summaries(
            &format!(
                "SELECT {SUMMARY_COLUMNS} FROM measurements WHERE machine_id = $1 AND sensor = $2
                 ORDER BY taken_at DESC, seq DESC LIMIT $3"
            ),
            &[&machine_id, &sensor, &bigint(limit)],
        )?;
        points.reverse();
        Ok(points)
    }

    fn latest(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        self.newest(machine_id, sensor, "")
    }

    fn latest_runup(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError> {
        self.newest(
            machine_id,
            sensor,
            "AND jsonb_typeof(report -> 'runup') = 'object'",
        )
    }

    fn latest_everywhere(&self) -> Result<Vec<StoredMeasurement>, StoreError> {
        self.measurements_where(
            "seq IN (SELECT DISTINCT ON (machine_id, sensor) seq FROM measurements
                     ORDER BY machine_id, sensor, taken_at DESC, seq DESC)",
            &[],
            false,
        )
    }

    fn expire_samples(&self, stored_before: f64) -> Result<u64, StoreError> {
        Ok(self.connection()?.execute(
            "UPDATE measurements SET samples = NULL
             WHERE created_at < $1 AND reference IS NULL AND samples IS NOT NULL",
            &[&stored_before],
        )?)
    }
}
