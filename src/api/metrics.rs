//! Request metrics through the `metrics` crate and its Prometheus exporter, plus the job
//! figures rendered at scrape time.

use std::fmt::Write;
use std::sync::OnceLock;
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

use crate::diagnosis::Reading;
use crate::jobs::{JobRunner, JobState};
use crate::machines::{StoredMeasurement, verdict_figures};
use crate::signal::LineKind;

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

/// The exposition text: request metrics, the job figures, then each machine's sensors.
pub fn render(
    counts: &[(JobState, u64)],
    runner: &JobRunner,
    machines: &[SensorFigures],
) -> String {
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
        "# HELP {QUEUE_DEPTH} Jobs waiting to run, in the whole store.\n# TYPE {QUEUE_DEPTH} gauge\n{QUEUE_DEPTH} {}",
        counts
            .iter()
            .find(|(state, _)| *state == JobState::Queued)
            .map_or(0, |(_, n)| *n)
    );
    let _ = writeln!(
        text,
        "# HELP {RUNNING} Jobs running on this replica.\n# TYPE {RUNNING} gauge\n{RUNNING} {}",
        runner.running()
    );
    let _ = writeln!(
        text,
        "# HELP {SIMULATED_SECONDS} Seconds of machine time simulated by jobs that succeeded since start.\n# TYPE {SIMULATED_SECONDS} counter\n{SIMULATED_SECONDS} {}",
        runner.simulated_seconds()
    );
    render_machines(&mut text, machines);
    text
}

/// Measurement diagnoses under way on this replica, and the most at once since its start
/// (never more than the jobs that run at once, `--max-running`).
pub fn render_diagnoses(text: &mut String, (running, peak): (usize, usize)) {
    let _ = writeln!(
        text,
        "# HELP {DIAGNOSES} Measurement diagnoses under way on this replica.\n# TYPE {DIAGNOSES} gauge\n{DIAGNOSES} {running}\n# HELP {DIAGNOSES_PEAK} The most measurement diagnoses under way at once since the start.\n# TYPE {DIAGNOSES_PEAK} gauge\n{DIAGNOSES_PEAK} {peak}"
    );
}

/// Measurement diagnoses under way.
pub const DIAGNOSES: &str = "rotordiag_measurement_diagnoses_running";
/// The most at once since the start.
pub const DIAGNOSES_PEAK: &str = "rotordiag_measurement_diagnoses_running_peak";

/// The latest rub probability of each machine's sensor.
pub const MACHINE_RUB_PROBABILITY: &str = "rotordiag_machine_rub_probability";
/// The latest estimated contact fraction.
pub const MACHINE_CONTACT_FRACTION: &str = "rotordiag_machine_contact_fraction";
/// The latest verdict: 0 healthy, 1 marginal, 2 rub.
pub const MACHINE_VERDICT: &str = "rotordiag_machine_verdict";
/// The sequential test over the latest measurements: 0 healthy, 1 marginal, 2 rub.
pub const MACHINE_EVIDENCE: &str = "rotordiag_machine_evidence";
/// How many measurements the sequential test's reading took.
pub const MACHINE_EVIDENCE_MEASUREMENTS: &str = "rotordiag_machine_evidence_measurements";
/// When the latest measurement was taken, s since the Unix epoch.
pub const MACHINE_LAST_MEASUREMENT: &str = "rotordiag_machine_last_measurement_timestamp_seconds";
/// The latest spectrum's strongest mixed lines, m.
pub const MACHINE_MIXED_LINE: &str = "rotordiag_machine_mixed_line_amplitude_metres";
/// Mixed lines exported per sensor.
pub const MIXED_LINES_EXPORTED: usize = 6;

/// One sensor's latest figures, as /metrics exports them.
#[derive(Debug, Clone)]
pub struct SensorFigures {
    pub machine: String,
    pub sensor: String,
    pub taken_at: f64,
    pub probability: Option<f64>,
    pub contact_fraction: Option<f64>,
    pub reading: Reading,
    /// The strongest mixed lines: label and amplitude, m.
    pub mixed_lines: Vec<(String, f64)>,
    /// The sequential test over the latest measurements at the latest's operating point.
    pub evidence: Option<crate::assessment::SequentialReading>,
}

