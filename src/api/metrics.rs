//! Request metrics through the `metrics` crate and its Prometheus exporter, plus the job
//! figures rendered at scrape time.

use std::fmt::Write;
use std::sync::OnceLock;
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

use crate::jobs::{JobRunner, JobState};

/// Requests answered, by route and status.
pub const REQUESTS: &str = "rotordiag_http_requests_total";
/// Request latency, by route and status, s.
pub const LATENCY: &str = "rotordiag_http_request_duration_seconds";
/// Jobs in the store, by state.
pub const JOBS: &str = "rotordiag_jobs";
/// Jobs waiting for a run permit.
pub const QUEUE_DEPTH: &str = "rotordiag_queue_depth";
/// Jobs running.
pub const RUNNING: &str = "rotordiag_jobs_running";
/// Seconds of machine time simulated by jobs that succeeded since start.
pub const SIMULATED_SECONDS: &str = "rotordiag_simulated_seconds_total";

const LATENCY_BUCKETS: [f64; 12] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0,
];

/// The process-wide exporter (one recorder per process, however many servers run in it).
fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        PrometheusBuilder::new()
            .set_buckets_for_metric(Matcher::Full(LATENCY.to_owned()), &LATENCY_BUCKETS)
            .expect("buckets are not empty")
            .install_recorder()
            .expect("the Prometheus recorder is installed once")
    })
}

/// Counts and times each request by its route template and status.
pub async fn track(request: Request, next: Next) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_owned(), |p| p.as_str().to_owned());
    let method = request.method().as_str().to_owned();
    let started = Instant::now();
    let response = next.run(request).await;
    let labels = [
        ("method", method),
        ("route", route),
        ("status", response.status().as_u16().to_string()),
    ];
    handle();
    metrics::counter!(REQUESTS, &labels).increment(1);
    metrics::histogram!(LATENCY, &labels).record(started.elapsed().as_secs_f64());
    response
}

/// The exposition text: request metrics, then the job figures.
pub fn render(counts: &[(JobState, u64)], runner: &JobRunner) -> String {
    let mut text = handle().render();
    let _ = writeln!(
        text,
        "# HELP {JOBS} Jobs in the store, by state.\n# TYPE {JOBS} gauge"
    );
    for (state, count) in counts {
        let _ = writeln!(text, "{JOBS}{{state=\"{}\"}} {count}", state.as_str());
    }
    let _ = writeln!(
        text,
        "# HELP {QUEUE_DEPTH} Jobs waiting to run.\n# TYPE {QUEUE_DEPTH} gauge\n{QUEUE_DEPTH} {}",
        runner.queue_depth()
    );
    let _ = writeln!(
        text,
        "# HELP {RUNNING} Jobs running.\n# TYPE {RUNNING} gauge\n{RUNNING} {}",
        runner.running()
    );
    let _ = writeln!(
        text,
        "# HELP {SIMULATED_SECONDS} Seconds of machine time simulated by jobs that succeeded since start.\n# TYPE {SIMULATED_SECONDS} counter\n{SIMULATED_SECONDS} {}",
        runner.simulated_seconds()
    );
    text
}
