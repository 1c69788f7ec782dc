//! Jobs, their queue, machines and measurements in PostgreSQL, shared by replicas
//! (`--database postgres://…`).
//!
//! The queue is the table: a claim takes the oldest claimable row with `FOR UPDATE SKIP
//! LOCKED`, so replicas never wait on each other's claims; leases are times on the database's
//! clock, so that replicas' clocks need not agree. Every change another replica may wait on is
//! announced with `NOTIFY rotordiag_jobs` in its transaction, and [`JobStore::listen`] turns
//! them back into [`JobEvent`]s.

use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use postgres::fallible_iterator::FallibleIterator;
use postgres::{Client, NoTls, Row, Transaction};
use r2d2_postgres::PostgresConnectionManager;
use r2d2_postgres::r2d2::{Pool, PooledConnection};

use super::failure::JobFailure;
use super::store::{
    Attempt, CancelOutcome, EventSink, JobEvent, JobRecord, JobState, JobStore, Lease, StoreError,
    every_state, now, on_claim, waveform_bytes, waveform_samples,
};

/// The channel of the store's notifications.
const CHANNEL: &str = "rotordiag_jobs";

/// The database's clock, s since the Unix epoch: what leases are measured on.
const DB_NOW: &str = "extract(epoch from clock_timestamp())::double precision";

/// Version 1: jobs, their waveforms and the queue's columns.
const JOBS_SCHEMA: &str = "
CREATE TABLE jobs (
    seq bigserial PRIMARY KEY,
    id text NOT NULL UNIQUE,
    kind text NOT NULL,
    state text NOT NULL,
    request jsonb NOT NULL,
    created_at double precision NOT NULL,
    started_at double precision,
    finished_at double precision,
    attempts integer NOT NULL,
    result jsonb,
    error jsonb,
    replica text,
    lease_until double precision,
    cancel_requested boolean NOT NULL DEFAULT false,
    progress double precision NOT NULL DEFAULT 0
);
CREATE INDEX jobs_claimable ON jobs (seq) WHERE state IN ('queued', 'running');
CREATE INDEX jobs_state ON jobs (state);
CREATE TABLE waveforms (
    job_id text NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    channel integer NOT NULL,
    samples bytea NOT NULL,
    PRIMARY KEY (job_id, channel)
);
";

/// Version 2: machines and their measurements.
const MACHINE_SCHEMA: &str = "
CREATE TABLE machines (
    id text PRIMARY KEY,
    name text NOT NULL UNIQUE,
    spec jsonb NOT NULL,
    created_at double precision NOT NULL,
    updated_at double precision NOT NULL
);
CREATE TABLE measurements (
    seq bigserial PRIMARY KEY,
    id text NOT NULL UNIQUE,
    machine_id text NOT NULL REFERENCES machines (id) ON DELETE CASCADE,
    sensor text NOT NULL,
    taken_at double precision NOT NULL,
    created_at double precision NOT NULL,
    sample_rate_hz double precision NOT NULL,
    n1_rpm double precision,
    n2_rpm double precision,
    sample_count bigint NOT NULL,
    samples bytea,
    report jsonb NOT NULL,
    reading text NOT NULL,
    probability double precision,
    contact_fraction double precision,
    reference jsonb,
    references_used jsonb NOT NULL
);
CREATE INDEX measurements_by_time ON measurements (machine_id, taken_at);
CREATE INDEX measurements_by_sensor ON measurements (machine_id, sensor, taken_at);
";

/// Version 3: results and reports compressed with lz4 rather than pglz where the server has
/// it (measured on a 4 MB cascade result: stored in 0.99 MB against pglz's 1.01 MB, written in
/// 45 ms against 95 ms; docs/operations.md, "Replicas"). A server built without lz4 keeps pglz.
const LZ4_SCHEMA: &str = "
DO $$ BEGIN
    ALTER TABLE jobs ALTER COLUMN result SET COMPRESSION lz4;
    ALTER TABLE jobs ALTER COLUMN request SET COMPRESSION lz4;
    ALTER TABLE measurements ALTER COLUMN report SET COMPRESSION lz4;
EXCEPTION WHEN feature_not_supported THEN
    RAISE NOTICE 'lz4 is not built in: results stay compressed with pglz';
END $$;
";

