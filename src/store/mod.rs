//! The database under the jobs and the machines: one store per backend, [`SqliteStore`] (the
//! embedded default for one replica) and [`PgStore`] (PostgreSQL, shared by replicas), each
//! with its one list of migrations carrying every table (jobs, waveforms, machines,
//! measurements). The tables' queries are their owners': `jobs` implements its
//! [`crate::jobs::JobStore`] and `machines` its [`crate::machines::MachineStore`] on these
//! stores. Calls are blocking; the service makes them on the blocking pool.
//!
//! What the backends share is here too: [`StoreError`] (the databases' errors as messages),
//! the clock stored times are read on ([`now`]), waveforms as bytes.

mod keys;
mod postgres;
mod sqlite;

pub use keys::{KEY_LIFETIME_SECONDS, KeyClaim, KeyStore, KeyedRequest};

pub use postgres::{PG_SCHEMA_VERSION, PgStore};
pub use sqlite::{MACHINE_SCHEMA, SCHEMA_VERSION, SqliteStore};

/// The idempotency keys' table ([`KeyStore`]), the same SQL on both backends (schema version 5).
const KEYS_SCHEMA: &str = "
CREATE TABLE idempotency_keys (
    scope text NOT NULL,
    client_key text NOT NULL,
    fingerprint text NOT NULL,
    resource text NOT NULL,
    created_at double precision NOT NULL,
    PRIMARY KEY (scope, client_key)
);
CREATE INDEX idempotency_keys_by_time ON idempotency_keys (created_at);
";

/// Schema version 6, the same SQL on both backends: a key's row is its request's claim, on
/// every replica over the store. `holder` and `claimed_at` while a request with the key runs,
/// `completed_at` once its resource is stored. A key kept by version 5 has neither: it is
/// free, and the request that takes it finds its resource by id if it was stored.
const KEY_CLAIMS_SCHEMA: &str = "
ALTER TABLE idempotency_keys ADD COLUMN holder text;
ALTER TABLE idempotency_keys ADD COLUMN claimed_at double precision;
ALTER TABLE idempotency_keys ADD COLUMN completed_at double precision;
";

/// Why the store failed. The databases' own errors are turned into their messages here, at
/// the boundary: nothing above the store sees rusqlite's or the PostgreSQL client's types.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// SQLite refused or failed a call (a full disk, a locked or damaged file), as it said.
    #[error("job store: {0}")]
    Sqlite(String),
    /// PostgreSQL refused or failed a call, or no connection came from the pool in time (the
    /// database is down or every connection busy), with its causes.
    #[error("job store (PostgreSQL): {0}")]
    Postgres(String),
    /// The database cannot serve this build (a newer schema, say).
    #[error("job store: {0}")]
    Incompatible(String),
    /// A stored row that does not decode, naming it (`job <id>`, `machine <id>`), or a damaged
    /// database file.
    #[error("store: unreadable: {0}")]
    Corrupt(String),
    /// A write that would break a uniqueness rule (a machine's name).
    #[error("{0}")]
    Conflict(String),
}

/// A stored value of `row` (`job <id>`, say) that does not decode, as [`StoreError::Corrupt`].
pub(crate) fn corrupt(row: impl std::fmt::Display, error: impl std::fmt::Display) -> StoreError {
    StoreError::Corrupt(format!("{row}: {error}"))
}

/// An error and its causes, `: `-separated (the PostgreSQL client keeps the reason a
/// connection failed, "connection refused" or "password authentication failed", in the
/// cause, not in its own message).
pub(crate) fn with_causes(error: &dyn std::error::Error) -> String {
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

/// Seconds since the Unix epoch, now: the clock of every stored time.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A count or limit as PostgreSQL's bigint (and SQLite's integer): beyond i64 it is clamped.
pub(crate) fn bigint(value: u64) -> i64 {
    i64::try_from(value).unwrap_or(i64::MAX)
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
