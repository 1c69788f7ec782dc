//! Replicas over one PostgreSQL database, each a real `rotordiag serve` process: a replica
//! killed mid-run loses nothing; a bad database is refused at the start; an Idempotency-Key
//! under way on one replica is 409 on another; and (run by hand,
//! `--ignored`) the throughput and claim-latency table of docs/performance.md.

use std::collections::{HashMap, HashSet};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use postgres::types::ToSql;
use serde_json::{Value, json};

use crate::pg::off_runtime;

/// A `rotordiag serve` process on a port of its own.
struct Replica {
    child: Child,
    base: String,
    http: reqwest::Client,
}

impl Replica {
    /// `GET path` as JSON.
    async fn get(&self, path: &str) -> Value {
        let response = self.http.get(format!("{}{path}", self.base)).send().await;
        response.unwrap().json().await.unwrap()
    }

    /// `POST path` with a JSON body, or none.
    async fn post(&self, path: &str, body: Option<&Value>) -> reqwest::Response {
        let request = self.http.post(format!("{}{path}", self.base));
        let request = match body {
            Some(body) => request.json(body),
            None => request,
        };
        request.send().await.unwrap()
    }

    /// Submits a simulation, which must be accepted; its job id.
    async fn submit(&self, job: &Value) -> String {
        let response = self.post("/v1/simulations", Some(job)).await;
        assert_eq!(response.status(), 202);
        let job: Value = response.json().await.unwrap();
        job["id"].as_str().unwrap().to_owned()
    }
}

