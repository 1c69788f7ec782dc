//! The request timeout, and the one point at which a request commits to a write.
//!
//! A request that is answered 408, or whose client goes away, must have stored nothing. Work
//! that writes runs on the blocking pool, which a timeout cannot stop, so the timeout and the
//! write meet at a [`Commitment`]: the work calls [`Commitment::commit`] right before it writes
//! and writes only if that succeeds; the timeout answers 408 only if it can abandon the request
//! first. Whichever comes first wins: a request past its commit is answered with its outcome
//! however long the write takes (a store write is bounded by the store's own timeouts), and a
//! request abandoned at its deadline, or dropped because its client went, never writes.
//!
//! This is why the timeout is not tower-http's `TimeoutLayer`: that one answers 408 at the
//! deadline whatever the work has done by then.

use std::pin::pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant};

use axum::extract::Request;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::error::{ApiError, Code};

const PENDING: u8 = 0;
const COMMITTED: u8 = 1;
const ABANDONED: u8 = 2;

/// A request's commitment to write: pending, then committed by its work or abandoned by its
/// deadline (or its client), never both.
#[derive(Clone, Debug)]
pub struct Commitment {
    state: Arc<AtomicU8>,
    deadline: Instant,
}

impl Commitment {
    fn new(deadline: Instant) -> Self {
        Self {
            state: Arc::new(AtomicU8::new(PENDING)),
            deadline,
        }
    }

    /// A commitment without a deadline (a request outside the middleware): always commits.
    pub fn unbounded() -> Self {
        Self::new(Instant::now() + Duration::from_secs(86_400 * 365))
    }

    /// Commits the request to its write: true when it will be answered with the outcome (and
    /// so may write), false when it was abandoned (and must not).
    pub fn commit(&self) -> bool {
        match self
            .state
            .compare_exchange(PENDING, COMMITTED, Ordering::AcqRel, Ordering::Acquire)
        {
            Ok(_) => true,
            Err(state) => state == COMMITTED,
        }
    }

    /// Abandons the request unless it has committed: true when it is abandoned.
    pub(super) fn abandon(&self) -> bool {
        match self
            .state
            .compare_exchange(PENDING, ABANDONED, Ordering::AcqRel, Ordering::Acquire)
        {
            Ok(_) => true,
            Err(state) => state == ABANDONED,
        }
    }

    /// Time left before the deadline.
    pub fn remaining(&self) -> Duration {
        self.deadline.saturating_duration_since(Instant::now())
    }
}

/// Abandons a request whose future is dropped (its client went, or the server stops) before
/// it committed.
struct AbandonOnDrop(Commitment);

impl Drop for AbandonOnDrop {
    fn drop(&mut self) {
        self.0.abandon();
    }
}

/// The abandoned answer of a request that hit its deadline before it committed.
pub(super) fn timed_out() -> Response {
    ApiError::new(
        Code::Timeout,
        "the request took longer than the service's timeout (--request-timeout); nothing was stored",
    )
    .into_response()
}

/// Answers 408 to a request still pending at `timeout`; a committed one is answered with its
/// outcome.
pub(super) async fn bound_time(timeout: Duration, mut request: Request, next: Next) -> Response {
    let commitment = Commitment::new(Instant::now() + timeout);
    request.extensions_mut().insert(commitment.clone());
    let _guard = AbandonOnDrop(commitment.clone());
    let mut work = pin!(next.run(request));
    tokio::select! {
        response = &mut work => response,
        () = tokio::time::sleep(timeout) => {
            if commitment.abandon() {
                timed_out()
            } else {
                work.await
            }
        }
    }
}
