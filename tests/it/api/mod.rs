//! The HTTP service, started for real on port 0 and driven with reqwest.

mod access;
mod bounds;
mod cascades;
mod contract;
mod diagnoses;
mod errors;
mod faults;
mod hostile;
mod idempotency;
pub(crate) mod machines;
mod requests;
mod runups;
mod schema;
mod schema_rules;
mod simulations;
mod stiffness;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use rotordiag::api::{RunningServer, ServiceConfig, start};
use serde_json::{Value, json};

/// A server on its own database in a fresh folder, which goes when the server does.
pub struct TestServer {
    pub server: Option<RunningServer>,
    pub base: String,
    pub client: reqwest::Client,
    pub folder: PathBuf,
}

/// A fresh folder under the temp dir.
pub fn folder(name: &str) -> PathBuf {
    let folder = std::env::temp_dir().join(format!(
        "rotordiag-api-{}-{name}-{}",
        std::process::id(),
        uuid_like()
    ));
    std::fs::create_dir_all(&folder).unwrap();
    folder
}

fn uuid_like() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos()
}

/// The default settings on port 0 with the database in `folder`: an SQLite file there, or,
/// with `ROTORDIAG_TEST_STORE=postgres`, a database of the test cluster named after it (the
/// same for a server restarted on the same folder).
pub fn config(folder: &std::path::Path) -> ServiceConfig {
    let listen = "127.0.0.1:0".parse().unwrap();
    if std::env::var("ROTORDIAG_TEST_STORE").as_deref() == Ok("postgres") {
        let name = folder.file_name().unwrap().to_string_lossy();
        let cluster = crate::pg::cluster().expect("ROTORDIAG_TEST_STORE=postgres needs PostgreSQL");
        return ServiceConfig::new(listen, cluster.database(&name));
    }
    ServiceConfig::new(listen, folder.join("jobs.db"))
}

impl TestServer {
    pub async fn start(name: &str, configure: impl FnOnce(&mut ServiceConfig)) -> Self {
        let folder = folder(name);
        let mut settings = config(&folder);
        configure(&mut settings);
        Self::on(folder, settings).await
    }

    pub async fn on(folder: PathBuf, settings: ServiceConfig) -> Self {
        let server = start(settings).await.expect("the server starts");
        Self {
            base: format!("http://{}", server.address),
            server: Some(server),
            client: reqwest::Client::new(),
            folder,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn get(&self, path: &str) -> (reqwest::StatusCode, Value) {
        let response = self.client.get(self.url(path)).send().await.unwrap();
        let status = response.status();
        (status, response.json().await.unwrap_or(Value::Null))
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .unwrap()
    }

    /// The `/metrics` exposition text.
    pub async fn metrics(&self) -> String {
        let response = self.client.get(self.url("/metrics")).send().await.unwrap();
        response.text().await.unwrap()
    }

    pub async fn delete(&self, path: &str) -> reqwest::Response {
        self.client.delete(self.url(path)).send().await.unwrap()
    }

    /// `POST /v1/jobs/{id}/cancel`.
    pub async fn cancel(&self, id: &str) -> reqwest::Response {
        let url = self.url(&format!("/v1/jobs/{id}/cancel"));
        self.client.post(url).send().await.unwrap()
    }

    /// Polls a job until `done` holds, failing with what it last saw after `limit`.
    pub async fn wait_for_job(
        &self,
        id: &str,
        limit: Duration,
        done: impl Fn(&Value) -> bool,
    ) -> Value {
        let started = Instant::now();
        loop {
            let (status, job) = self.get(&format!("/v1/jobs/{id}")).await;
            assert_eq!(status, 200, "{job}");
            if done(&job) {
                return job;
            }
            let ended =
                ["succeeded", "failed", "cancelled"].contains(&job["state"].as_str().unwrap());
            assert!(!ended, "job {id} ended without getting there: {job}");
            assert!(
                started.elapsed() < limit,
                "job {id} never got there; last seen: {job}"
            );
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
    }

    pub async fn stop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().await.expect("the server stops");
        }
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.folder).ok();
    }
}

/// A simulation of the preset at the paper's point, `simulated` seconds in all.
pub fn simulation(simulated: f64) -> Value {
    serde_json::json!({
        "preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": simulated - 1.0,
        "record_time": 1.0,
        "channels": [{"node": 7, "direction": "y"}],
    })
}

/// Simulated seconds of a job a test needs still running while it acts (cancels, deletes,
/// restarts, kills): about ten seconds of wall time on a quiet machine, and a test that acts
/// cancels it long before. Shorter jobs ended before their tests acted once the engine got
/// faster.
pub const LONG_JOB_SECONDS: f64 = 600.0;