/// Version 4: a version on each machine, for writes that check it (the measurements' foreign
/// key to their machine, with ON DELETE CASCADE, is version 2's).
const MACHINE_VERSION_SCHEMA: &str = "
ALTER TABLE machines ADD COLUMN version bigint NOT NULL DEFAULT 1;
";

/// The migrations in order; `rotordiag_schema.version` is how many the database has had.
const MIGRATIONS: [&str; 4] = [
    JOBS_SCHEMA,
    MACHINE_SCHEMA,
    LZ4_SCHEMA,
    MACHINE_VERSION_SCHEMA,
];

/// The schema version this build writes.
pub const PG_SCHEMA_VERSION: i32 = MIGRATIONS.len() as i32;

/// Connections each replica keeps at most.
const POOL_SIZE: u32 = 8;

/// A PostgreSQL database shared by replicas.
pub struct PgStore {
    /// Always there but while the store is dropped.
    pool: Option<Pool<PostgresConnectionManager<NoTls>>>,
    config: postgres::Config,
    /// Set when the store goes: the listener thread ends.
    closed: Arc<AtomicBool>,
}

impl Drop for PgStore {
    fn drop(&mut self) {
        self.closed.store(true, Ordering::Relaxed);
        // The synchronous client runs a runtime of its own to close a connection, which
        // cannot start on an async runtime's thread, where the service's last reference may
        // go: the pool is dropped on a thread of its own.
        if let Some(pool) = self.pool.take() {
            let closing = std::thread::spawn(move || drop(pool));
            let _ = closing.join();
        }
    }
}

/// Columns of a full job row, in the order [`row_to_job`] reads them.
const COLUMNS: &str = "id, kind, state, request, created_at, started_at, finished_at, attempts, \
    result, error, replica, progress";

impl PgStore {
    /// Connects to `url` (a `postgres://` URL), brings the schema to this build's version and
    /// opens the pool. Unreachable servers, refused credentials and a schema newer than this
    /// build are errors that say so.
    pub fn open(url: &str) -> Result<Self, StoreError> {
        let mut config = postgres::Config::from_str(url)
            .map_err(|e| StoreError::Pool(format!("the database URL is not valid: {e}")))?;
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(Duration::from_secs(5));
        }
        config.application_name("rotordiag");
        // One direct connection first: its error names the cause (refused, unknown host,
        // password authentication failed), where the pool's would only time out.
        let mut client = config.connect(NoTls)?;
        migrate(&mut client)?;
        drop(client);
        let pool = Pool::builder()
            .max_size(POOL_SIZE)
            .min_idle(Some(1))
            .connection_timeout(Duration::from_secs(10))
            .build(PostgresConnectionManager::new(config.clone(), NoTls))
            .map_err(|e| StoreError::Pool(e.to_string()))?;
        Ok(Self {
            pool: Some(pool),
            config,
            closed: Arc::new(AtomicBool::new(false)),
        })
    }

    /// A connection from the pool.
    pub(crate) fn connection(
        &self,
    ) -> Result<PooledConnection<PostgresConnectionManager<NoTls>>, StoreError> {
        let pool = self
            .pool
            .as_ref()
            .expect("the pool lives as long as the store");
        pool.get()
            .map_err(|e| StoreError::Pool(format!("no database connection within 10 s: {e}")))
    }
}

/// Brings the schema to [`PG_SCHEMA_VERSION`] under an advisory lock, so that replicas
/// starting together migrate once; refuses a schema newer than this build.
fn migrate(client: &mut Client) -> Result<(), StoreError> {
    let mut transaction = client.transaction()?;
    transaction.execute("SELECT pg_advisory_xact_lock(7203011)", &[])?;
    transaction
        .batch_execute("CREATE TABLE IF NOT EXISTS rotordiag_schema (version integer NOT NULL)")?;
    let version: i32 = match transaction.query_opt("SELECT version FROM rotordiag_schema", &[])? {
        Some(row) => row.get(0),
        None => {
            transaction.execute("INSERT INTO rotordiag_schema (version) VALUES (0)", &[])?;
            0
        }
    };
    if version > PG_SCHEMA_VERSION {
        return Err(StoreError::Incompatible(format!(
            "the database is at schema version {version}, newer than this build's {PG_SCHEMA_VERSION}: run the rotordiag that wrote it"
        )));
    }
    for (done, migration) in MIGRATIONS.iter().enumerate().skip(version as usize) {
        transaction.batch_execute(migration)?;
        let reached = done as i32 + 1;
        transaction.execute("UPDATE rotordiag_schema SET version = $1", &[&reached])?;
    }
    transaction.commit()?;
    Ok(())
}

