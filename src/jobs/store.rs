//! The job store: every accepted job, its request, state, timings and result.
//!
//! [`JobStore`] is the seam where a networked database will replace [`SqliteStore`] when the
//! service scales out. Calls are blocking; the runner makes them on the blocking pool.

use std::path::Path;
use std::sync::Mutex;

use super::failure::JobFailure;
use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobState {
    pub const ALL: [Self; 5] = [
        Self::Queued,
        Self::Running,
        Self::Succeeded,
        Self::Failed,
        Self::Cancelled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// Whether the job has ended.
    pub fn is_final(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Cancelled)
    }
}

/// A job as the store keeps it. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: String,
    /// What the job does (`simulation`).
    pub kind: String,
    pub state: JobState,
    /// The request, as JSON, with everything needed to run it again.
    pub request: serde_json::Value,
    pub created_at: f64,
    pub started_at: Option<f64>,
    pub finished_at: Option<f64>,
    /// How many times it has been started.
    pub attempts: u32,
    pub result: Option<serde_json::Value>,
    /// Why it failed.
    pub error: Option<JobFailure>,
}

/// Why the store failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    #[error("job store: {0}")]
    Database(#[from] rusqlite::Error),
    #[error("job store: a stored job is unreadable: {0}")]
    Corrupt(String),
    /// A write that would break a uniqueness rule (a machine's name).
    #[error("{0}")]
    Conflict(String),
}

/// Persistence of jobs.
pub trait JobStore: Send + Sync {
    /// Writes a job, new or changed.
    fn save(&self, job: &JobRecord) -> Result<(), StoreError>;
    /// One job by id.
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError>;
    /// Jobs newest first, without their requests and results, and the total count.
    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError>;
    /// Jobs not yet ended (queued or running), oldest first.
    fn unfinished(&self) -> Result<Vec<JobRecord>, StoreError>;
    /// How many jobs are in each state.
    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError>;
    /// Whether the store answers.
    fn ping(&self) -> Result<(), StoreError>;
    /// Removes a job and its result; whether there was one.
    fn delete(&self, id: &str) -> Result<bool, StoreError>;
    /// Removes the ended jobs that are past the retention: those that ended before
    /// `ended_before` (s since the Unix epoch) and those beyond the newest `keep` ended jobs.
    /// Returns how many went. Queued and running jobs are never removed.
    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError>;
    /// Keeps a job's recorded waveforms (one per channel, in the result's channel order),
    /// apart from its result; they go when the job does.
    fn save_waveforms(&self, id: &str, channels: &[Vec<f64>]) -> Result<(), StoreError>;
    /// One channel's waveform of a job, when it was kept.
    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError>;
}

/// How long ended jobs are kept, by age and by count; the older go first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retention {
    /// Seconds after its end that a job is kept.
    pub max_age: f64,
    /// Ended jobs kept at most.
    pub max_count: u64,
}

impl Retention {
    /// The defaults: 30 days and 10 000 jobs.
    pub const DEFAULT: Self = Self {
        max_age: 30.0 * 86_400.0,
        max_count: 10_000,
    };
}

/// Jobs in an SQLite file, in WAL mode.
pub struct SqliteStore {
    connection: Mutex<Connection>,
}

/// Schema version 1: jobs and their waveforms. Databases made before versions were counted
/// (user_version 0) already hold these tables, so it only adds what is missing.
const JOBS_SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    request TEXT NOT NULL,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    attempts INTEGER NOT NULL,
    result TEXT,
    error TEXT
);
CREATE INDEX IF NOT EXISTS jobs_state ON jobs (state);
CREATE TABLE IF NOT EXISTS waveforms (
    job_id TEXT NOT NULL,
    channel INTEGER NOT NULL,
    samples BLOB NOT NULL,
    PRIMARY KEY (job_id, channel)
);
";

/// The migrations in order: the database's `user_version` is how many it has had.
const MIGRATIONS: [&str; 2] = [JOBS_SCHEMA, crate::machines::MACHINE_SCHEMA];

