//! Idempotency keys: the `Idempotency-Key` a client sent with a POST, kept with the request's
//! fingerprint and the id of the resource it made, so that a retry finds that resource rather
//! than making a second one. The resource's own uniqueness (its id) does the rest: two requests
//! that race with one key write one row, and the second finds it.

use super::{PgStore, SqliteStore, StoreError};

/// How long a key is honoured, s: a day (then dropped by the minute's pruning). A retry after
/// that with the same key is a new request.
pub const KEY_LIFETIME_SECONDS: f64 = 86_400.0;

/// What a key resolves to.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum KeyClaim {
    /// The key names this resource: new (the id offered), or kept from an earlier request
    /// with the same fingerprint.
    Resource(String),
    /// The key was sent before with another request (its fingerprint differs).
    Mismatch,
}

/// Where idempotency keys are kept, beside the resources they name.
pub trait KeyStore: Send + Sync {
    /// The resource `key` names in `scope` (a route, say `POST /v1/simulations`): `id` when
    /// the key is new, the earlier id when it was sent before with the same `fingerprint`,
    /// [`KeyClaim::Mismatch`] when with another. Atomic: of two claims racing with one key,
    /// both get the same answer.
    fn claim_key(
        &self,
        scope: &str,
        key: &str,
        fingerprint: &str,
        id: &str,
        now: f64,
    ) -> Result<KeyClaim, StoreError>;

    /// Drops the keys claimed before `before`; how many.
    fn prune_keys(&self, before: f64) -> Result<u64, StoreError>;
}

fn claimed(fingerprint: &str, kept: (String, String)) -> KeyClaim {
    let (kept_fingerprint, resource) = kept;
    if kept_fingerprint == fingerprint {
        KeyClaim::Resource(resource)
    } else {
        KeyClaim::Mismatch
    }
}

impl KeyStore for SqliteStore {
    fn claim_key(
        &self,
        scope: &str,
        key: &str,
        fingerprint: &str,
        id: &str,
        now: f64,
    ) -> Result<KeyClaim, StoreError> {
        self.with(|c| {
            c.execute(
                "INSERT INTO idempotency_keys (scope, client_key, fingerprint, resource, created_at)
                 VALUES (?1, ?2, ?3, ?4, ?5) ON CONFLICT (scope, client_key) DO NOTHING",
                rusqlite::params![scope, key, fingerprint, id, now],
            )?;
            let kept = c.query_row(
                "SELECT fingerprint, resource FROM idempotency_keys WHERE scope = ?1 AND client_key = ?2",
                rusqlite::params![scope, key],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )?;
            Ok(claimed(fingerprint, kept))
        })
    }

    fn prune_keys(&self, before: f64) -> Result<u64, StoreError> {
        self.with(|c| {
            let removed = c.execute(
                "DELETE FROM idempotency_keys WHERE created_at < ?1",
                rusqlite::params![before],
            )?;
            Ok(removed as u64)
        })
    }
}

impl KeyStore for PgStore {
    fn claim_key(
        &self,
        scope: &str,
        key: &str,
        fingerprint: &str,
        id: &str,
        now: f64,
    ) -> Result<KeyClaim, StoreError> {
        let mut client = self.connection()?;
        client.execute(
            "INSERT INTO idempotency_keys (scope, client_key, fingerprint, resource, created_at)
             VALUES ($1, $2, $3, $4, $5) ON CONFLICT (scope, client_key) DO NOTHING",
            &[&scope, &key, &fingerprint, &id, &now],
        )?;
        let row = client.query_one(
            "SELECT fingerprint, resource FROM idempotency_keys WHERE scope = $1 AND client_key = $2",
            &[&scope, &key],
        )?;
        Ok(claimed(fingerprint, (row.get(0), row.get(1))))
    }

    fn prune_keys(&self, before: f64) -> Result<u64, StoreError> {
        let mut client = self.connection()?;
        Ok(client.execute(
            "DELETE FROM idempotency_keys WHERE created_at < $1",
            &[&before],
        )?)
    }
}