impl SensorFigures {
    /// The figures of the latest measurement `m` of `machine`.
    pub fn of(
        machine: &str,
        m: &StoredMeasurement,
        evidence: Option<crate::assessment::SequentialReading>,
    ) -> Self {
        let (probability, contact_fraction) = verdict_figures(&m.report);
        let mut mixed: Vec<(String, f64)> = m
            .report
            .peaks
            .iter()
            .filter(|p| p.kind == LineKind::Mixed)
            .map(|p| (p.label.clone(), p.amplitude))
            .collect();
        mixed.sort_by(|a, b| b.1.total_cmp(&a.1));
        mixed.truncate(MIXED_LINES_EXPORTED);
        Self {
            machine: machine.to_owned(),
            sensor: m.sensor.clone(),
            taken_at: m.taken_at,
            probability,
            contact_fraction,
            reading: m.report.verdict.reading,
            mixed_lines: mixed,
            evidence,
        }
    }
}

/// A label value escaped as the exposition format wants it.
fn label(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// A gauge's name, help and value for a sensor.
type Gauge = (
    &'static str,
    &'static str,
    fn(&SensorFigures) -> Option<f64>,
);

/// The machine gauges: one series per machine and sensor (per line for the mixed lines), so
/// their number is bounded by `--max-machines`; a deleted machine's series go with it.
fn render_machines(text: &mut String, machines: &[SensorFigures]) {
    let gauges: [Gauge; 6] = [
        (
            MACHINE_RUB_PROBABILITY,
            "The latest measurement's model-based probability of rub, 0 to 1.",
            |f| f.probability,
        ),
        (
            MACHINE_CONTACT_FRACTION,
            "The latest measurement's estimated fraction of time in contact, 0 to 1.",
            |f| f.contact_fraction,
        ),
        (
            MACHINE_VERDICT,
            "The latest verdict: 0 healthy, 1 marginal, 2 rub, -1 unlike the model.",
            |f| {
                Some(match f.reading {
                    Reading::Healthy => 0.0,
                    Reading::Marginal => 1.0,
                    Reading::Rub => 2.0,
                    Reading::UnlikeModel => -1.0,
                })
            },
        ),
        (
            MACHINE_EVIDENCE,
            "The sequential test over the latest measurements at one operating point (1% false alarms per ten healthy measurements): 0 healthy, 1 marginal, 2 rub.",
            |f| {
                f.evidence.as_ref().map(|e| match e.reading {
                    Reading::Rub => 2.0,
                    Reading::Healthy => 0.0,
                    _ => 1.0,
                })
            },
        ),
        (
            MACHINE_EVIDENCE_MEASUREMENTS,
            "How many of the latest measurements the sequential test judged together.",
            |f| f.evidence.as_ref().map(|e| e.measurements as f64),
        ),
        (
            MACHINE_LAST_MEASUREMENT,
            "When the latest measurement was taken, s since the Unix epoch.",
            |f| Some(f.taken_at),
        ),
    ];
    for (name, help, value) in gauges {
        let _ = writeln!(text, "# HELP {name} {help}\n# TYPE {name} gauge");
        for figures in machines {
            if let Some(v) = value(figures) {
                let _ = writeln!(
                    text,
                    "{name}{{machine=\"{}\",sensor=\"{}\"}} {v}",
                    label(&figures.machine),
                    label(&figures.sensor)
                );
            }
        }
    }
    let _ = writeln!(
        text,
        "# HELP {MACHINE_MIXED_LINE} The latest spectrum's strongest mixed lines m·N1 + n·N2, m.\n# TYPE {MACHINE_MIXED_LINE} gauge"
    );
    for figures in machines {
        for (line, amplitude) in &figures.mixed_lines {
            let _ = writeln!(
                text,
                "{MACHINE_MIXED_LINE}{{machine=\"{}\",sensor=\"{}\",line=\"{}\"}} {amplitude}",
                label(&figures.machine),
                label(&figures.sensor),
                label(line)
            );
        }
    }
}
