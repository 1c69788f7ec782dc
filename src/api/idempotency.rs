//! `Idempotency-Key`: a POST that makes a measurement or a job may carry a key, so that a
//! client that got no answer (a timeout, a dropped connection) can send it again and get the
//! resource the first one made, not a second one.
//!
//! The key is kept in the store ([`crate::store::KeyStore`]) for a day with the request's
//! fingerprint (a SHA-256 of the route and the body as parsed: a multipart body by its parts,
//! so that a new boundary is the same request) and the id of the resource the request makes.
//! The id is chosen before the work. The key's row is the running request's claim, on every
//! replica over the store: a second request with the key while the first runs is 409, and
//! once the first has stored its resource, the second is answered with it. A request that
//! stored nothing gives the key back, so that a retry does the work under the same id; one
//! whose replica died leaves its claim to go stale after the request timeout, when the next
//! request takes it over. The same key with another body is 422 naming the header.

use std::sync::Arc;

use axum::http::{HeaderMap, HeaderName, HeaderValue};
use axum::response::Response;
use sha2::{Digest, Sha256};

use super::AppState;
use super::deadline::Commitment;
use super::error::{ApiError, Code};
use super::extract::off_runtime;
use crate::store::{KEY_LIFETIME_SECONDS, KeyClaim, KeyStore, KeyedRequest, now};

/// The header.
pub const IDEMPOTENCY_KEY: HeaderName = HeaderName::from_static("idempotency-key");

/// The header's description in the document, on every route that takes it.
pub(super) const KEY_PARAMETER: &str = "A key (1 to 255 printable ASCII characters) that makes a retry safe: the same key with the same body within 24 h is answered with the resource the first request made (`Idempotent-Replayed: true`), never a second one, on whichever replica it arrives; while the first request with the key is under way, another is 409 `idempotency_conflict`; the same key with another body is 422 naming `Idempotency-Key`";

/// Longest key taken, bytes.
pub const MAX_KEY_BYTES: usize = 255;

/// Set on an answer that repeats an earlier request's resource.
const REPLAYED: HeaderName = HeaderName::from_static("idempotent-replayed");

/// The request's key: absent, or 1 to [`MAX_KEY_BYTES`] printable ASCII characters (400
/// otherwise).
pub(super) fn key_of(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(value) = headers.get(&IDEMPOTENCY_KEY) else {
        return Ok(None);
    };
    let bytes = value.as_bytes();
    if bytes.is_empty() || bytes.len() > MAX_KEY_BYTES || !bytes.iter().all(u8::is_ascii_graphic) {
        return Err(ApiError::unprocessable(
            format!(
                "Idempotency-Key: 1 to {MAX_KEY_BYTES} printable ASCII characters without spaces, got {} bytes",
                bytes.len()
            ),
        )
        .with_field("Idempotency-Key"));
    }
    Ok(Some(String::from_utf8_lossy(bytes).into_owned()))
}

/// A request's fingerprint: its scope, then named parts of its body, each length-prefixed.
pub(super) struct Fingerprint(Sha256);

impl Fingerprint {
    pub(super) fn new(scope: &str) -> Self {
        let mut fingerprint = Self(Sha256::new());
        fingerprint.add("scope", scope.as_bytes());
        fingerprint
    }

    pub(super) fn add(&mut self, name: &str, bytes: &[u8]) {
        for part in [name.as_bytes(), bytes] {
            self.0.update((part.len() as u64).to_le_bytes());
            self.0.update(part);
        }
    }

    fn finish(self) -> String {
        self.0
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// The id the request's resource gets, and what a key made of it.
#[derive(Debug)]
pub(super) struct ResourceId {
    pub id: String,
    origin: Origin,
    hold: Option<KeyHold>,
}

/// Where a resource id came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    /// No key: a new id.
    Fresh,
    /// The request holds its key's claim; the resource may exist (a claim taken over).
    Claimed,
    /// An earlier request with the key made the resource.
    Completed,
}

impl ResourceId {
    /// Whether a key named the id (then the resource may exist already).
    pub(super) fn keyed(&self) -> bool {
        self.origin != Origin::Fresh
    }

    /// The 409 of a key whose resource was made and is gone since (`what`, say "job").
    pub(super) fn check_not_gone(&self, what: &str) -> Result<(), ApiError> {
        if self.origin != Origin::Completed {
            return Ok(());
        }
        Err(ApiError::new(
            Code::IdempotencyConflict,
            format!(
                "Idempotency-Key: this key made {what} {}, which has been deleted since; a new request needs a new key",
                self.id
            ),
        )
        .with_field("Idempotency-Key"))
    }

    /// The resource is stored: the key names it from now on.
    pub(super) async fn stored(self) {
        if let Some(hold) = self.hold {
            hold.settle(true).await;
        }
    }

