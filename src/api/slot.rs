//! A `/v1/*` request's place under the service's concurrency bound (`--max-concurrent-requests`),
//! taken by the middleware and given up early by a handler that waits.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::net::IpAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use axum::extract::Request;
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

use super::error::{ApiError, Code};
use super::transport::PeerAddress;

/// A `/v1/*` request's place under the concurrency bound, which a handler may give up early:
/// a `?wait=` gives it up before it waits, so that waiting clients do not hold the places that
/// requests doing work need.
///
/// This is why the bound is not tower's `ConcurrencyLimitLayer` (with `LoadShedLayer`): a
/// tower layer holds its permit until the response is done, and cannot let it go mid-request.
#[derive(Clone)]
pub(super) struct RequestSlot(Arc<Mutex<Option<Place>>>);

/// A place: the permit, and the client's share it counts against.
struct Place {
    _permit: OwnedSemaphorePermit,
    _share: Option<Share>,
}

impl RequestSlot {
    /// Gives the place back; the request goes on outside the bound.
    pub(super) fn release(&self) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take();
    }
}

/// Who a request comes from, for its share of the places: with auth on, its bearer token
/// (hashed: the table keeps no token; a token that is not one of the service's is refused
/// at once by the auth layer), else the address it connects from. With auth off a token
/// says nothing (anyone can send a new one), so the address decides.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum Client {
    Token(u64),
    Address(IpAddr),
}

impl Client {
    fn of(request: &Request, tokens: bool) -> Option<Self> {
        if let Some(token) = request
            .headers()
            .get(header::AUTHORIZATION)
            .filter(|_| tokens)
        {
            let mut hasher = std::collections::hash_map::DefaultHasher::new();
            token.as_bytes().hash(&mut hasher);
            return Some(Self::Token(hasher.finish()));
        }
        let peer = request.extensions().get::<PeerAddress>()?;
        Some(Self::Address(peer.0.ip()))
    }
}

/// The `/v1/*` places: as many as `--max-concurrent-requests`, of which one client (one token,
/// or one address) holds at most `per_client` (`--max-requests-per-client`).
pub(super) struct Places {
    permits: Arc<Semaphore>,
    per_client: usize,
    held: Mutex<HashMap<Client, usize>>,
    /// Whether auth is on (then a client is its token).
    tokens: bool,
}

/// One client's count of one place, given back when the place goes.
struct Share {
    places: Arc<Places>,
    client: Client,
}

impl Drop for Share {
    fn drop(&mut self) {
        let mut held = self.places.held.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(count) = held.get_mut(&self.client) {
            *count -= 1;
            if *count == 0 {
                held.remove(&self.client);
            }
        }
    }
}

impl Places {
    pub(super) fn new(total: usize, per_client: usize, tokens: bool) -> Arc<Self> {
        let total = total.max(1);
        Arc::new(Self {
            permits: Arc::new(Semaphore::new(total)),
            per_client: per_client.clamp(1, total),
            held: Mutex::new(HashMap::new()),
            tokens,
        })
    }

    /// One more place for `client`, unless it holds its share already.
    fn share(self: &Arc<Self>, client: Option<Client>) -> Result<Option<Share>, usize> {
        let Some(client) = client else {
            return Ok(None);
        };
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        let count = held.entry(client.clone()).or_insert(0);
        if *count >= self.per_client {
            return Err(*count);
        }
        *count += 1;
        Ok(Some(Share {
            places: self.clone(),
            client,
        }))
    }
}

/// Answers `/v1/*` requests over the concurrency bound, or over their client's share of it,
/// with 503 rather than queueing them.
pub(super) async fn bound_concurrency(
    places: Arc<Places>,
    mut request: Request,
    next: Next,
) -> Response {
    if !request.uri().path().starts_with("/v1/") {
        return next.run(request).await;
    }
    let share = match places.share(Client::of(&request, places.tokens)) {
        Ok(share) => share,
        Err(held) => {
            return ApiError::unavailable(
                Code::TooManyRequests,
                format!(
                    "this client (its token, or its address) holds {held} of the service's places for requests, its share (--max-requests-per-client)"
                ),
                1,
            )
            .into_response();
        }
    };
    match places.permits.clone().try_acquire_owned() {
        Ok(permit) => {
            let place = Place {
                _permit: permit,
                _share: share,
            };
            let slot = RequestSlot(Arc::new(Mutex::new(Some(place))));
            request.extensions_mut().insert(slot.clone());
            let response = next.run(request).await;
            slot.release();
            response
        }
        Err(_) => ApiError::unavailable(
            Code::TooManyRequests,
            "the service is handling as many requests as it takes at once",
            1,
        )
        .into_response(),
    }
}

/// The permits that bound measurement diagnoses (as many at once as jobs run), and how many
/// diagnoses run. A diagnosis moves its permit into the blocking task that does the work, so
/// the permit goes when the work ends, not when the request does (at a timeout, or when its
/// client goes).
pub struct DiagnosisPermits {
    permits: Arc<Semaphore>,
    running: AtomicUsize,
    peak: AtomicUsize,
}

/// A diagnosis's permit; dropped when the diagnosis ends.
pub struct DiagnosisPermit {
    _permit: OwnedSemaphorePermit,
}

/// A diagnosis under way, counted while it lives.
pub struct Running<'a>(&'a DiagnosisPermits);

impl Drop for Running<'_> {
    fn drop(&mut self) {
        self.0.running.fetch_sub(1, Ordering::AcqRel);
    }
}

impl DiagnosisPermits {
    /// `count` permits (at least one).
    pub fn new(count: usize) -> Self {
        Self {
            permits: Arc::new(Semaphore::new(count.max(1))),
            running: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
        }
    }

    /// Waits for a permit.
    pub async fn acquire(&self) -> Result<DiagnosisPermit, ApiError> {
        let permit = self
            .permits
            .clone()
            .acquire_owned()
            .await
            .map_err(ApiError::internal)?;
        Ok(DiagnosisPermit { _permit: permit })
    }

    /// Counts a diagnosis under way (the work itself calls it, holding its permit).
    pub fn running(&self, _permit: &DiagnosisPermit) -> Running<'_> {
        let now = self.running.fetch_add(1, Ordering::AcqRel) + 1;
        self.peak.fetch_max(now, Ordering::AcqRel);
        Running(self)
    }

    /// Diagnoses under way now, and the most at once since the start.
    pub fn counts(&self) -> (usize, usize) {
        (
            self.running.load(Ordering::Acquire),
            self.peak.load(Ordering::Acquire),
        )
    }
}
