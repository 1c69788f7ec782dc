//! The multipart handler of `POST /v1/diagnoses` on arbitrary bodies, through the real
//! router: every answer is a 4xx problem or a 200, never a 5xx or a panic.
#![no_main]

use std::sync::{Arc, LazyLock};

use axum::body::Body;
use axum::http::Request;
use libfuzzer_sys::fuzz_target;
use rotordiag::api::{AppState, ServiceConfig, router};
use rotordiag::jobs::{JobRunner, Retention, RunnerConfig};
use rotordiag::store::SqliteStore;
use tower::ServiceExt;

static RUNTIME: LazyLock<tokio::runtime::Runtime> = LazyLock::new(|| {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a runtime")
});

static APP: LazyLock<axum::Router> = LazyLock::new(|| {
    let folder = std::env::temp_dir().join(format!("rotordiag-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&folder).expect("a scratch folder");
    let database = folder.join("jobs.db");
    let config = ServiceConfig::new("127.0.0.1:0".parse().unwrap(), &database);
    let store = Arc::new(SqliteStore::open(&database).expect("a store"));
    let runner = JobRunner::new(
        store.clone(),
        RunnerConfig {
            max_running: 1,
            queue_capacity: 1,
            max_attempts: 1,
            retention: Retention::DEFAULT,
            max_job_time: std::time::Duration::from_secs(60),
            max_result_bytes: 1 << 30,
            lease: RunnerConfig::LEASE,
            poll_interval: RunnerConfig::POLL_INTERVAL,
        },
        "fuzz".to_owned(),
    );
    let _guard = RUNTIME.enter();
    router(AppState::new(runner, store.clone(), store, config)).expect("a router")
});

fuzz_target!(|body: &[u8]| {
    let request = Request::post("/v1/diagnoses")
        .header("content-type", "multipart/form-data; boundary=X")
        .body(Body::from(body.to_vec()))
        .expect("a request");
    let response = RUNTIME.block_on(APP.clone().oneshot(request)).expect("an answer");
    assert!(!response.status().is_server_error(), "{}", response.status());
});