fn row_to_job(row: &Row) -> Result<JobRecord, StoreError> {
    let state: String = row.try_get(2)?;
    let attempts: i32 = row.try_get(7)?;
    let error: Option<serde_json::Value> = row.try_get(9)?;
    Ok(JobRecord {
        id: row.try_get(0)?,
        kind: row.try_get(1)?,
        state: JobState::parse(&state).unwrap_or(JobState::Failed),
        request: row.try_get(3)?,
        created_at: row.try_get(4)?,
        started_at: row.try_get(5)?,
        finished_at: row.try_get(6)?,
        attempts: u32::try_from(attempts).unwrap_or(0),
        result: row.try_get(8)?,
        error: error.map(|e| {
            serde_json::from_value(e.clone())
                .unwrap_or_else(|_| JobFailure::from_stored(&e.to_string()))
        }),
        replica: row.try_get(10)?,
        progress: row.try_get(11)?,
    })
}

fn failure_json(job: &JobRecord) -> Option<serde_json::Value> {
    job.error
        .as_ref()
        .map(|e| serde_json::to_value(e).expect("failures serialise"))
}

fn attempts(job: &JobRecord) -> i32 {
    i32::try_from(job.attempts).unwrap_or(i32::MAX)
}

/// Announces `payload` to every replica when the transaction commits.
fn notify(transaction: &mut Transaction<'_>, payload: &str) -> Result<(), StoreError> {
    transaction.execute("SELECT pg_notify($1, $2)", &[&CHANNEL, &payload])?;
    Ok(())
}

/// Page bounds and counts as PostgreSQL's bigint.
pub(crate) fn bigint(value: u64) -> i64 {
    i64::try_from(value).unwrap_or(i64::MAX)
}

/// What a claim found: the oldest claimable row, locked, skipping rows other claims hold.
fn next_claimable(
    transaction: &mut Transaction<'_>,
) -> Result<Option<(JobRecord, bool)>, StoreError> {
    let row = transaction.query_opt(
        &format!(
            "SELECT {COLUMNS}, cancel_requested FROM jobs
             WHERE state = 'queued' OR (state = 'running' AND (lease_until IS NULL OR lease_until < {DB_NOW}))
             ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED"
        ),
        &[],
    )?;
    row.map(|row| Ok((row_to_job(&row)?, row.try_get(12)?)))
        .transpose()
}

