//! The job store: every accepted job, its request, state, timings and result, and the queue
//! the runners of every replica take jobs from.
//!
//! [`JobStore`] has two implementations: [`SqliteStore`], the embedded default for one
//! replica, and [`super::PgStore`], shared by replicas. Calls are blocking; the runner makes
//! them on the blocking pool.
//!
//! The queue: a replica *claims* the oldest queued job and holds a *lease* on it that it
//! renews while the job runs. A job whose lease has run out (its replica died) is claimable
//! again; every claim counts an attempt. Ending, renewing and releasing a job are fenced by the
//! lease: a replica that has lost it writes nothing.

use std::path::Path;
use std::sync::Mutex;

use super::failure::JobFailure;
pub(crate) use crate::machines::now;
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

    pub(crate) fn parse(text: &str) -> Option<Self> {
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
    /// The replica that holds it (running) or held it last.
    pub replica: Option<String>,
    /// Fraction done as its replica last reported it, 0 to 1.
    pub progress: f64,
}

impl JobRecord {
    /// A job just accepted: queued, never started.
    pub fn queued(id: String, kind: &str, request: serde_json::Value, created_at: f64) -> Self {
        Self {
            id,
            kind: kind.to_owned(),
            state: JobState::Queued,
            request,
            created_at,
            started_at: None,
            finished_at: None,
            attempts: 0,
            result: None,
            error: None,
            replica: None,
            progress: 0.0,
        }
    }
}

/// What cancelling found, as [`JobStore::request_cancel`] reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CancelOutcome {
    /// No such job.
    NotFound,
    /// It was queued and is now cancelled.
    Cancelled,
    /// It is running; its replica is asked to stop it.
    Requested,
    /// It had already ended.
    AlreadyEnded(JobState),
}

/// What a running job's replica learns when it renews the lease.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lease {
    /// Still held; whether a cancel has been asked for.
    Held { cancel_requested: bool },
    /// Lost: the job was deleted, or its lease ran out and another replica claimed it.
    Lost,
}

/// What a release does with the attempt its claim counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attempt {
    /// The job ran and was stopped (a shutdown): the attempt stays counted.
    Spent,
    /// The job was claimed but never started, because the shutdown came first: the attempt is
    /// given back, and a job never started before is as it was when queued.
    Unused,
}

impl Attempt {
    /// How many attempts the release takes back.
    pub(crate) fn returned(self) -> i32 {
        match self {
            Self::Spent => 0,
            Self::Unused => 1,
        }
    }
}

/// Something another replica did that this one may wait on (see [`JobStore::listen`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobEvent {
    /// A job was queued: a replica with room may claim it.
    Queued,
    /// A job ended or was deleted.
    Ended(String),
    /// A running job is to be stopped (cancelled or deleted).
    Cancel(String),
}

/// A callback for [`JobEvent`]s.
pub type EventSink = std::sync::Arc<dyn Fn(JobEvent) + Send + Sync>;

