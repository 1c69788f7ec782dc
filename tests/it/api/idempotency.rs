//! Issue 31, part 3: an `Idempotency-Key` held across replicas. Two instances of the service
//! over one store (an SQLite file, or with `ROTORDIAG_TEST_STORE=postgres` one PostgreSQL
//! database), each with its own store object, runner and permits, as replicas have: a keyed
//! measurement still under way on one is 409 on the other, and replayed there once answered;
//! a keyed request that timed out gives its key back for the other to run.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rotordiag::api::{AppState, Database, ServiceConfig, router};
use rotordiag::jobs::{JobRunner, JobStore, Retention, RunnerConfig};
use rotordiag::machines::MachineStore;
use rotordiag::store::{KeyStore, PgStore, SqliteStore};
use serde_json::Value;

use super::machines::{drawn_rig, machine_body, measurement, record};

/// One instance of the service on a port of its own.
struct Instance {
    state: AppState,
    base: String,
    client: reqwest::Client,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Instance {
    fn drop(&mut self) {
        self.task.abort();
    }
}

type Stores = (Arc<dyn JobStore>, Arc<dyn MachineStore>, Arc<dyn KeyStore>);

fn stores<S: JobStore + MachineStore + KeyStore + 'static>(store: S) -> Stores {
    let store = Arc::new(store);
    (store.clone(), store.clone(), store)
}

