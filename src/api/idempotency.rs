//! `Idempotency-Key`: a POST that makes a measurement or a job may carry a key, so that a
//! client that got no answer (a timeout, a dropped connection) can send it again and get the
//! resource the first one made, not a second one.
//!
//! The key is kept in the store ([`crate::store::KeyStore`]) for a day with the request's
//! fingerprint (a SHA-256 of the route and the body as parsed: a multipart body by its parts,
//! so that a new boundary is the same request) and the id of the resource the request makes.
//! The id is chosen before the work, so a retry with the same key and body finds the resource
//! by its id (and is answered with it), or, when the first request stored nothing, does the
//! work again under the same id. Two requests racing with one key cannot both store: the
//! resource's id is unique, and on one replica a second request with a key whose first is
//! still under way is 409. The same key with another body is 422 naming the header.

use std::collections::HashSet;
use std::sync::Mutex;

use axum::http::{HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::Response;
use sha2::{Digest, Sha256};

use super::AppState;
use super::error::ApiError;
use super::extract::off_runtime;
use crate::store::{KEY_LIFETIME_SECONDS, KeyClaim, now};

/// The header.
pub const IDEMPOTENCY_KEY: HeaderName = HeaderName::from_static("idempotency-key");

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

/// The id the request's resource gets, and whether a key named it (then it may exist already).
/// A keyed id is held while its request runs: a second request with the key meanwhile is 409.
#[derive(Debug)]
pub(super) struct ResourceId {
    pub id: String,
    pub keyed: bool,
    _held: Option<Held>,
}

/// The ids of keyed requests under way on this replica. The store's writes make a second
/// resource with one id impossible; this keeps two requests from doing the work (or, for a
/// job, its store's upsert from writing the job over) at once.
static UNDER_WAY: std::sync::LazyLock<Mutex<HashSet<String>>> =
    std::sync::LazyLock::new(|| Mutex::new(HashSet::new()));

/// A keyed id under way, given back when its request ends.
#[derive(Debug)]
struct Held(String);

impl Held {
    fn take(id: &str) -> Option<Self> {
        let mut under_way = UNDER_WAY.lock().unwrap_or_else(|e| e.into_inner());
        under_way.insert(id.to_owned()).then(|| Self(id.to_owned()))
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        let mut under_way = UNDER_WAY.lock().unwrap_or_else(|e| e.into_inner());
        under_way.remove(&self.0);
    }
}

/// The id of the resource a request in `scope` makes: a new one without a key; with a key,
/// the one the key names (new, or an earlier request's with the same fingerprint), or 422
/// when the key came with another request.
pub(super) async fn resource_id(
    state: &AppState,
    scope: String,
    key: Option<String>,
    fingerprint: Fingerprint,
) -> Result<ResourceId, ApiError> {
    let fresh = uuid::Uuid::new_v4().to_string();
    let Some(key) = key else {
        return Ok(ResourceId {
            id: fresh,
            keyed: false,
            _held: None,
        });
    };
    let keys = state.keys.clone();
    let fingerprint = fingerprint.finish();
    let claim =
        off_runtime(move || Ok(keys.claim_key(&scope, &key, &fingerprint, &fresh, now())?)).await?;
    match claim {
        KeyClaim::Resource(id) => match Held::take(&id) {
            Some(held) => Ok(ResourceId {
                id,
                keyed: true,
                _held: Some(held),
            }),
            None => Err(ApiError::refused(
                StatusCode::CONFLICT,
                "Idempotency-Key: a request with this key is still under way; send it again once that one is answered",
            )
            .with_field("Idempotency-Key")),
        },
        _ => Err(ApiError::unprocessable(format!(
            "Idempotency-Key: this key was sent with another request to this route within the last {} hours; a retry must repeat its request exactly, and a new request needs a new key",
            KEY_LIFETIME_SECONDS / 3600.0
        ))
        .with_field("Idempotency-Key")),
    }
}

/// Marks an answer as the replay of an earlier request's.
pub(super) fn replayed(mut response: Response) -> Response {
    response
        .headers_mut()
        .insert(REPLAYED, HeaderValue::from_static("true"));
    response
}
