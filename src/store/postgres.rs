//! The shared store: a PostgreSQL database, its pool of connections, its tables and their
//! migrations (applied under an advisory lock, so that replicas starting together migrate
//! once).

use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use postgres::{Client, NoTls};
use r2d2_postgres::PostgresConnectionManager;
use r2d2_postgres::r2d2::{Pool, PooledConnection};

use super::{StoreError, with_causes};

impl From<postgres::Error> for StoreError {
    fn from(error: postgres::Error) -> Self {
        Self::Postgres(with_causes(&error))
    }
}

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
/// Version 5 is the idempotency keys ([`super::KeyStore`]), 6 their claims.
const MIGRATIONS: [&str; 6] = [
    JOBS_SCHEMA,
    MACHINE_SCHEMA,
    LZ4_SCHEMA,
    MACHINE_VERSION_SCHEMA,
    super::KEYS_SCHEMA,
    super::KEY_CLAIMS_SCHEMA,
];

/// The schema version this build writes.
pub const PG_SCHEMA_VERSION: i32 = MIGRATIONS.len() as i32;

/// Connections each replica keeps at most.
const POOL_SIZE: u32 = 8;

/// Jobs, machines and measurements in a PostgreSQL database shared by replicas.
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

impl PgStore {
    /// Connects to `url` (a `postgres://` URL), brings the schema to this build's version and
    /// opens the pool. Unreachable servers, refused credentials and a schema newer than this
    /// build are errors that say so.
    pub fn open(url: &str) -> Result<Self, StoreError> {
        let mut config = postgres::Config::from_str(url)
            .map_err(|e| StoreError::Postgres(format!("the database URL is not valid: {e}")))?;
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
            .map_err(|e| StoreError::Postgres(e.to_string()))?;
        Ok(Self {
            pool: Some(pool),
            config,
            closed: Arc::new(AtomicBool::new(false)),
        })
    }

    /// The settings it connects with (the listener's own connection takes them too).
    pub(crate) fn config(&self) -> &postgres::Config {
        &self.config
    }

    /// Set when the store goes, for the threads that live as long as it.
    pub(crate) fn closed(&self) -> Arc<AtomicBool> {
        self.closed.clone()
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
            .map_err(|e| StoreError::Postgres(format!("no database connection within 10 s: {e}")))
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