impl JobStore for PgStore {
    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        transaction.execute(
            "INSERT INTO jobs (id, kind, state, request, created_at, started_at, finished_at,
                 attempts, result, error, replica, progress)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)
             ON CONFLICT (id) DO UPDATE SET state = $3, started_at = $6, finished_at = $7,
                 attempts = $8, result = $9, error = $10, replica = $11, progress = $12",
            &[
                &job.id,
                &job.kind,
                &job.state.as_str(),
                &job.request,
                &job.created_at,
                &job.started_at,
                &job.finished_at,
                &attempts(job),
                &job.result,
                &failure_json(job),
                &job.replica,
                &job.progress,
            ],
        )?;
        let payload = match job.state {
            JobState::Queued => "queued".to_owned(),
            _ => format!("ended:{}", job.id),
        };
        notify(&mut transaction, &payload)?;
        transaction.commit()?;
        Ok(())
    }

    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        let mut client = self.connection()?;
        loop {
            let mut transaction = client.transaction()?;
            let Some((job, cancel)) = next_claimable(&mut transaction)? else {
                transaction.commit()?;
                return Ok(None);
            };
            let (job, runs) = on_claim(job, cancel, replica, max_attempts, now());
            let lease = runs.then_some(lease_seconds);
            transaction.execute(
                &format!(
                    "UPDATE jobs SET state = $2, started_at = $3, finished_at = $4, attempts = $5,
                         error = $6, replica = $7, progress = $8, lease_until = {DB_NOW} + $9
                     WHERE id = $1"
                ),
                &[
                    &job.id,
                    &job.state.as_str(),
                    &job.started_at,
                    &job.finished_at,
                    &attempts(&job),
                    &failure_json(&job),
                    &job.replica,
                    &job.progress,
                    &lease,
                ],
            )?;
            if !runs {
                notify(&mut transaction, &format!("ended:{}", job.id))?;
            }
            transaction.commit()?;
            if runs {
                return Ok(Some(job));
            }
        }
    }

    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        let row = self.connection()?.query_opt(
            &format!(
                "UPDATE jobs SET lease_until = {DB_NOW} + $3, progress = $4
                 WHERE id = $1 AND replica = $2 AND state = 'running' RETURNING cancel_requested"
            ),
            &[&id, &replica, &lease_seconds, &progress],
        )?;
        Ok(match row {
            Some(row) => Lease::Held {
                cancel_requested: row.try_get(0)?,
            },
            None => Lease::Lost,
        })
    }

    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let ended = transaction.execute(
            "UPDATE jobs SET state = $3, finished_at = $4, result = $5, error = $6, progress = $7,
                 lease_until = NULL
             WHERE id = $1 AND replica = $2 AND state = 'running'",
            &[
                &job.id,
                &replica,
                &job.state.as_str(),
                &job.finished_at,
                &job.result,
                &failure_json(job),
                &job.progress,
            ],
        )? == 1;
        if !ended {
            return Ok(false);
        }
        for (channel, samples) in waveforms.iter().enumerate() {
            transaction.execute(
                "INSERT INTO waveforms (job_id, channel, samples) VALUES ($1, $2, $3)
                 ON CONFLICT (job_id, channel) DO UPDATE SET samples = $3",
                &[&job.id, &(channel as i32), &waveform_bytes(samples)],
            )?;
        }
        notify(&mut transaction, &format!("ended:{}", job.id))?;
        transaction.commit()?;
        Ok(true)
    }

    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let released = transaction.execute(
            "UPDATE jobs SET state = 'queued', lease_until = NULL, progress = 0,
                 attempts = GREATEST(attempts - $3, 0),
                 started_at = CASE WHEN attempts - $3 <= 0 THEN NULL ELSE started_at END
             WHERE id = $1 AND replica = $2 AND state = 'running'",
            &[&id, &replica, &attempt.returned()],
        )? == 1;
        notify(&mut transaction, "queued")?;
        transaction.commit()?;
        Ok(released)
    }

    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let state: Option<String> = transaction
            .query_opt("SELECT state FROM jobs WHERE id = $1 FOR UPDATE", &[&id])?
            .map(|row| row.try_get(0))
            .transpose()?;
        let state = state.as_deref().and_then(JobState::parse);
        let outcome = match state {
            None => CancelOutcome::NotFound,
            Some(JobState::Queued) => {
                transaction.execute(
                    "UPDATE jobs SET state = 'cancelled', finished_at = $2 WHERE id = $1",
                    &[&id, &now],
                )?;
                notify(&mut transaction, &format!("ended:{id}"))?;
                CancelOutcome::Cancelled
            }
            Some(JobState::Running) => {
                transaction.execute(
                    "UPDATE jobs SET cancel_requested = true WHERE id = $1",
                    &[&id],
                )?;
                notify(&mut transaction, &format!("cancel:{id}"))?;
                CancelOutcome::Requested
            }
            Some(ended) => CancelOutcome::AlreadyEnded(ended),
        };
        transaction.commit()?;
        Ok(outcome)
    }

    fn listen(&self, sink: EventSink) -> Result<(), StoreError> {
        let (config, closed) = (self.config.clone(), self.closed.clone());
        // The first connection now, so that a store that cannot listen says so at the start.
        let client = listening_client(&config)?;
        std::thread::Builder::new()
            .name("rotordiag-listen".into())
            .spawn(move || listen_until_closed(client, &config, &closed, &sink))
            .map_err(|e| StoreError::Pool(format!("the listener thread did not start: {e}")))?;
        Ok(())
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.connection()?
            .query_opt(&format!("SELECT {COLUMNS} FROM jobs WHERE id = $1"), &[&id])?
            .map(|row| row_to_job(&row))
            .transpose()
    }

    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        let mut client = self.connection()?;
        let total: i64 = client
            .query_one("SELECT COUNT(*) FROM jobs", &[])?
            .try_get(0)?;
        let rows = client.query(
            "SELECT id, kind, state, 'null'::jsonb, created_at, started_at, finished_at, attempts,
                 NULL::jsonb, error, replica, progress
             FROM jobs ORDER BY seq DESC LIMIT $1 OFFSET $2",
            &[&bigint(limit), &bigint(offset)],
        )?;
        let jobs = rows.iter().map(row_to_job).collect::<Result<_, _>>()?;
        Ok((jobs, total.unsigned_abs()))
    }

    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        let rows = self
            .connection()?
            .query("SELECT state, COUNT(*) FROM jobs GROUP BY state", &[])?;
        let mut counts = Vec::with_capacity(rows.len());
        for row in rows {
            counts.push((row.try_get::<_, String>(0)?, row.try_get::<_, i64>(1)?));
        }
        Ok(every_state(&counts))
    }

    fn ping(&self) -> Result<(), StoreError> {
        self.connection()?.query_one("SELECT 1", &[])?;
        Ok(())
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let removed = transaction.execute("DELETE FROM jobs WHERE id = $1", &[&id])? > 0;
        if removed {
            notify(&mut transaction, &format!("deleted:{id}"))?;
        }
        transaction.commit()?;
        Ok(removed)
    }

    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        let removed = self.connection()?.execute(
            "DELETE FROM jobs WHERE state NOT IN ('queued', 'running') AND (finished_at < $1
                 OR seq NOT IN (SELECT seq FROM jobs WHERE state NOT IN ('queued', 'running')
                                ORDER BY seq DESC LIMIT $2))",
            &[&ended_before, &bigint(keep)],
        )?;
        Ok(removed)
    }

    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        let channel = i32::try_from(channel).unwrap_or(i32::MAX);
        let row = self.connection()?.query_opt(
            "SELECT samples FROM waveforms WHERE job_id = $1 AND channel = $2",
            &[&id, &channel],
        )?;
        row.map(|row| waveform_samples(&row.try_get::<_, Vec<u8>>(0)?))
            .transpose()
    }
}

