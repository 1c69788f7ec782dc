//! Request bodies under the service's bounds: each body counted against the in-flight budget
//! (`--body-bytes-in-flight`) by the bytes that have arrived, and closed with 408 when it
//! stalls, sending nothing for `--body-read-timeout` between chunks.
//!
//! So a body that declares much and sends little holds little, and one that sends nothing
//! holds its slot for the read timeout at most, not for the whole request timeout.

use std::future::Future;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::Request;
use axum::http::{HeaderValue, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use http_body::{Frame, SizeHint};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};

use super::error::{ApiError, Code};

/// Why a body was cut off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub(super) enum BodyCut {
    /// Nothing arrived for the read timeout.
    #[error("the request body sent nothing for {0:?} (--body-read-timeout)")]
    Stalled(Duration),
    /// The bodies in flight hold the whole budget.
    #[error(
        "the service is receiving as many request body bytes as it holds at once (--body-bytes-in-flight)"
    )]
    OverBudget,
}

impl BodyCut {
    /// The answer to a request whose body was cut off.
    pub(super) fn answer(self) -> ApiError {
        match self {
            Self::Stalled(_) => ApiError::new(Code::Timeout, self.to_string()),
            Self::OverBudget => ApiError::unavailable(Code::TooManyRequests, self.to_string(), 1),
        }
    }

    /// The cut anywhere in an error's chain of sources.
    pub(super) fn in_chain(error: &(dyn std::error::Error + 'static)) -> Option<Self> {
        let mut next = Some(error);
        while let Some(error) = next {
            if let Some(cut) = error.downcast_ref::<Self>() {
                return Some(*cut);
            }
            next = error.source();
        }
        None
    }
}

/// The bytes of request bodies in flight, counted in KiB.
#[derive(Clone)]
pub(super) struct BodyBudget {
    budget: Arc<Semaphore>,
    read_timeout: Duration,
}

impl BodyBudget {
    /// A budget of `bytes`, at least one body of `largest` bytes; bodies that send nothing for
    /// `read_timeout` are cut off.
    pub(super) fn new(bytes: usize, largest: usize, read_timeout: Duration) -> Self {
        Self {
            budget: Arc::new(Semaphore::new(kib(bytes.max(largest)) as usize)),
            read_timeout,
        }
    }
}

fn kib(bytes: usize) -> u32 {
    u32::try_from(bytes.div_ceil(1024)).unwrap_or(u32::MAX)
}

/// What a metered body holds of the budget, and how it ended; shared with the middleware,
/// which keeps the bytes counted until the request is answered.
#[derive(Default)]
struct Held {
    permit: Option<OwnedSemaphorePermit>,
    bytes: usize,
    cut: Option<BodyCut>,
}

/// A body that takes budget as its bytes arrive and fails when it stalls.
struct MeteredBody {
    inner: Body,
    budget: Arc<Semaphore>,
    held: Arc<Mutex<Held>>,
    read_timeout: Duration,
    /// Armed at the first poll and reset at each chunk.
    timer: Option<Pin<Box<Sleep>>>,
}

impl MeteredBody {
    fn cut(&self, cut: BodyCut) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        lock(&self.held).cut = Some(cut);
        Poll::Ready(Some(Err(axum::Error::new(cut))))
    }

    /// Counts `bytes` more against the budget; false when they do not fit.
    fn charge(&self, bytes: usize) -> bool {
        let mut held = lock(&self.held);
        let before = kib(held.bytes);
        held.bytes += bytes;
        let more = kib(held.bytes) - before;
        if more == 0 {
            return true;
        }
        match self.budget.clone().try_acquire_many_owned(more) {
            Ok(permit) => {
                match held.permit.as_mut() {
                    Some(kept) => kept.merge(permit),
                    None => held.permit = Some(permit),
                }
                true
            }
            Err(_) => false,
        }
    }
}

fn lock(held: &Mutex<Held>) -> std::sync::MutexGuard<'_, Held> {
    held.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl http_body::Body for MeteredBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let this = &mut *self;
        let deadline = Instant::now() + this.read_timeout;
        let timer = this
            .timer
            .get_or_insert_with(|| Box::pin(tokio::time::sleep_until(deadline)));
        match Pin::new(&mut this.inner).poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                timer.as_mut().reset(deadline);
                let bytes = frame.data_ref().map_or(0, Bytes::len);
                if !this.charge(bytes) {
                    return this.cut(BodyCut::OverBudget);
                }
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Ready(other) => Poll::Ready(other),
            Poll::Pending => {
                if timer.as_mut().poll(cx).is_ready() {
                    let stall = this.read_timeout;
                    return this.cut(BodyCut::Stalled(stall));
                }
                Poll::Pending
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// Meters every request body against the budget and the read timeout, and keeps the bytes
/// counted until the request is answered. A request whose body was cut off is answered as
/// the cut says (408 for a stall, 503 over the budget) and its connection closed.
pub(super) async fn bound_bodies(budget: BodyBudget, request: Request, next: Next) -> Response {
    let held = Arc::new(Mutex::new(Held::default()));
    let request = request.map(|inner| {
        Body::new(MeteredBody {
            inner,
            budget: budget.budget.clone(),
            held: held.clone(),
            read_timeout: budget.read_timeout,
            timer: None,
        })
    });
    let mut response = next.run(request).await;
    let cut = lock(&held).cut;
    if let Some(cut) = cut {
        // Whatever the handler made of its failed read, the cut is the answer.
        response = cut.answer().into_response();
        response
            .headers_mut()
            .insert(header::CONNECTION, HeaderValue::from_static("close"));
    }
    drop(held);
    response
}
