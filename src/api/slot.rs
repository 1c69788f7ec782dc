//! A `/v1/*` request's place under the service's concurrency bound (`--max-concurrent-requests`),
//! taken by the middleware and given up early by a handler that waits.

use std::sync::{Arc, Mutex};

use axum::extract::Request;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

use super::error::{ApiError, Code};

/// A `/v1/*` request's place under the concurrency bound, which a handler may give up early:
/// a `?wait=` gives it up before it waits, so that waiting clients do not hold the places that
/// requests doing work need.
///
/// This is why the bound is not tower's `ConcurrencyLimitLayer` (with `LoadShedLayer`): a
/// tower layer holds its permit until the response is done, and cannot let it go mid-request.
#[derive(Clone)]
pub(super) struct RequestSlot(Arc<Mutex<Option<OwnedSemaphorePermit>>>);

impl RequestSlot {
    /// Gives the place back; the request goes on outside the bound.
    pub(super) fn release(&self) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take();
    }
}

/// Answers `/v1/*` requests over the concurrency bound with 503 rather than queueing them.
pub(super) async fn bound_concurrency(
    in_flight: Arc<Semaphore>,
    mut request: Request,
    next: Next,
) -> Response {
    if !request.uri().path().starts_with("/v1/") {
        return next.run(request).await;
    }
    match in_flight.try_acquire_owned() {
        Ok(permit) => {
            let slot = RequestSlot(Arc::new(Mutex::new(Some(permit))));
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
