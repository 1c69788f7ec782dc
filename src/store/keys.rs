//! Idempotency keys: the `Idempotency-Key` a client sent with a POST, kept with the request's
//! fingerprint and the id of the resource it makes, so that a retry finds that resource rather
//! than making a second one.
//!
//! A key's row is also the claim of the request that runs with it, on every replica over the
//! store: claimed (a holder and the time, while the request runs), then completed (the
//! resource is stored) or released (the request stored nothing, so a retry may do the work).
//! A claim older than the request timeout is stale: its request can no longer write, and the
//! next request with the key takes it over.

use super::{PgStore, SqliteStore, StoreError};

/// How long a key is honoured, s: a day (then dropped by the minute's pruning). A retry after
/// that with the same key is a new request.
pub const KEY_LIFETIME_SECONDS: f64 = 86_400.0;

/// A request that sent a key: its route, its key, its fingerprint, and the request itself as
/// the holder of the key's claim (unique to the request: a UUID).
#[derive(Debug, Clone, Copy)]
pub struct KeyedRequest<'a> {
    /// The route (say `POST /v1/simulations`); keys are per scope.
    pub scope: &'a str,
    pub key: &'a str,
    pub fingerprint: &'a str,
    pub holder: &'a str,
}

/// What a key resolves to.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum KeyClaim {
    /// The request holds the key now and makes this resource: the id offered for a new key;
    /// an earlier request's id for a key released (that request stored nothing) or taken over
    /// from a stale claim (the resource may exist then).
    Claimed(String),
    /// Another request with the key is under way (its claim is not stale).
    UnderWay,
    /// An earlier request with the key made this resource.
    Completed(String),
    /// The key was sent before with another request (its fingerprint differs).
    Mismatch,
}

/// Where idempotency keys are kept, beside the resources they name.
pub trait KeyStore: Send + Sync {
    /// Claims `request`'s key: [`KeyClaim::Claimed`] with `id` when the key is new, or with
    /// the earlier id when the key is free (released, or claimed before `stale_before`); the
    /// key's state otherwise. Atomic: of requests racing with one key, one claims it.
    fn claim_key(
        &self,
        request: &KeyedRequest<'_>,
        id: &str,
        now: f64,
        stale_before: f64,
    ) -> Result<KeyClaim, StoreError>;

    /// Marks `key` in `scope` completed: its resource is stored, whoever holds the claim
    /// now. False when it was completed already (or is gone).
    fn complete_key(&self, scope: &str, key: &str, now: f64) -> Result<bool, StoreError>;

    /// Gives back `holder`'s claim of `key` in `scope` (its request stored nothing), unless
    /// another request took it over or it was completed; whether it was given back.
    fn release_key(&self, scope: &str, key: &str, holder: &str) -> Result<bool, StoreError>;

    /// Drops the keys claimed before `before`; how many.
    fn prune_keys(&self, before: f64) -> Result<u64, StoreError>;
}

/// A kept key's row, as a claim reads it.
struct Kept {
    fingerprint: String,
    resource: String,
    holder: Option<String>,
    claimed_at: Option<f64>,
    completed: bool,
}

/// What a claim does with a kept key: answers with its state, or takes it (then writes
/// itself as the holder).
enum Decision {
    Answer(KeyClaim),
    Take(String),
}

fn decide(kept: Kept, fingerprint: &str, stale_before: f64) -> Decision {
    if kept.fingerprint != fingerprint {
        return Decision::Answer(KeyClaim::Mismatch);
    }
    if kept.completed {
        return Decision::Answer(KeyClaim::Completed(kept.resource));
    }
    let held = kept.holder.is_some() && kept.claimed_at.is_some_and(|at| at >= stale_before);
    if held {
        Decision::Answer(KeyClaim::UnderWay)
    } else {
        Decision::Take(kept.resource)
    }
}

const INSERT_CLAIM: &str = "INSERT INTO idempotency_keys
    (scope, client_key, fingerprint, resource, created_at, holder, claimed_at)
    VALUES ($1, $2, $3, $4, $5, $6, $5) ON CONFLICT (scope, client_key) DO NOTHING";

const SELECT_KEPT: &str = "SELECT fingerprint, resource, holder, claimed_at,
    completed_at IS NOT NULL FROM idempotency_keys WHERE scope = $1 AND client_key = $2";

const TAKE_CLAIM: &str = "UPDATE idempotency_keys SET holder = $3, claimed_at = $4
    WHERE scope = $1 AND client_key = $2";

const COMPLETE: &str = "UPDATE idempotency_keys SET completed_at = $3, holder = NULL,
    claimed_at = NULL WHERE scope = $1 AND client_key = $2 AND completed_at IS NULL";

const RELEASE: &str = "UPDATE idempotency_keys SET holder = NULL, claimed_at = NULL
    WHERE scope = $1 AND client_key = $2 AND holder = $3 AND completed_at IS NULL";