/// The schema version this build writes.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// Brings the database to [`SCHEMA_VERSION`], each migration in its own transaction with the
/// version it reaches. A database from a newer build is refused, not downgraded.
fn migrate(connection: &Connection) -> Result<(), StoreError> {
    let version: i64 = connection.query_row("PRAGMA user_version", [], |r| r.get(0))?;
    if version > SCHEMA_VERSION {
        return Err(StoreError::Corrupt(format!(
            "the database is at schema version {version}, newer than this build's {SCHEMA_VERSION}: run the rotordiag that wrote it"
        )));
    }
    for (done, migration) in MIGRATIONS.iter().enumerate().skip(version as usize) {
        let transaction = connection.unchecked_transaction()?;
        transaction.execute_batch(migration)?;
        transaction.pragma_update(None, "user_version", done as i64 + 1)?;
        transaction.commit()?;
    }
    Ok(())
}

/// Samples as little-endian f64 bytes, as the store and `GET .../waveforms/{channel}` keep them.
pub fn waveform_bytes(samples: &[f64]) -> Vec<u8> {
    samples.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Little-endian f64 bytes back as samples.
pub fn waveform_samples(bytes: &[u8]) -> Result<Vec<f64>, StoreError> {
    if !bytes.len().is_multiple_of(8) {
        return Err(StoreError::Corrupt(format!(
            "a stored waveform of {} bytes is not whole f64s",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8")))
        .collect())
}

impl SqliteStore {
    /// Opens (or creates) the database at `path`.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let connection = Connection::open(path)?;
        // Pages freed by pruned jobs go back to the file system (set before the first table;
        // a database made without it keeps reusing its free pages instead).
        connection.pragma_update(None, "auto_vacuum", "INCREMENTAL")?;
        connection.pragma_update(None, "journal_mode", "WAL")?;
        connection.pragma_update(None, "synchronous", "NORMAL")?;
        connection.busy_timeout(std::time::Duration::from_secs(5))?;
        // A damaged file is refused at the start, not found out by the first job it holds.
        let check: String = connection.query_row("PRAGMA quick_check", [], |r| r.get(0))?;
        if check != "ok" {
            return Err(StoreError::Corrupt(format!(
                "the database fails SQLite's quick_check: {check}"
            )));
        }
        migrate(&connection)?;
        Ok(Self {
            connection: Mutex::new(connection),
        })
    }

    /// Runs `work` on the connection, under its lock.
    pub(crate) fn with<T>(
        &self,
        work: impl FnOnce(&Connection) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        // A panic while holding the lock cannot leave SQLite half-written: use it anyway.
        let connection = self
            .connection
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        work(&connection)
    }
}

fn parse_json(text: Option<String>) -> Result<Option<serde_json::Value>, StoreError> {
    text.map(|t| serde_json::from_str(&t).map_err(|e| StoreError::Corrupt(e.to_string())))
        .transpose()
}

/// Columns of a full row, in the order `row_to_job` reads them.
const COLUMNS: &str =
    "id, kind, state, request, created_at, started_at, finished_at, attempts, result, error";

fn row_to_job(row: &rusqlite::Row<'_>) -> rusqlite::Result<(JobRecord, String, Option<String>)> {
    let state: String = row.get(2)?;
    let request: String = row.get(3)?;
    let result: Option<String> = row.get(8)?;
    Ok((
        JobRecord {
            id: row.get(0)?,
            kind: row.get(1)?,
            state: JobState::parse(&state).unwrap_or(JobState::Failed),
            request: serde_json::Value::Null,
            created_at: row.get(4)?,
            started_at: row.get(5)?,
            finished_at: row.get(6)?,
            attempts: row.get(7)?,
            result: None,
            error: row
                .get::<_, Option<String>>(9)?
                .map(|text| JobFailure::from_stored(&text)),
        },
        request,
        result,
    ))
}

fn complete(parts: (JobRecord, String, Option<String>)) -> Result<JobRecord, StoreError> {
    let (mut job, request, result) = parts;
    job.request = serde_json::from_str(&request).map_err(|e| StoreError::Corrupt(e.to_string()))?;
    job.result = parse_json(result)?;
    Ok(job)
}

impl JobStore for SqliteStore {
    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        self.with(|c| {
            c.execute(
                "INSERT INTO jobs (id, kind, state, request, created_at, started_at, finished_at, attempts, result, error)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)
                 ON CONFLICT (id) DO UPDATE SET state = ?3, started_at = ?6, finished_at = ?7,
                     attempts = ?8, result = ?9, error = ?10",
                params![
                    job.id,
                    job.kind,
                    job.state.as_str(),
                    job.request.to_string(),
                    job.created_at,
                    job.started_at,
                    job.finished_at,
                    job.attempts,
                    job.result.as_ref().map(|r| r.to_string()),
                    job.error.as_ref().map(|e| serde_json::to_string(e).expect("failures serialise")),
                ],
            )?;
            Ok(())
        })
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.with(|c| {
            c.query_row(
                &format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"),
                [id],
                row_to_job,
            )
            .optional()?
            .map(complete)
            .transpose()
        })
    }

    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        self.with(|c| {
            let total: i64 = c.query_row("SELECT COUNT(*) FROM jobs", [], |r| r.get(0))?;
            // SQLite integers are i64; page bounds beyond that are clamped.
            let (limit, offset) = (
                i64::try_from(limit).unwrap_or(i64::MAX),
                i64::try_from(offset).unwrap_or(i64::MAX),
            );
            let mut statement = c.prepare(
                "SELECT id, kind, state, 'null', created_at, started_at, finished_at, attempts, NULL, error
                 FROM jobs ORDER BY seq DESC LIMIT ?1 OFFSET ?2",
            )?;
            let jobs = statement
                .query_map(params![limit, offset], row_to_job)?
                .map(|row| row.map_err(StoreError::from).and_then(complete))
                .collect::<Result<_, _>>()?;
            Ok((jobs, total.unsigned_abs()))
        })
    }

    fn unfinished(&self) -> Result<Vec<JobRecord>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare(&format!(
                "SELECT {COLUMNS} FROM jobs WHERE state IN ('queued', 'running') ORDER BY seq"
            ))?;
            statement
                .query_map([], row_to_job)?
                .map(|row| row.map_err(StoreError::from).and_then(complete))
                .collect()
        })
    }

    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state")?;
            let counts = statement
                .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(JobState::ALL
                .into_iter()
                .map(|state| {
                    let count = counts
                        .iter()
                        .find(|(s, _)| s == state.as_str())
                        .map_or(0, |(_, n)| n.unsigned_abs());
                    (state, count)
                })
                .collect())
        })
    }

    fn ping(&self) -> Result<(), StoreError> {
        self.with(|c| Ok(c.query_row("SELECT 1", [], |_| Ok(()))?))
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        self.with(|c| {
            c.execute("DELETE FROM waveforms WHERE job_id = ?1", [id])?;
            Ok(c.execute("DELETE FROM jobs WHERE id = ?1", [id])? > 0)
        })
    }

    fn save_waveforms(&self, id: &str, channels: &[Vec<f64>]) -> Result<(), StoreError> {
        self.with(|c| {
            let mut statement = c.prepare(
                "INSERT OR REPLACE INTO waveforms (job_id, channel, samples) VALUES (?1, ?2, ?3)",
            )?;
            for (channel, samples) in channels.iter().enumerate() {
                statement.execute(params![id, channel as i64, waveform_bytes(samples)])?;
            }
            Ok(())
        })
    }

    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        self.with(|c| {
            let bytes: Option<Vec<u8>> = c
                .query_row(
                    "SELECT samples FROM waveforms WHERE job_id = ?1 AND channel = ?2",
                    params![id, i64::try_from(channel).unwrap_or(i64::MAX)],
                    |r| r.get(0),
                )
                .optional()?;
            bytes.map(|b| waveform_samples(&b)).transpose()
        })
    }

    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        self.with(|c| {
            let removed = c.execute(
                "DELETE FROM jobs WHERE state NOT IN ('queued', 'running') AND (finished_at < ?1
                     OR seq NOT IN (SELECT seq FROM jobs WHERE state NOT IN ('queued', 'running')
                                    ORDER BY seq DESC LIMIT ?2))",
                params![ended_before, i64::try_from(keep).unwrap_or(i64::MAX)],
            )?;
            if removed > 0 {
                c.execute(
                    "DELETE FROM waveforms WHERE job_id NOT IN (SELECT id FROM jobs)",
                    [],
                )?;
                c.execute_batch("PRAGMA incremental_vacuum")?;
            }
            Ok(removed as u64)
        })
    }
}
