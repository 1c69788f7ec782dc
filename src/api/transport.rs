//! The connections under the router: accepted up to `--max-connections`, each served by
//! hyper's HTTP/1.1 with its header-read timeout, and closed gracefully on shutdown.
//!
//! hyper starts the header-read timeout whenever a connection waits for a request: when it
//! opens, and again after every answer on a kept-alive connection. So the one setting bounds
//! both a client that sends half a header and a connection left idle after a reply.

use std::convert::Infallible;
use std::future::Future;
use std::pin::pin;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::response::IntoResponse;
use hyper::body::Incoming;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tower::ServiceExt;

use super::error::{ApiError, Code};

/// The address a request's connection comes from, set on each request.
#[derive(Debug, Clone, Copy)]
pub(super) struct PeerAddress(pub std::net::SocketAddr);

/// How connections are bounded.
#[derive(Debug, Clone, Copy)]
pub(super) struct ConnectionLimits {
    /// Time a connection may take to send a request's header, counted from when it opens or
    /// from the previous answer (so also the keep-alive idle timeout).
    pub header_read_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
    /// Time open connections get to finish on shutdown.
    pub shutdown_grace: Duration,
}

/// Connections over the limit that are still answered with a 503 (and closed) at once; past
/// these, a connection over the limit is closed unanswered.
const OVERFLOW_ANSWERS: usize = 64;

/// File descriptors kept beside the connections: the database, the listener, logs, threads.
const SPARE_DESCRIPTORS: u64 = 256;

/// Raises the open-file limit to fit `wanted` connections, as far as the hard limit allows,
/// and returns how many connections fit.
pub(super) fn fit_open_files(wanted: usize) -> usize {
    let needed = wanted as u64 + OVERFLOW_ANSWERS as u64 + SPARE_DESCRIPTORS;
    match rlimit::increase_nofile_limit(needed) {
        Ok(limit) if limit >= needed => wanted,
        Ok(limit) => {
            let fits = limit.saturating_sub(OVERFLOW_ANSWERS as u64 + SPARE_DESCRIPTORS) as usize;
            tracing::warn!(
                wanted,
                fits,
                open_file_limit = limit,
                "the open-file limit holds fewer connections than --max-connections; serving at most what fits"
            );
            fits.max(1)
        }
        Err(error) => {
            tracing::warn!(%error, "the open-file limit could not be read or raised");
            wanted
        }
    }
}

/// Serves `app` on `listener` until `shutdown`, then lets open connections finish within the
/// grace.
pub(super) async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    shutdown: impl Future<Output = ()>,
) {
    let connections = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let overflow = Arc::new(Semaphore::new(OVERFLOW_ANSWERS));
    let graceful = GracefulShutdown::new();
    let mut shutdown = pin!(shutdown);
    loop {
        let stream = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(error) => {
                    // Out of descriptors, say: wait a little rather than spin.
                    tracing::warn!(%error, "accepting a connection failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let (stream, peer) = stream;
        let _ = stream.set_nodelay(true);
        match connections.clone().try_acquire_owned() {
            Ok(permit) => serve_connection(stream, peer, &app, limits, &graceful, permit),
            Err(_) => match overflow.clone().try_acquire_owned() {
                Ok(permit) => refuse_connection(stream, limits, permit),
                Err(_) => drop(stream),
            },
        }
    }
    drop(listener);
    if tokio::time::timeout(limits.shutdown_grace, graceful.shutdown())
        .await
        .is_err()
    {
        tracing::warn!("connections still open after the shutdown grace are dropped");
    }
}

fn http1_builder(limits: ConnectionLimits) -> http1::Builder {
    let mut builder = http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout);
    builder
}

/// Serves one connection with the router; the permit goes when the connection does.
fn serve_connection(
    stream: TcpStream,
    peer: std::net::SocketAddr,
    app: &Router,
    limits: ConnectionLimits,
    graceful: &GracefulShutdown,
    permit: OwnedSemaphorePermit,
) {
    let service = app
        .clone()
        .map_request(move |request: axum::http::Request<Incoming>| {
            let mut request = request.map(Body::new);
            request.extensions_mut().insert(PeerAddress(peer));
            request
        });
    let connection = http1_builder(limits)
        .serve_connection(TokioIo::new(stream), TowerToHyperService::new(service));
    let connection = graceful.watch(connection);
    tokio::spawn(async move {
        if let Err(error) = connection.await {
            tracing::debug!(%error, "connection ended with an error");
        }
        drop(permit);
    });
}

/// Answers a connection over the limit with one 503 and closes it.
fn refuse_connection(stream: TcpStream, limits: ConnectionLimits, permit: OwnedSemaphorePermit) {
    let mut builder = http1_builder(limits);
    builder.keep_alive(false);
    let answer = hyper::service::service_fn(|_request| async {
        Ok::<_, Infallible>(
            ApiError::unavailable(
                Code::TooManyRequests,
                "the service holds as many connections as it takes (--max-connections)",
                1,
            )
            .into_response(),
        )
    });
    let connection = builder.serve_connection(TokioIo::new(stream), answer);
    tokio::spawn(async move {
        let _ = tokio::time::timeout(limits.header_read_timeout, connection).await;
        drop(permit);
    });
}