const PRUNE: &str = "DELETE FROM idempotency_keys WHERE created_at < $1";

/// A statement above as SQLite numbers its parameters (`?1`): SQLite takes `$1` as a name,
/// numbered in the order the names first appear.
fn numbered(sql: &str) -> String {
    sql.replace('$', "?")
}

impl KeyStore for SqliteStore {
    fn claim_key(
        &self,
        request: &KeyedRequest<'_>,
        id: &str,
        now: f64,
        stale_before: f64,
    ) -> Result<KeyClaim, StoreError> {
        let (scope, key) = (request.scope, request.key);
        let (fingerprint, holder) = (request.fingerprint, request.holder);
        self.with(|c| {
            // The insert comes first, so the transaction holds the write lock from its start:
            // another connection's claim of the key waits for this one.
            let transaction = c.unchecked_transaction()?;
            let inserted = transaction.execute(
                &numbered(INSERT_CLAIM),
                rusqlite::params![scope, key, fingerprint, id, now, holder],
            )?;
            if inserted == 1 {
                transaction.commit()?;
                return Ok(KeyClaim::Claimed(id.to_owned()));
            }
            let kept = transaction.query_row(
                &numbered(SELECT_KEPT),
                rusqlite::params![scope, key],
                |r| {
                    Ok(Kept {
                        fingerprint: r.get(0)?,
                        resource: r.get(1)?,
                        holder: r.get(2)?,
                        claimed_at: r.get(3)?,
                        completed: r.get(4)?,
                    })
                },
            )?;
            let claim = match decide(kept, fingerprint, stale_before) {
                Decision::Answer(claim) => claim,
                Decision::Take(resource) => {
                    transaction.execute(
                        &numbered(TAKE_CLAIM),
                        rusqlite::params![scope, key, holder, now],
                    )?;
                    KeyClaim::Claimed(resource)
                }
            };
            transaction.commit()?;
            Ok(claim)
        })
    }

    fn complete_key(&self, scope: &str, key: &str, now: f64) -> Result<bool, StoreError> {
        self.with(|c| Ok(c.execute(&numbered(COMPLETE), rusqlite::params![scope, key, now])? == 1))
    }

    fn release_key(&self, scope: &str, key: &str, holder: &str) -> Result<bool, StoreError> {
        let params = rusqlite::params![scope, key, holder];
        self.with(|c| Ok(c.execute(&numbered(RELEASE), params)? == 1))
    }

    fn prune_keys(&self, before: f64) -> Result<u64, StoreError> {
        self.with(|c| Ok(c.execute(&numbered(PRUNE), rusqlite::params![before])? as u64))
    }
}

impl KeyStore for PgStore {
    fn claim_key(
        &self,
        request: &KeyedRequest<'_>,
        id: &str,
        now: f64,
        stale_before: f64,
    ) -> Result<KeyClaim, StoreError> {
        let (scope, key) = (request.scope, request.key);
        let (fingerprint, holder) = (request.fingerprint, request.holder);
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let inserted = transaction.execute(
            INSERT_CLAIM,
            &[&scope, &key, &fingerprint, &id, &now, &holder],
        )?;
        if inserted == 1 {
            transaction.commit()?;
            return Ok(KeyClaim::Claimed(id.to_owned()));
        }
        // Locked until the transaction ends: of two claims that both find the key free, the
        // second reads it again once the first has taken it.
        let locked = format!("{SELECT_KEPT} FOR UPDATE");
        let Some(row) = transaction.query_opt(&locked, &[&scope, &key])? else {
            // Pruned between the insert and the read (a day old): the retry finds it new.
            return Ok(KeyClaim::UnderWay);
        };
        let kept = Kept {
            fingerprint: row.get(0),
            resource: row.get(1),
            holder: row.get(2),
            claimed_at: row.get(3),
            completed: row.get(4),
        };
        let claim = match decide(kept, fingerprint, stale_before) {
            Decision::Answer(claim) => claim,
            Decision::Take(resource) => {
                transaction.execute(TAKE_CLAIM, &[&scope, &key, &holder, &now])?;
                KeyClaim::Claimed(resource)
            }
        };
        transaction.commit()?;
        Ok(claim)
    }

    fn complete_key(&self, scope: &str, key: &str, now: f64) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        Ok(client.execute(COMPLETE, &[&scope, &key, &now])? == 1)
    }

    fn release_key(&self, scope: &str, key: &str, holder: &str) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        Ok(client.execute(RELEASE, &[&scope, &key, &holder])? == 1)
    }

    fn prune_keys(&self, before: f64) -> Result<u64, StoreError> {
        let mut client = self.connection()?;
        Ok(client.execute(PRUNE, &[&before])?)
    }
}