/// A connection that listens on the store's channel.
fn listening_client(config: &postgres::Config) -> Result<Client, StoreError> {
    let mut client = config.connect(NoTls)?;
    client.batch_execute(&format!("LISTEN {CHANNEL}"))?;
    Ok(client)
}

/// Passes notifications to `sink` until the store closes, reconnecting after a lost
/// connection (a waiter or an idle replica polls meanwhile).
fn listen_until_closed(
    mut client: Client,
    config: &postgres::Config,
    closed: &AtomicBool,
    sink: &EventSink,
) {
    while !closed.load(Ordering::Relaxed) {
        if forward_for_a_second(&mut client, sink) {
            continue;
        }
        let Some(fresh) = reconnect(config, closed) else {
            return;
        };
        client = fresh;
        // What was missed while away: the dispatcher and the waiters look again.
        sink(JobEvent::Queued);
    }
}

/// Forwards what arrives within a second; false when the connection is lost.
fn forward_for_a_second(client: &mut Client, sink: &EventSink) -> bool {
    let mut notifications = client.notifications();
    let mut batch = notifications.timeout_iter(Duration::from_secs(1));
    loop {
        match batch.next() {
            Ok(Some(notification)) => deliver(notification.payload(), sink),
            Ok(None) => break,
            Err(error) => {
                tracing::warn!(%error, "the store's listener lost its connection");
                return false;
            }
        }
    }
    drop(batch);
    drop(notifications);
    !client.is_closed()
}

/// Tries to listen again every second until it can, or the store closes (None).
fn reconnect(config: &postgres::Config, closed: &AtomicBool) -> Option<Client> {
    while !closed.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_secs(1));
        match listening_client(config) {
            Ok(client) => return Some(client),
            Err(error) => tracing::warn!(%error, "the store's listener cannot reconnect yet"),
        }
    }
    None
}

/// A notification's payload as events.
fn deliver(payload: &str, sink: &EventSink) {
    match payload.split_once(':') {
        None if payload == "queued" => sink(JobEvent::Queued),
        Some(("ended", id)) => sink(JobEvent::Ended(id.to_owned())),
        Some(("cancel", id)) => sink(JobEvent::Cancel(id.to_owned())),
        Some(("deleted", id)) => {
            sink(JobEvent::Cancel(id.to_owned()));
            sink(JobEvent::Ended(id.to_owned()));
        }
        _ => tracing::debug!(payload, "unknown store notification ignored"),
    }
}