impl Drop for Replica {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn serve(database: &str, name: &str, extra: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_rotordiag"));
    command
        .args(["serve", "--database", database, "--replica-name", name])
        .args(extra)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    command
}

/// Starts a replica and waits until it is ready.
async fn replica(database: &str, name: &str, extra: &[&str]) -> Replica {
    let port = free_port();
    let listen = format!("127.0.0.1:{port}");
    let mut args = vec!["--listen", listen.as_str()];
    args.extend_from_slice(extra);
    let child = serve(database, name, &args)
        .stderr(Stdio::inherit())
        .spawn()
        .expect("rotordiag starts");
    let replica = Replica {
        child,
        base: format!("http://{listen}"),
        http: reqwest::Client::new(),
    };
    let started = Instant::now();
    while !replica
        .http
        .get(format!("{}/readyz", replica.base))
        .send()
        .await
        .is_ok_and(|r| r.status() == 200)
    {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "{name} never got ready"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    replica
}

/// A connection of the test's own to the replicas' database; each call runs off the async
/// runtime.
struct Db(Option<postgres::Client>);

impl Db {
    fn connect(url: &str) -> Self {
        Self(Some(off_runtime(|| {
            postgres::Client::connect(url, postgres::NoTls).unwrap()
        })))
    }

    fn query(&mut self, sql: &str, params: &[&(dyn ToSql + Sync)]) -> Vec<postgres::Row> {
        let client = self.0.as_mut().expect("connected");
        off_runtime(|| client.query(sql, params).unwrap())
    }
}

impl Drop for Db {
    fn drop(&mut self) {
        let client = self.0.take();
        off_runtime(move || drop(client));
    }
}

/// Counts each job's `ended` notifications: one per end written. Listening once this returns.
fn count_ends(url: &str, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<HashMap<String, u32>> {
    let url = url.to_owned();
    let (listening, ready) = std::sync::mpsc::channel();
    let counter = std::thread::spawn(move || {
        let mut client = postgres::Client::connect(&url, postgres::NoTls).unwrap();
        client.batch_execute("LISTEN rotordiag_jobs").unwrap();
        listening.send(()).unwrap();
        use postgres::fallible_iterator::FallibleIterator;
        let mut ends = HashMap::new();
        while !stop.load(Ordering::Relaxed) {
            let mut notifications = client.notifications();
            let mut batch = notifications.timeout_iter(Duration::from_millis(200));
            while let Ok(Some(n)) = batch.next() {
                if let Some(id) = n.payload().strip_prefix("ended:") {
                    *ends.entry(id.to_owned()).or_insert(0) += 1;
                }
            }
        }
        ends
    });
    ready.recv().unwrap();
    counter
}

/// A simulation of `simulated` seconds of machine time, at an LP speed that varies with `k`.
fn short_job(k: usize, simulated: f64) -> Value {
    json!({
        "preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000 + k % 50, "hp": 3160},
        "transient_time": simulated / 2.0,
        "record_time": simulated / 2.0,
        "channels": [{"node": 7, "direction": "y"}],
    })
}

/// Submits `count` jobs, one after another, to the replicas in turn; their ids.
async fn submit_all(fleet: &[&Replica], count: usize, simulated: f64) -> Vec<String> {
    let mut ids = Vec::with_capacity(count);
    for k in 0..count {
        ids.push(
            fleet[k % fleet.len()]
                .submit(&short_job(k, simulated))
                .await,
        );
    }
    ids
}

fn count_in(db: &mut Db, state: &str) -> i64 {
    db.query("SELECT COUNT(*) FROM jobs WHERE state = $1", &[&state])[0].get(0)
}

/// Waits until `done` jobs have succeeded.
async fn until_succeeded(db: &mut Db, done: i64, limit: Duration) {
    let started = Instant::now();
    while count_in(db, "succeeded") < done {
        assert!(
            started.elapsed() < limit,
            "fewer than {done} jobs succeeded in {limit:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// SIGKILLs replica `a`, and returns the jobs it was running then.
fn kill_and_see(a: &mut Replica, db: &mut Db) -> HashSet<String> {
    a.child.kill().unwrap();
    a.child.wait().unwrap();
    db.query(
        "SELECT id FROM jobs WHERE state = 'running' AND replica LIKE 'a-%'",
        &[],
    )
    .iter()
    .map(|r| r.get(0))
    .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_replica_loses_nothing() {
    let Some(url) = crate::pg::database("replicas_kill") else {
        return;
    };
    let flags = [
        "--lease-seconds",
        "2",
        "--max-running",
        "2",
        "--queue-capacity",
        "1000",
    ];
    let mut a = replica(&url, "a", &flags).await;
    let b = replica(&url, "b", &flags).await;
    let stop = Arc::new(AtomicBool::new(false));
    let ends = count_ends(&url, stop.clone());
    let mut client = Db::connect(&url);

    let ids = submit_all(&[&a, &b], 200, 1.5).await;
    let mut died = HashSet::new();
    for done in [40, 110] {
        until_succeeded(&mut client, done, Duration::from_secs(300)).await;
        died.extend(kill_and_see(&mut a, &mut client));
        a = replica(&url, "a", &flags).await;
    }
    // Replica `a` runs two jobs nearly all the time: the kills catch some (2 to 4 in the runs
    // seen); none caught would leave the rerun untested.
    assert!(!died.is_empty(), "neither kill caught a running job");
    until_succeeded(&mut client, 200, Duration::from_secs(300)).await;
    stop.store(true, Ordering::Relaxed);
    let ends = ends.join().unwrap();

    let rows = client.query(
        "SELECT id, state, attempts, result IS NOT NULL FROM jobs",
        &[],
    );
    assert_eq!(rows.len(), 200, "no job lost or added");
    let mut rerun = HashSet::new();
    for row in &rows {
        let (id, state, attempts, has_result): (String, String, i32, bool) =
            (row.get(0), row.get(1), row.get(2), row.get(3));
        assert_eq!(state, "succeeded", "{id}");
        assert!(has_result, "{id}: its result is kept");
        assert_eq!(ends.get(&id), Some(&1), "{id} ended once");
        if attempts > 1 {
            rerun.insert(id);
        }
    }
    assert!(ids.iter().all(|id| ends.contains_key(id)));
    assert_eq!(
        rerun, died,
        "run again exactly the jobs the killed replica was running"
    );
    let mut replicas = client
        .query("SELECT DISTINCT split_part(replica, '-', 1) FROM jobs", &[])
        .iter()
        .map(|r| r.get::<_, String>(0))
        .collect::<Vec<_>>();
    replicas.sort();
    assert_eq!(replicas, ["a", "b"], "both replicas ran jobs");
    println!(
        "kill test: 200 jobs accepted, 200 succeeded, each ended once, {} results kept; 2 SIGKILLs caught {} running jobs, each run again (attempts 2), no other job ran twice",
        rows.len(),
        died.len()
    );
    drop(b);
}

/// The start's error for `database`, with what it says.
fn refused(database: &str) -> String {
    let output = serve(database, "refused", &["--listen", "127.0.0.1:0"])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(!output.status.success(), "{database} was not refused");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn a_bad_database_is_refused_at_the_start_never_replaced_by_sqlite() {
    let Some(cluster) = crate::pg::cluster() else {
        return;
    };
    let closed = format!("postgres://postgres:x@127.0.0.1:{}/postgres", free_port());
    let said = refused(&closed);
    assert!(
        said.contains("--database") && said.to_lowercase().contains("refused"),
        "{said}"
    );
    assert!(!said.contains(":x@"), "the password is not printed: {said}");

    let said = refused(&cluster.url_with("postgres", "wrong-password"));
    assert!(said.contains("password authentication failed"), "{said}");

    let url = cluster.database("replicas_newer_schema");
    drop(rotordiag::store::PgStore::open(&url).unwrap());
    Db::connect(&url).query("UPDATE rotordiag_schema SET version = 99", &[]);
    let said = refused(&url);
    assert!(
        said.contains("schema version 99, newer than this build"),
        "{said}"
    );

    let said = refused("mysql://localhost/jobs");
    assert!(
        said.contains("mysql:// is not a database this service knows"),
        "{said}"
    );
    let said = refused("host=localhost dbname=rotordiag user=rotordiag");
    assert!(said.contains("key=value connection string"), "{said}");
}

/// A replica stopped with SIGTERM puts its running job back in the queue at once: the other
/// replica runs it long before the lease (60 s) could have run out.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stopped_replica_hands_its_job_to_another_at_once() {
    let Some(url) = crate::pg::database("replicas_sigterm") else {
        return;
    };
    let flags = ["--lease-seconds", "60", "--max-running", "1"];
    let mut a = replica(&url, "a", &flags).await;
    let mut b = replica(&url, "b", &flags).await;
    let id = a.submit(&short_job(0, 30.0)).await;
    let mut db = Db::connect(&url);
    let holder = |db: &mut Db| -> Option<String> {
        db.query(
            "SELECT replica FROM jobs WHERE id = $1 AND state = 'running'",
            &[&id],
        )
        .first()
        .map(|r| r.get(0))
    };
    let started = Instant::now();
    let first = loop {
        if let Some(replica) = holder(&mut db) {
            break replica;
        }
        assert!(started.elapsed() < Duration::from_secs(30), "never ran");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    let (stopped, survivor) = if first.starts_with("a-") {
        (&mut a, &b)
    } else {
        (&mut b, &a)
    };
    let pid = stopped.child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    stopped.child.wait().unwrap();
    let stopped_at = Instant::now();
    let done = loop {
        let seen = survivor.get(&format!("/v1/jobs/{id}")).await;
        if seen["state"] == "succeeded" || stopped_at.elapsed() > Duration::from_secs(50) {
            break seen;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_eq!(done["attempts"], 2, "{done}");
    assert_ne!(done["replica"].as_str(), Some(first.as_str()), "{done}");
    println!(
        "SIGTERM: the job went from {first} to {} and succeeded {:.1} s after the stop",
        done["replica"],
        stopped_at.elapsed().as_secs_f64()
    );
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// docs/performance.md's scale table: jobs per second with 1, 2 and 4 replicas on this machine (short
/// jobs, so that the queue is what is measured), and the claim latency (submitted to started)
/// of jobs submitted one at a time to an idle fleet. Run by hand:
/// `cargo test --release --test it replicas::throughput -- --ignored --nocapture`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a measurement, not a test: run it by hand"]
async fn throughput_with_1_2_and_4_replicas() {
    println!("| replicas | jobs | wall, s | jobs/s | claim p50, ms | claim p99, ms |");
    println!("|---|---|---|---|---|---|");
    for n in [1usize, 2, 4] {
        let Some(url) = crate::pg::database(&format!("replicas_scale_{n}")) else {
            return;
        };
        let flags = ["--max-running", "1", "--queue-capacity", "10000"];
        let mut fleet = Vec::new();
        for k in 0..n {
            fleet.push(replica(&url, &format!("r{k}"), &flags).await);
        }
        let fleet: Vec<&Replica> = fleet.iter().collect();
        let mut client = Db::connect(&url);
        let count = 400;
        let started = Instant::now();
        submit_all(&fleet, count, 0.02).await;
        until_succeeded(&mut client, count as i64, Duration::from_secs(600)).await;
        let wall = started.elapsed().as_secs_f64();
        let latencies = claim_latencies(&fleet, &mut client).await;
        println!(
            "| {n} | {count} | {wall:.2} | {:.0} | {:.1} | {:.1} |",
            count as f64 / wall,
            percentile(&latencies, 0.5),
            percentile(&latencies, 0.99)
        );
    }
}

/// Submits 100 jobs one at a time, each waited for, and returns their claim latencies
/// (started minus created), ms, sorted.
async fn claim_latencies(fleet: &[&Replica], client: &mut Db) -> Vec<f64> {
    let mut latencies = Vec::new();
    for k in 0..100 {
        let job: Value = fleet[k % fleet.len()]
            .post("/v1/simulations?wait=30", Some(&short_job(k, 0.02)))
            .await
            .json()
            .await
            .unwrap();
        let id = job["id"].as_str().unwrap();
        let rows = client.query(
            "SELECT started_at - created_at FROM jobs WHERE id = $1",
            &[&id],
        );
        latencies.push(rows[0].get::<_, f64>(0) * 1000.0);
    }
    latencies.sort_by(f64::total_cmp);
    latencies
}

/// Every replica answers the same for a job, naming the replica that runs it; `?wait=` on one
/// replica ends when the job ends on the other; a cancel sent to the other replica stops it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_replica_answers_the_same_and_waits_and_cancels_reach_across() {
    let Some(url) = crate::pg::database("replicas_same_answer") else {
        return;
    };
    let flags = ["--lease-seconds", "2", "--max-running", "1"];
    let a = replica(&url, "a", &flags).await;
    let b = replica(&url, "b", &flags).await;
    // A long job submitted to a, then looked at, waited on and cancelled through b.
    let id = a.submit(&short_job(0, 60.0)).await;
    let started = Instant::now();
    let running = loop {
        let seen: Value = b.get(&format!("/v1/jobs/{id}")).await;
        if seen["state"] == "running" {
            break seen;
        }
        assert!(started.elapsed() < Duration::from_secs(30), "{seen}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let runner = running["replica"].as_str().unwrap().to_owned();
    let from_a: Value = a.get(&format!("/v1/jobs/{id}")).await;
    assert_eq!(from_a["replica"], runner.as_str());
    assert_eq!(from_a["state"], "running");
    // The whole answer, progress included, is the same from both (a renewal, once a second,
    // may fall between two reads: then the next pair).
    let mut pairs = Vec::new();
    for _ in 0..10 {
        let path = format!("/v1/jobs/{id}");
        let (seen_a, seen_b) = (a.get(&path).await, b.get(&path).await);
        let same = seen_a == seen_b;
        pairs.push((seen_a, seen_b));
        if same {
            break;
        }
    }
    let (last_a, last_b) = pairs.last().unwrap();
    assert_eq!(last_a, last_b, "the replicas answer differently");
    // A machine made through one replica is the other's too, and its name is taken there.
    let machine = json!({
        "name": "rig-shared",
        "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y", "sample_rate_hz": 2000.0}]
    });
    let made = a.post("/v1/machines", Some(&machine)).await;
    assert_eq!(made.status(), 201);
    let made: Value = made.json().await.unwrap();
    let seen = b
        .get(&format!("/v1/machines/{}", made["id"].as_str().unwrap()))
        .await;
    assert_eq!(seen["name"], "rig-shared", "{seen}");
    let again = b.post("/v1/machines", Some(&machine)).await;
    assert_eq!(again.status(), 409, "the name is taken in the shared store");
    let (busy, other) = if runner.starts_with("a-") {
        (&a, &b)
    } else {
        (&b, &a)
    };
    // The busy replica has no free run permit: a job submitted to it with ?wait= runs on the
    // other, and the wait ends on the other's end.
    let response = busy
        .post("/v1/simulations?wait=30", Some(&short_job(1, 0.2)))
        .await;
    assert_eq!(response.status(), 200, "the wait saw the end elsewhere");
    let short: Value = response.json().await.unwrap();
    assert_eq!(short["state"], "succeeded", "{short}");
    let elsewhere = short["replica"].as_str().unwrap();
    assert!(
        !elsewhere.starts_with(&runner[..2]),
        "{elsewhere} is not {runner}"
    );
    let cancel = other.post(&format!("/v1/jobs/{id}/cancel"), None).await;
    assert_eq!(
        cancel.status(),
        202,
        "cancel accepted by the replica not running it"
    );
    let ended = loop {
        let seen = other.get(&format!("/v1/jobs/{id}")).await;
        if seen["state"] != "running" || started.elapsed() > Duration::from_secs(30) {
            break seen;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(ended["state"], "cancelled", "{ended}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the 60 s job stopped early"
    );
}

impl Replica {
    /// `POST path` with a JSON body and an Idempotency-Key.
    async fn post_keyed(&self, path: &str, body: &Value, key: &str) -> reqwest::Response {
        let request = self.http.post(format!("{}{path}", self.base));
        let request = request.header("idempotency-key", key).json(body);
        request.send().await.unwrap()
    }
}

/// Issue 31, part 3: a keyed measurement under way on replica a (simulating its machine's
/// population at a new operating point, seconds) is 409 on replica b, each its own process,
/// and b answers it with a's measurement once a has: one measurement, made once. Before the
/// key's row was its claim, b ran the work too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_keyed_measurement_under_way_on_one_replica_is_409_on_the_other() {
    use crate::api::machines::{drawn_rig, machine_body, measurement, record};
    let Some(url) = crate::pg::database("replicas_keys") else {
        return;
    };
    // A quarter of the default population: still seconds of work under way on a.
    let a = replica(&url, "a", &["--population-rigs", "32"]).await;
    let b = replica(&url, "b", &["--population-rigs", "32"]).await;
    let mut db = Db::connect(&url);
    let created = a.post("/v1/machines", Some(&machine_body("keys"))).await;
    assert_eq!(created.status(), 201);
    let machine: Value = created.json().await.unwrap();
    let path = format!(
        "/v1/machines/{}/measurements",
        machine["id"].as_str().unwrap()
    );
    let (samples, _) = record(&drawn_rig(9), 2000.0, 3);
    let body = measurement(&samples, 2000.0, "2026-12-22T09:00:00Z");

    let first = {
        let request = a.http.post(format!("{}{path}", a.base));
        let request = request.header("idempotency-key", "across").json(&body);
        tokio::spawn(async move { request.send().await.unwrap() })
    };
    // The key's row is there once a has claimed it; a then simulates for seconds.
    let held = "SELECT COUNT(*) FROM idempotency_keys WHERE client_key = 'across'";
    let started = Instant::now();
    while db.query(held, &[])[0].get::<_, i64>(0) == 0 {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "a never claimed the key"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let meanwhile = b.post_keyed(&path, &body, "across").await;
    assert_eq!(meanwhile.status(), 409);
    let problem: Value = meanwhile.json().await.unwrap();
    assert_eq!(problem["code"], "idempotency_conflict", "{problem}");

    let first = first.await.unwrap();
    assert_eq!(first.status(), 201);
    let first: Value = first.json().await.unwrap();
    let again = b.post_keyed(&path, &body, "across").await;
    assert_eq!(again.status(), 201);
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    let stored: i64 = db.query("SELECT COUNT(*) FROM measurements", &[])[0].get(0);
    assert_eq!(stored, 1, "one measurement, made once");
}
