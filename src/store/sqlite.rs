//! The embedded store: one SQLite file in WAL mode, its tables and their migrations.

use std::path::Path;
use std::sync::Mutex;

use rusqlite::Connection;

use super::StoreError;

impl From<rusqlite::Error> for StoreError {
    fn from(error: rusqlite::Error) -> Self {
        Self::Sqlite(error.to_string())
    }
}

/// Jobs, machines and measurements in an SQLite file, in WAL mode.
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
const MACHINE_INTEGRITY_SCHEMA: &str = "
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

/// The migrations in order: the database's `user_version` is how many it has had. Version 5
/// is the idempotency keys ([`super::KeyStore`]), 6 their claims.
const MIGRATIONS: [&str; 6] = [
    JOBS_SCHEMA,
    MACHINE_SCHEMA,
    QUEUE_SCHEMA,
    MACHINE_INTEGRITY_SCHEMA,
    super::KEYS_SCHEMA,
    super::KEY_CLAIMS_SCHEMA,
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

/// The first bytes of every SQLite database file.
const SQLITE_HEADER: &[u8; 16] = b"SQLite format 3\0";

/// What is at a database path before it is opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Found {
    /// Nothing: a new database is made.
    Nothing,
    /// A zero-length file.
    Empty,
    /// An SQLite database, this service's or not.
    Sqlite,
}

/// What is at `path`; a file that is not SQLite is refused, with or without `create`.
fn found_at(path: &Path) -> Result<Found, StoreError> {
    let Ok(metadata) = std::fs::metadata(path) else {
        return Ok(Found::Nothing);
    };
    if metadata.len() == 0 {
        return Ok(Found::Empty);
    }
    let mut header = [0u8; 16];
    let read = std::fs::File::open(path)
        .and_then(|mut file| std::io::Read::read_exact(&mut file, &mut header));
    if read.is_err() || &header != SQLITE_HEADER {
        return Err(StoreError::Incompatible(format!(
            "{} is not an SQLite database; give another --database path (this one is left as it is)",
            path.display()
        )));
    }
    Ok(Found::Sqlite)
}

/// Whether the database holds this service's tables: a schema version, or the jobs table of
/// a database made before versions were counted.
fn is_ours(connection: &Connection) -> Result<bool, StoreError> {
    let version: i64 = connection.query_row("PRAGMA user_version", [], |r| r.get(0))?;
    let jobs: i64 = connection.query_row(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'jobs'",
        [],
        |r| r.get(0),
    )?;
    Ok(version > 0 || jobs > 0)
}

/// Refuses a zero-length file, or an SQLite database another program made, unless `create`.
fn check_found(found: Found, connection: &Connection, path: &Path) -> Result<(), StoreError> {
    let what = match found {
        Found::Nothing => return Ok(()),
        Found::Empty => "is an empty file",
        Found::Sqlite if is_ours(connection)? => return Ok(()),
        Found::Sqlite => "is an SQLite database without this service's tables",
    };
    Err(StoreError::Incompatible(format!(
        "{} {what}, not a rotordiag database (a truncated or wrong file?); give --create-database to make a new database in it",
        path.display()
    )))
}

impl SqliteStore {
    /// Opens the database at `path`, or creates it where there is no file. A zero-length file
    /// or an SQLite database without this service's tables is refused ([`Self::open_or_create`]).
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        Self::open_or_create(path, false)
    }

    /// Opens the database at `path`, or creates it: where there is no file; and, with
    /// `create`, in a zero-length file or an SQLite database without this service's tables. A
    /// file that is not SQLite is always refused.
    pub fn open_or_create(path: &Path, create: bool) -> Result<Self, StoreError> {
        let found = found_at(path)?;
        let connection = Connection::open(path)?;
        if !create {
            check_found(found, &connection, path)?;
        }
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