    /// The request stored nothing and its work has ended: a retry may do it.
    pub(super) async fn unstored(self) {
        if let Some(hold) = self.hold {
            hold.settle(false).await;
        }
    }
}

/// A request's claim of its key in the store.
#[derive(Clone)]
struct Claim {
    keys: Arc<dyn KeyStore>,
    scope: String,
    key: String,
    /// This request, as the claim's holder.
    holder: String,
}

impl Claim {
    /// Completes the key (`stored`) or gives it back; blocking. A store that fails here is
    /// logged: a stored resource is found by its id all the same, and a claim not given back
    /// goes stale after the request timeout.
    fn settle(&self, stored: bool) {
        let settled = if stored {
            self.keys.complete_key(&self.scope, &self.key, now())
        } else {
            self.keys.release_key(&self.scope, &self.key, &self.holder)
        };
        if let Err(error) = settled {
            tracing::warn!(%error, scope = %self.scope, stored, "settling an idempotency key failed");
        }
    }
}

/// A request's claim, given back when the request ends without settling it, unless it has
/// committed to its write (then the write may still land, and the claim is left to go stale
/// after the request timeout).
struct KeyHold {
    claim: Claim,
    commitment: Commitment,
    settled: bool,
}

impl std::fmt::Debug for KeyHold {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeyHold")
            .field("scope", &self.claim.scope)
            .field("key", &self.claim.key)
            .finish_non_exhaustive()
    }
}

impl KeyHold {
    async fn settle(mut self, stored: bool) {
        self.settled = true;
        let claim = self.claim.clone();
        let _ = tokio::task::spawn_blocking(move || claim.settle(stored)).await;
    }
}

impl Drop for KeyHold {
    fn drop(&mut self) {
        if self.settled || !self.commitment.abandon() {
            return;
        }
        if let Ok(runtime) = tokio::runtime::Handle::try_current() {
            let claim = self.claim.clone();
            runtime.spawn_blocking(move || claim.settle(false));
        }
    }
}

/// The id of the resource a request in `scope` makes: a new one without a key; with a key,
/// the one the key names (new, or an earlier request's with the same fingerprint), held by
/// this request until it settles it ([`ResourceId::stored`], [`ResourceId::unstored`]) or
/// ends; 409 while another request holds the key, 422 when the key came with another request.
pub(super) async fn resource_id(
    state: &AppState,
    scope: String,
    key: Option<String>,
    fingerprint: Fingerprint,
    commitment: &Commitment,
) -> Result<ResourceId, ApiError> {
    let fresh = uuid::Uuid::new_v4().to_string();
    let Some(key) = key else {
        return Ok(ResourceId {
            id: fresh,
            origin: Origin::Fresh,
            hold: None,
        });
    };
    let claim = Claim {
        keys: state.keys.clone(),
        scope,
        key,
        holder: uuid::Uuid::new_v4().to_string(),
    };
    // Held from before the claim: a request dropped while it claims gives back what it got.
    let mut hold = KeyHold {
        claim: claim.clone(),
        commitment: commitment.clone(),
        settled: false,
    };
    let (fingerprint, stale_after) = (fingerprint.finish(), state.config.request_timeout());
    let claimed = off_runtime(move || {
        let request = KeyedRequest {
            scope: &claim.scope,
            key: &claim.key,
            fingerprint: &fingerprint,
            holder: &claim.holder,
        };
        let at = now();
        let stale_before = at - stale_after.as_secs_f64();
        Ok(claim.keys.claim_key(&request, &fresh, at, stale_before)?)
    })
    .await?;
    let (id, origin) = match claimed {
        KeyClaim::Claimed(id) => (id, Origin::Claimed),
        KeyClaim::Completed(id) => (id, Origin::Completed),
        refused => {
            hold.settled = true;
            return Err(key_refusal(&refused));
        }
    };
    hold.settled = origin != Origin::Claimed;
    let hold = (origin == Origin::Claimed).then_some(hold);
    Ok(ResourceId { id, origin, hold })
}

/// The answer to a key another request holds (409), or that came with another request (422).
fn key_refusal(claim: &KeyClaim) -> ApiError {
    let error = if *claim == KeyClaim::UnderWay {
        ApiError::new(
            Code::IdempotencyConflict,
            "Idempotency-Key: a request with this key is still under way; send it again once that one is answered",
        )
    } else {
        ApiError::unprocessable(format!(
            "Idempotency-Key: this key was sent with another request to this route within the last {} hours; a retry must repeat its request exactly, and a new request needs a new key",
            KEY_LIFETIME_SECONDS / 3600.0
        ))
    };
    error.with_field("Idempotency-Key")
}

/// Marks an answer as the replay of an earlier request's.
pub(super) fn replayed(mut response: Response) -> Response {
    response
        .headers_mut()
        .insert(REPLAYED, HeaderValue::from_static("true"));
    response
}