/// A simulation that runs for [`LONG_JOB_SECONDS`].
pub fn long_simulation() -> Value {
    simulation(LONG_JOB_SECONDS)
}

/// Settings that admit [`long_simulation`] (the default limit is 60 simulated seconds).
pub fn admit_long_jobs(settings: &mut ServiceConfig) {
    settings.max_simulated_seconds = LONG_JOB_SECONDS;
}

/// Submits a simulation and returns the job.
pub async fn submit(server: &TestServer, body: &Value) -> Value {
    let response = server.post_json("/v1/simulations", body).await;
    assert_eq!(response.status(), 202);
    response.json().await.unwrap()
}

/// Submits a simulation with `?wait=30` and returns the job as it ended.
pub async fn run_to_end(server: &TestServer, body: &Value) -> Value {
    let response = server.post_json("/v1/simulations?wait=30", body).await;
    assert_eq!(response.status(), 200);
    response.json().await.unwrap()
}

/// One channel's samples of a succeeded simulation job, as `GET .../waveforms/{channel}`
/// serves them (little-endian f64).
pub async fn waveform(server: &TestServer, job: &Value, channel: usize) -> Vec<f64> {
    let href = job["waveforms"][channel]["href"]
        .as_str()
        .unwrap_or_else(|| panic!("the job lists no waveform {channel}: {job}"));
    let response = server.client.get(server.url(href)).send().await.unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(
        response.headers()["content-type"],
        "application/octet-stream"
    );
    let bytes = response.bytes().await.unwrap();
    bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

pub fn is_state(state: &'static str) -> impl Fn(&Value) -> bool {
    move |job| job["state"] == state
}

#[tokio::test]
async fn health_readiness_metrics_and_docs_answer() {
    let mut server = TestServer::start("health", |_| {}).await;
    assert_eq!(
        server.get("/healthz").await,
        (reqwest::StatusCode::OK, serde_json::json!({"status": "ok"}))
    );
    let (status, ready) = server.get("/readyz").await;
    assert_eq!(status, 200);
    assert_eq!(ready["status"], "ready");
    let metrics = server.metrics().await;
    for name in [
        "rotordiag_http_requests_total",
        "rotordiag_http_request_duration_seconds_bucket",
        "rotordiag_jobs{state=\"queued\"}",
        "rotordiag_queue_depth",
        "rotordiag_simulated_seconds_total",
    ] {
        assert!(metrics.contains(name), "{name} missing from:\n{metrics}");
    }
    let docs = server
        .client
        .get(server.url("/docs/"))
        .send()
        .await
        .unwrap();
    assert_eq!(docs.status(), 200);
    assert!(
        docs.text().await.unwrap().contains("swagger"),
        "the API page is served"
    );
    let (status, spec) = server.get("/openapi.json").await;
    assert_eq!(status, 200);
    assert_eq!(spec["openapi"], "3.1.0");
    server.stop().await;
}

#[test]
fn the_checked_in_openapi_document_is_current() {
    let current = rotordiag::api::openapi_json();
    let checked_in =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json"))
            .expect("openapi/openapi.json exists");
    assert!(
        current == checked_in,
        "openapi/openapi.json is stale: run `cargo run -- openapi openapi/openapi.json`"
    );
}

#[tokio::test]
async fn responses_carry_a_request_id() {
    let mut server = TestServer::start("request-id", |_| {}).await;
    let response = server
        .client
        .get(server.url("/healthz"))
        .send()
        .await
        .unwrap();
    let id = response
        .headers()
        .get("x-request-id")
        .expect("an id")
        .to_str()
        .unwrap()
        .to_owned();
    assert_eq!(id.len(), 36);
    let given = server
        .client
        .get(server.url("/healthz"))
        .header("x-request-id", "abc-123")
        .send()
        .await
        .unwrap();
    assert_eq!(given.headers()["x-request-id"], "abc-123");
    server.stop().await;
}

#[test]
fn inline_variants_are_named_components() {
    let document: Value = serde_json::from_str(&rotordiag::api::openapi_json()).unwrap();
    let schemas = &document["components"]["schemas"];
    let support: Vec<&str> = schemas["Support"]["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|variant| variant["$ref"].as_str().unwrap())
        .collect();
    assert_eq!(
        support,
        [
            "#/components/schemas/SupportNode",
            "#/components/schemas/SupportPedestal",
            "#/components/schemas/SupportGround"
        ]
    );
    assert_eq!(schemas["SupportGround"]["enum"], json!(["ground"]));
    assert_eq!(
        schemas["BearingKindLinear"]["properties"]["type"]["enum"],
        json!(["linear"])
    );
}