/// Starts an instance over `settings`' database, with a store object of its own.
async fn instance(settings: &ServiceConfig, name: &str) -> Instance {
    let database = settings.store().unwrap();
    let (jobs, machines, keys) = tokio::task::spawn_blocking(move || match database {
        Database::Sqlite(path) => stores(SqliteStore::open(&path).unwrap()),
        Database::Postgres(url) => stores(PgStore::open(&url).unwrap()),
    })
    .await
    .unwrap();
    let runner = JobRunner::new(
        jobs,
        RunnerConfig {
            max_running: settings.max_running(),
            queue_capacity: settings.queue_capacity,
            max_attempts: 1,
            retention: Retention::DEFAULT,
            max_job_time: Duration::from_secs(60),
            max_result_bytes: 1 << 30,
            lease: RunnerConfig::LEASE,
            poll_interval: RunnerConfig::POLL_INTERVAL,
        },
        name.to_owned(),
    );
    let state = AppState::new(runner, machines, keys, settings.clone());
    let app = router(state.clone()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let task = tokio::spawn(async move {
        axum::serve(listener, app).await.unwrap();
    });
    Instance {
        state,
        base,
        client: reqwest::Client::new(),
        task,
    }
}

impl Instance {
    async fn post(&self, path: &str, body: &Value, key: Option<&str>) -> reqwest::Response {
        let request = self.client.post(format!("{}{path}", self.base)).json(body);
        let request = match key {
            Some(key) => request.header("idempotency-key", key),
            None => request,
        };
        request.send().await.unwrap()
    }

    async fn get(&self, path: &str) -> Value {
        let response = self.client.get(format!("{}{path}", self.base)).send().await;
        response.unwrap().json().await.unwrap()
    }
}

/// The key's row as the test reads it straight from the database: whether a request holds
/// it, and whether it is completed; None while there is none.
fn key_row(database: &Database, key: &str) -> Option<(bool, bool)> {
    const SQL: &str = "SELECT holder IS NOT NULL, completed_at IS NOT NULL FROM idempotency_keys WHERE client_key = ";
    match database {
        Database::Sqlite(path) => {
            let connection = rusqlite::Connection::open(path).unwrap();
            let mut query = connection.prepare(&format!("{SQL}?1")).unwrap();
            let mut rows = query
                .query_map([key], |r| Ok((r.get(0)?, r.get(1)?)))
                .unwrap();
            rows.next().map(Result::unwrap)
        }
        Database::Postgres(url) => crate::pg::off_runtime(|| {
            let mut client = postgres::Client::connect(url, postgres::NoTls).unwrap();
            let row = client.query_opt(&format!("{SQL}$1"), &[&key]).unwrap();
            row.map(|r| (r.get(0), r.get(1)))
        }),
    }
}

/// Waits until the key's row is as `wanted`.
async fn until_key(database: &Database, key: &str, wanted: Option<(bool, bool)>) {
    let started = Instant::now();
    loop {
        let database = database.clone();
        let found = {
            let key = key.to_owned();
            tokio::task::spawn_blocking(move || key_row(&database, &key))
                .await
                .unwrap()
        };
        if found == wanted {
            return;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "key {key}: {found:?}, never {wanted:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A machine made on `instance`; its measurements' path.
async fn machine(instance: &Instance, name: &str) -> String {
    let response = instance
        .post("/v1/machines", &machine_body(name), None)
        .await;
    assert_eq!(response.status(), 201);
    let machine: Value = response.json().await.unwrap();
    format!(
        "/v1/machines/{}/measurements",
        machine["id"].as_str().unwrap()
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_keyed_measurement_under_way_on_one_replica_is_409_on_another_then_replayed() {
    let folder = super::folder("key-replicas");
    let mut settings = super::config(&folder);
    settings.max_running = Some(1);
    // The key's claims are tested, not the verdict: a small population.
    settings.population_rigs = 8;
    let database = settings.store().unwrap();
    let a = instance(&settings, "a").await;
    let b = instance(&settings, "b").await;
    let path = machine(&a, "key-replicas").await;
    let (samples, _) = record(&drawn_rig(7), 2000.0, 1);
    let body = measurement(&samples, 2000.0, "2026-12-22T09:00:00Z");

    // Replica a's only diagnosis permit is taken: its keyed request claims the key, then
    // waits for the permit, under way for as long as the test holds it.
    let permit = a.state.diagnoses.acquire().await.unwrap();
    let first = {
        let request = a
            .client
            .post(format!("{}{path}", a.base))
            .header("idempotency-key", "across-1")
            .json(&body);
        tokio::spawn(async move { request.send().await.unwrap() })
    };
    until_key(&database, "across-1", Some((true, false))).await;
    let meanwhile = b.post(&path, &body, Some("across-1")).await;
    let problem = super::errors::problem(meanwhile, 409).await;
    assert_eq!(problem["code"], "idempotency_conflict", "{problem}");
    assert_eq!(problem["field"], "Idempotency-Key", "{problem}");
    // Another body with the key is refused as ever, while the first runs.
    let mut other = body.clone();
    other["taken_at"] = "2026-12-22T10:00:00Z".into();
    let mismatch = b.post(&path, &other, Some("across-1")).await;
    assert_eq!(mismatch.status(), 422);

    drop(permit);
    let first = first.await.unwrap();
    assert_eq!(first.status(), 201);
    let first: Value = first.json().await.unwrap();
    let again = b.post(&path, &body, Some("across-1")).await;
    assert_eq!(again.status(), 201);
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    let page = b.get(&format!("{path}?limit=1000")).await;
    assert_eq!(page["measurements"].as_array().unwrap().len(), 1, "{page}");
    drop((a, b));
    std::fs::remove_dir_all(&folder).ok();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_keyed_request_that_timed_out_gives_its_key_to_a_retry_on_another_replica() {
    let folder = super::folder("key-released");
    let mut settings = super::config(&folder);
    settings.max_running = Some(1);
    // The key's release is tested, not the verdict: a small population.
    settings.population_rigs = 8;
    let database = settings.store().unwrap();
    let b = instance(&settings, "b").await;
    settings.request_timeout = 1.0;
    let a = instance(&settings, "a").await;
    let path = machine(&b, "key-released").await;
    let (samples, _) = record(&drawn_rig(8), 2000.0, 2);
    let body = measurement(&samples, 2000.0, "2026-12-22T09:00:00Z");

    // Held at a's permit past its 1 s timeout: 408, stored nothing, and the key given back.
    let permit = a.state.diagnoses.acquire().await.unwrap();
    let timed_out = a.post(&path, &body, Some("released-1")).await;
    assert_eq!(timed_out.status(), 408);
    until_key(&database, "released-1", Some((false, false))).await;
    drop(permit);
    let retry = b.post(&path, &body, Some("released-1")).await;
    assert_eq!(retry.status(), 201);
    assert!(retry.headers().get("idempotent-replayed").is_none());
    until_key(&database, "released-1", Some((false, true))).await;
    let page = b.get(&format!("{path}?limit=1000")).await;
    assert_eq!(page["measurements"].as_array().unwrap().len(), 1, "{page}");
    drop((a, b));
    std::fs::remove_dir_all(&folder).ok();
}

/// A key whose job was made and then deleted is 409, not the job made again.
#[tokio::test]
async fn a_key_whose_job_was_deleted_is_409_not_a_new_job() {
    let mut server = super::TestServer::start("key-gone", |_| {}).await;
    let post = || {
        server
            .client
            .post(server.url("/v1/simulations?wait=30"))
            .header("idempotency-key", "gone-1")
            .json(&super::simulation(1.5))
            .send()
    };
    let first = post().await.unwrap();
    assert_eq!(first.status(), 200);
    let job: Value = first.json().await.unwrap();
    let deleted = server
        .delete(&format!("/v1/jobs/{}", job["id"].as_str().unwrap()))
        .await;
    assert_eq!(deleted.status(), 204);
    let problem = super::errors::problem(post().await.unwrap(), 409).await;
    assert_eq!(problem["code"], "idempotency_conflict", "{problem}");
    assert_eq!(problem["field"], "Idempotency-Key", "{problem}");
    let (_, jobs) = server.get("/v1/jobs").await;
    assert_eq!(jobs["total"], 0, "{jobs}");
    server.stop().await;
}