/// Why the store failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    #[error("job store: {0}")]
    Database(#[from] rusqlite::Error),
    #[error("job store (PostgreSQL): {}", with_causes(.0))]
    Postgres(#[from] postgres::Error),
    /// No connection from the pool in time: the database is down or every connection busy.
    #[error("job store (PostgreSQL): {0}")]
    Pool(String),
    /// The database cannot serve this build (a newer schema, say).
    #[error("job store: {0}")]
    Incompatible(String),
    #[error("job store: a stored job is unreadable: {0}")]
    Corrupt(String),
    /// A write that would break a uniqueness rule (a machine's name).
    #[error("{0}")]
    Conflict(String),
}

/// An error and its causes, `: `-separated (the PostgreSQL client keeps the reason a
/// connection failed, "connection refused" or "password authentication failed", in the
/// cause, not in its own message).
fn with_causes(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(next) = cause {
        let said = next.to_string();
        if !text.contains(&said) {
            text = format!("{text}: {said}");
        }
        cause = next.source();
    }
    text
}

/// Persistence of jobs, and their queue.
pub trait JobStore: Send + Sync {
    /// Writes a job, new or changed (a new job is queued with it).
    fn save(&self, job: &JobRecord) -> Result<(), StoreError>;
    /// Claims the oldest claimable job for `replica`: a queued one, or a running one whose
    /// lease has run out. It becomes running, with one more attempt and a lease of
    /// `lease_seconds`. A claimable job with `max_attempts` starts already is failed
    /// (`interrupted`) instead, and one whose cancel was asked for is cancelled; the next is
    /// looked at.
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError>;
    /// Extends the lease on a job `replica` holds to `lease_seconds` from now, and keeps its
    /// progress (0 to 1).
    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError>;
    /// Ends a job `replica` holds: its final state, result or error and its waveforms (one per
    /// channel), in one transaction. False, and nothing written, when the lease is lost.
    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError>;
    /// Puts a job `replica` holds back in the queue (a shutdown), its attempt counted or given
    /// back as `attempt` says.
    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError>;
    /// Cancels a queued job at once (ended at `now`), or asks a running job's replica to stop.
    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError>;
    /// Calls `sink` with what other replicas do, as long as the store lives. A store only one
    /// replica uses has nothing to tell (the default).
    fn listen(&self, sink: EventSink) -> Result<(), StoreError> {
        let _ = sink;
        Ok(())
    }
    /// One job by id.
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError>;
    /// Jobs newest first, without their requests and results, and the total count.
    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError>;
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
    /// One channel's waveform of a job, when it was kept (see [`JobStore::finish`]).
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

/// Schema version 3: the queue's columns. A running job left by version 2 has no lease, so it
/// is claimable at once.
const QUEUE_SCHEMA: &str = "
ALTER TABLE jobs ADD COLUMN replica TEXT;
ALTER TABLE jobs ADD COLUMN lease_until REAL;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN progress REAL NOT NULL DEFAULT 0;
";

/// The migrations in order: the database's `user_version` is how many it has had.
const MIGRATIONS: [&str; 4] = [
    JOBS_SCHEMA,
    crate::machines::MACHINE_SCHEMA,
    QUEUE_SCHEMA,
    crate::machines::MACHINE_INTEGRITY_SCHEMA,
];

/// The schema version this build writes.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// Brings the database to [`SCHEMA_VERSION`], each migration in its own transaction with the
/// version it reaches. A database from a newer build is refused, not downgraded.
fn migrate(connection: &Connection) -> Result<(), StoreError> {
    let version: i64 = connection.query_row("PRAGMA user_version", [], |r| r.get(0))?;
    if version > SCHEMA_VERSION {
        return Err(StoreError::Incompatible(format!(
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
        // Off by default, and set per connection: a measurement's machine must exist, and
        // deleting the machine deletes its measurements.
        connection.pragma_update(None, "foreign_keys", "ON")?;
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
const COLUMNS: &str = "id, kind, state, request, created_at, started_at, finished_at, attempts, \
    result, error, replica, progress";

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
            replica: row.get(10)?,
            progress: row.get(11)?,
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

/// Counts by state name as a count for every state (0 for those missing).
pub(crate) fn every_state(counts: &[(String, i64)]) -> Vec<(JobState, u64)> {
    JobState::ALL
        .into_iter()
        .map(|state| {
            let count = counts
                .iter()
                .find(|(s, _)| s == state.as_str())
                .map_or(0, |(_, n)| n.unsigned_abs());
            (state, count)
        })
        .collect()
}

/// What a claim does with a claimable job: the job as it is to be written, and whether it
/// runs (false: it ended, cancelled or out of attempts).
pub(crate) fn on_claim(
    mut job: JobRecord,
    cancel_requested: bool,
    replica: &str,
    max_attempts: u32,
    now: f64,
) -> (JobRecord, bool) {
    if cancel_requested {
        job.state = JobState::Cancelled;
        job.finished_at = Some(now);
        return (job, false);
    }
    if job.attempts >= max_attempts {
        job.state = JobState::Failed;
        job.finished_at = Some(now);
        job.error = Some(JobFailure::new(
            super::FailureCode::Interrupted,
            format!(
                "started {} times without finishing (its replica stopped or died each time)",
                job.attempts
            ),
        ));
        return (job, false);
    }
    job.state = JobState::Running;
    job.started_at = Some(now);
    job.attempts += 1;
    job.replica = Some(replica.to_owned());
    job.progress = 0.0;
    (job, true)
}

fn failure_text(job: &JobRecord) -> Option<String> {
    job.error
        .as_ref()
        .map(|e| serde_json::to_string(e).expect("failures serialise"))
}

impl SqliteStore {
    /// The oldest claimable job and whether its cancel was asked for.
    fn next_claimable(c: &Connection, now: f64) -> Result<Option<(JobRecord, bool)>, StoreError> {
        c.query_row(
            &format!(
                "SELECT {COLUMNS}, cancel_requested FROM jobs
                 WHERE state = 'queued' OR (state = 'running' AND (lease_until IS NULL OR lease_until < ?1))
                 ORDER BY seq LIMIT 1"
            ),
            [now],
            |row| Ok((row_to_job(row)?, row.get::<_, bool>(12)?)),
        )
        .optional()?
        .map(|(parts, cancel)| Ok((complete(parts)?, cancel)))
        .transpose()
    }

    /// Writes what a claim decided, with the lease when the job runs.
    fn write_claimed(
        c: &Connection,
        job: &JobRecord,
        lease_until: Option<f64>,
    ) -> Result<(), StoreError> {
        c.execute(
            "UPDATE jobs SET state = ?2, started_at = ?3, finished_at = ?4, attempts = ?5,
                 error = ?6, replica = ?7, progress = ?8, lease_until = ?9 WHERE id = ?1",
            params![
                job.id,
                job.state.as_str(),
                job.started_at,
                job.finished_at,
                job.attempts,
                failure_text(job),
                job.replica,
                job.progress,
                lease_until,
            ],
        )?;
        Ok(())
    }
}

impl JobStore for SqliteStore {
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        self.with(|c| {
            loop {
                let now = now();
                // IMMEDIATE: the write lock from the start, so that a second process on the same
                // file cannot claim the same row.
                c.execute_batch("BEGIN IMMEDIATE")?;
                let outcome = Self::next_claimable(c, now).and_then(|found| {
                    let Some((job, cancel)) = found else {
                        return Ok(None);
                    };
                    let (job, runs) = on_claim(job, cancel, replica, max_attempts, now);
                    Self::write_claimed(c, &job, runs.then_some(now + lease_seconds))?;
                    Ok(Some((job, runs)))
                });
                match outcome {
                    Ok(found) => {
                        c.execute_batch("COMMIT")?;
                        match found {
                            None => return Ok(None),
                            Some((job, true)) => return Ok(Some(job)),
                            Some((_, false)) => continue,
                        }
                    }
                    Err(error) => {
                        c.execute_batch("ROLLBACK")?;
                        return Err(error);
                    }
                }
            }
        })
    }

    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        self.with(|c| {
            let cancel: Option<bool> = c
                .query_row(
                    "UPDATE jobs SET lease_until = ?3, progress = ?4
                     WHERE id = ?1 AND replica = ?2 AND state = 'running' RETURNING cancel_requested",
                    params![id, replica, now() + lease_seconds, progress],
                    |r| r.get(0),
                )
                .optional()?;
            Ok(cancel.map_or(Lease::Lost, |cancel_requested| Lease::Held { cancel_requested }))
        })
    }

    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        self.with(|c| {
            let transaction = c.unchecked_transaction()?;
            let ended = transaction.execute(
                "UPDATE jobs SET state = ?3, finished_at = ?4, result = ?5, error = ?6,
                     progress = ?7, lease_until = NULL
                 WHERE id = ?1 AND replica = ?2 AND state = 'running'",
                params![
                    job.id,
                    replica,
                    job.state.as_str(),
                    job.finished_at,
                    job.result.as_ref().map(|r| r.to_string()),
                    failure_text(job),
                    job.progress,
                ],
            )? == 1;
            if ended {
                let mut statement = transaction.prepare(
                    "INSERT OR REPLACE INTO waveforms (job_id, channel, samples) VALUES (?1, ?2, ?3)",
                )?;
                for (channel, samples) in waveforms.iter().enumerate() {
                    statement.execute(params![job.id, channel as i64, waveform_bytes(samples)])?;
                }
            }
            transaction.commit()?;
            Ok(ended)
        })
    }

    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError> {
        self.with(|c| {
            Ok(c.execute(
                "UPDATE jobs SET state = 'queued', lease_until = NULL, progress = 0,
                     attempts = MAX(attempts - ?3, 0),
                     started_at = CASE WHEN attempts - ?3 <= 0 THEN NULL ELSE started_at END
                 WHERE id = ?1 AND replica = ?2 AND state = 'running'",
                params![id, replica, attempt.returned()],
            )? == 1)
        })
    }

    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        self.with(|c| {
            let transaction = c.unchecked_transaction()?;
            let state: Option<String> = transaction
                .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
                .optional()?;
            let outcome = match state.as_deref().and_then(JobState::parse) {
                None => CancelOutcome::NotFound,
                Some(JobState::Queued) => {
                    transaction.execute(
                        "UPDATE jobs SET state = 'cancelled', finished_at = ?2 WHERE id = ?1",
                        params![id, now],
                    )?;
                    CancelOutcome::Cancelled
                }
                Some(JobState::Running) => {
                    transaction
                        .execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?1", [id])?;
                    CancelOutcome::Requested
                }
                Some(ended) => CancelOutcome::AlreadyEnded(ended),
            };
            transaction.commit()?;
            Ok(outcome)
        })
    }

    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        self.with(|c| {
            c.execute(
                "INSERT INTO jobs (id, kind, state, request, created_at, started_at, finished_at,
                     attempts, result, error, replica, progress)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)
                 ON CONFLICT (id) DO UPDATE SET state = ?3, started_at = ?6, finished_at = ?7,
                     attempts = ?8, result = ?9, error = ?10, replica = ?11, progress = ?12",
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
                    job.error
                        .as_ref()
                        .map(|e| serde_json::to_string(e).expect("failures serialise")),
                    job.replica,
                    job.progress,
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
                "SELECT id, kind, state, 'null', created_at, started_at, finished_at, attempts, NULL, error,
                     replica, progress
                 FROM jobs ORDER BY seq DESC LIMIT ?1 OFFSET ?2",
            )?;
            let jobs = statement
                .query_map(params![limit, offset], row_to_job)?
                .map(|row| row.map_err(StoreError::from).and_then(complete))
                .collect::<Result<_, _>>()?;
            Ok((jobs, total.unsigned_abs()))
        })
    }

    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state")?;
            let counts = statement
                .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(every_state(&counts))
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
