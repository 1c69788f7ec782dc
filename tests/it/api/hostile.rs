//! Findings of an outside attack run, each kept as a test: what a hostile or careless client
//! sends is bounded and answered.

use std::io::{Read, Write};
use std::time::Duration;

use super::TestServer;

/// A 60 KB `x-request-id` was echoed and logged; now it is replaced by a fresh UUID, while a
/// sound one is still echoed.
#[tokio::test]
async fn an_oversized_request_id_is_replaced() {
    let mut server = TestServer::start("request-id", |_| {}).await;
    let long = "x".repeat(60_000);
    for (sent, echoed) in [("trace-42", true), (long.as_str(), false)] {
        let response = server
            .client
            .get(server.url("/healthz"))
            .header("x-request-id", sent)
            .send()
            .await
            .unwrap();
        let id = response.headers()["x-request-id"]
            .to_str()
            .unwrap()
            .to_owned();
        assert_eq!(id == sent, echoed, "sent {} bytes, got {id:?}", sent.len());
        assert!(id.len() <= 128);
    }
    server.stop().await;
}

/// `Expect: 100-continue` with a 100 MB `Content-Length` got `100 Continue`; now it gets its
/// 413 before any of the body is sent.
#[tokio::test]
async fn an_oversized_body_is_refused_before_100_continue() {
    let mut server = TestServer::start("expect", |_| {}).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let answer = tokio::task::spawn_blocking(move || {
        let mut stream = std::net::TcpStream::connect(address).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let head = "POST /v1/diagnoses HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n\
                    content-length: 100000000\r\nexpect: 100-continue\r\n\r\n";
        stream.write_all(head.as_bytes()).unwrap();
        let mut answer = vec![0u8; 512];
        let read = stream
            .read(&mut answer)
            .expect("an answer without the body");
        String::from_utf8_lossy(&answer[..read]).into_owned()
    })
    .await
    .unwrap();
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    server.stop().await;
}

/// The preset as JSON, to grow into hostile systems.
async fn preset_json(server: &TestServer) -> serde_json::Value {
    let (status, system) = server.get("/v1/presets/dual-rotor-rig").await;
    assert_eq!(status, 200);
    system
}

/// The static equilibrium (a dense LU per Newton iteration) ran inside the handler, and a
/// 5 000-node system froze the runtime for minutes. Now it is solved in the job: a system
/// whose equilibrium does not exist is accepted, and its job fails naming `start`.
#[tokio::test]
async fn the_static_equilibrium_is_solved_in_the_job_not_in_the_handler() {
    let mut server = TestServer::start("equilibrium-in-job", |_| {}).await;
    let mut system = preset_json(&server).await;
    // A node on the LP rotor joined to nothing: gravity has nothing to hang it on.
    system["nodes"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"id": 99, "rotor": "lp", "mass": 1.0, "damping": 10.0}));
    let request = serde_json::json!({"system": system, "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": 0.05, "record_time": 0.05, "start": "static_equilibrium",
        "channels": [{"node": 7, "direction": "y"}]});
    let response = server.post_json("/v1/simulations", &request).await;
    assert_eq!(response.status(), 202, "{:?}", response.text().await);
    let job: serde_json::Value = response.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    let ended = server
        .wait_for_job(&id, Duration::from_secs(30), |j| {
            j["state"] != "queued" && j["state"] != "running"
        })
        .await;
    assert_eq!(ended["state"], "failed", "{ended}");
    assert_eq!(ended["error"]["code"], "equilibrium_failed", "{ended}");
    assert_eq!(ended["error"]["field"], "start", "{ended}");
    server.stop().await;
}

/// Nodes, degrees of freedom and balls per bearing have documented limits, checked before the
/// system is laid out (`balls: 1e9` held a job at progress 0 for 111 s).
#[tokio::test]
async fn systems_over_the_size_limits_are_refused_naming_the_field() {
    let mut server = TestServer::start("size-limits", |c| {
        c.max_nodes = 12;
        c.max_degrees_of_freedom = 24;
    })
    .await;
    let preset = preset_json(&server).await;
    let submit = |system: serde_json::Value| {
        serde_json::json!({"system": system, "speeds_rpm": {"lp": 2000, "hp": 3160},
            "transient_time": 0.05, "record_time": 0.05})
    };
    let mut many_balls = preset.clone();
    many_balls["bearings"][1]["balls"] = serde_json::json!(1_000_000_000u32);
    let mut many_nodes = preset.clone();
    let mut many_pedestals = preset.clone();
    for id in 0..4 {
        many_nodes["nodes"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"id": 100 + id, "rotor": "lp", "mass": 1.0, "damping": 10.0}));
        many_pedestals["pedestals"].as_array_mut().unwrap().push(
            serde_json::json!({"id": format!("p{id}"), "mass": 1.0, "stiffness": 1e8, "damping": 1e3}),
        );
    }
    for (system, field, limit) in [
        (
            many_balls,
            "system.bearings[1].balls",
            "--max-balls-per-bearing",
        ),
        (many_nodes, "system.nodes", "--max-nodes"),
        (
            many_pedestals,
            "system.pedestals",
            "--max-degrees-of-freedom",
        ),
    ] {
        let response = server.post_json("/v1/simulations", &submit(system)).await;
        assert_eq!(response.status(), 422, "{field}");
        let problem: serde_json::Value = response.json().await.unwrap();
        assert_eq!(problem["field"], field, "{problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains(limit),
            "{problem}"
        );
    }
    server.stop().await;
}

/// An RK4 step of 1e-12 s was accepted. Now a job whose estimated cost is over the wall-clock
/// limit per job is refused, naming what drives it.
#[tokio::test]
async fn a_job_that_would_outrun_the_time_limit_is_refused_up_front() {
    let mut server = TestServer::start("cost-estimate", |_| {}).await;
    let tiny_steps = serde_json::json!({"preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 0.5, "record_time": 0.5,
        "solver": {"method": "rk4", "fixed_step": 1e-12}});
    let response = server.post_json("/v1/simulations", &tiny_steps).await;
    assert_eq!(response.status(), 422);
    let problem: serde_json::Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "solver.fixed_step", "{problem}");
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("--max-job-seconds"),
        "{problem}"
    );
    let tiny_max_step = serde_json::json!({"preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 0.5, "record_time": 0.5,
        "solver": {"max_step": 1e-12}});
    let response = server.post_json("/v1/simulations", &tiny_max_step).await;
    assert_eq!(response.status(), 422);
    server.stop().await;
}

/// A job that runs past the wall-clock limit is stopped and failed with its reason, whatever
/// its estimate said.
#[tokio::test]
async fn a_job_past_the_wall_clock_limit_fails_with_its_reason() {
    use rotordiag::jobs::Retention;
    use rotordiag::jobs::{FailureCode, JobRequest, JobRunner, JobState, RunnerConfig};
    use rotordiag::store::SqliteStore;
    let folder = super::folder("wall-clock");
    let store = SqliteStore::open(&folder.join("jobs.db")).unwrap();
    let runner = JobRunner::new(
        std::sync::Arc::new(store),
        RunnerConfig {
            max_running: 1,
            queue_capacity: 4,
            max_attempts: 3,
            retention: Retention::DEFAULT,
            max_job_time: Duration::from_millis(300),
            max_result_bytes: 1 << 30,
            lease: RunnerConfig::LEASE,
            poll_interval: RunnerConfig::POLL_INTERVAL,
        },
        "test".to_owned(),
    );
    runner.start().await.unwrap();
    let mut simulation = rotordiag::simulation::SimulationRequest::at_speeds(
        [("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)].into(),
    );
    simulation.transient_time = 50.0;
    let system = rotordiag::model::preset("dual-rotor-rig").unwrap();
    let record = runner
        .submit(JobRequest::Simulation { system, simulation })
        .await
        .unwrap();
    assert!(runner.wait(&record.id, Duration::from_secs(30)).await);
    let job = runner.get(&record.id).await.unwrap().unwrap().record;
    assert_eq!(job.state, JobState::Failed, "{job:?}");
    let failure = job.error.unwrap();
    assert_eq!(failure.code, FailureCode::TimeLimit);
    assert!(failure.detail.contains("0.3 s"), "{}", failure.detail);
    std::fs::remove_dir_all(folder).ok();
}

/// Reads from `stream` until it closes or `limit` passes; whether it closed, and what came.
fn read_until_closed(stream: &mut std::net::TcpStream, limit: Duration) -> (bool, String) {
    stream.set_read_timeout(Some(limit)).unwrap();
    let mut seen = Vec::new();
    let mut buffer = [0u8; 4096];
    loop {
        match stream.read(&mut buffer) {
            Ok(0) => return (true, String::from_utf8_lossy(&seen).into_owned()),
            Ok(n) => seen.extend_from_slice(&buffer[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                return (true, String::from_utf8_lossy(&seen).into_owned());
            }
            Err(_) => return (false, String::from_utf8_lossy(&seen).into_owned()),
        }
    }
}

/// Connections that sent half a header, or went idle after a reply, stayed open for ever
/// (20 000 of them exhausted the file descriptors). Now hyper's header-read timeout closes
/// both.
#[tokio::test]
async fn half_headers_and_idle_connections_are_closed_at_the_header_read_timeout() {
    let mut server = TestServer::start("header-timeout", |c| c.header_read_timeout = 0.5).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let (half, idle) = tokio::task::spawn_blocking(move || {
        let mut half = std::net::TcpStream::connect(&address).unwrap();
        half.write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\n")
            .unwrap();
        let half = read_until_closed(&mut half, Duration::from_secs(10));
        let mut idle = std::net::TcpStream::connect(&address).unwrap();
        idle.write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
            .unwrap();
        let idle = read_until_closed(&mut idle, Duration::from_secs(10));
        (half, idle)
    })
    .await
    .unwrap();
    assert!(half.0, "a half header was still open after 10 s");
    assert!(
        idle.0,
        "an idle kept-alive connection was still open after 10 s"
    );
    assert!(idle.1.starts_with("HTTP/1.1 200"), "{}", idle.1);
    server.stop().await;
}

/// At `--max-connections` a new connection is answered 503 and closed, while the connections
/// already open are still served.
#[tokio::test]
async fn a_connection_over_the_limit_gets_503_while_the_open_ones_are_served() {
    let mut server = TestServer::start("max-connections", |c| c.max_connections = 3).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let (over, kept) = tokio::task::spawn_blocking(move || {
        let mut open: Vec<_> = (0..3)
            .map(|_| std::net::TcpStream::connect(&address).unwrap())
            .collect();
        // Every held connection is served once, so all three are counted before the next.
        for stream in &mut open {
            stream
                .write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
                .unwrap();
            let mut answer = [0u8; 12];
            stream.read_exact(&mut answer).unwrap();
        }
        let mut over = std::net::TcpStream::connect(&address).unwrap();
        over.write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
            .unwrap();
        let over = read_until_closed(&mut over, Duration::from_secs(10));
        let kept = &mut open[0];
        kept.write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n")
            .unwrap();
        let mut rest = Vec::new();
        kept.set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let _ = kept.read_to_end(&mut rest);
        (over, String::from_utf8_lossy(&rest).into_owned())
    })
    .await
    .unwrap();
    assert!(over.0 && over.1.starts_with("HTTP/1.1 503"), "{over:?}");
    assert!(over.1.contains("too_many_requests"), "{}", over.1);
    assert!(kept.contains("HTTP/1.1 200"), "{kept}");
    server.stop().await;
}

/// A 60 MB bad `preset` value was echoed back whole in the 422. Now a problem's detail is cut
/// to a few hundred bytes and says how much was cut.
#[tokio::test]
async fn an_echoed_bad_value_is_cut_in_the_problem() {
    let mut server = TestServer::start("echo-cut", |_| {}).await;
    let long_name = "p".repeat(1_000_000);
    let request = serde_json::json!({"preset": long_name, "speeds_rpm": {"lp": 2000, "hp": 3160}});
    let response = server.post_json("/v1/simulations", &request).await;
    assert_eq!(response.status(), 422);
    let body = response.text().await.unwrap();
    assert!(body.len() < 2_000, "{} bytes", body.len());
    let problem: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(problem["field"], "preset");
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.starts_with("preset:") && detail.contains("bytes cut"),
        "{detail}"
    );
    server.stop().await;
}

/// 32 channels of 1 M samples were returned inside the job's JSON (744 MB per GET). Now the
/// samples are kept apart and served per channel, as binary or CSV; the job lists them.
#[tokio::test]
async fn waveforms_are_served_from_their_own_resource_not_the_jobs_json() {
    let mut server = TestServer::start("waveforms", |_| {}).await;
    let request = serde_json::json!({"preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 0.1, "record_time": 0.2,
        "sample_rate_hz": 1000, "include_waveforms": true,
        "channels": [{"node": 7, "direction": "x"}, {"node": 7, "direction": "y"}]});
    let job = super::run_to_end(&server, &request).await;
    assert!(
        job["result"]["channels"][0].get("samples").is_none(),
        "{job}"
    );
    let links = job["waveforms"].as_array().unwrap();
    assert_eq!(links.len(), 2);
    assert_eq!(links[1]["node"], 7);
    assert_eq!(links[1]["direction"], "y");
    assert_eq!(links[1]["samples"], 200);
    let y = super::waveform(&server, &job, 1).await;
    assert_eq!(y.len(), 200);
    assert!(y.iter().all(|v| v.is_finite()) && y.iter().any(|v| *v != 0.0));
    let csv = server
        .client
        .get(server.url(links[1]["href"].as_str().unwrap()))
        .header("accept", "text/csv")
        .send()
        .await
        .unwrap();
    assert_eq!(csv.headers()["x-sample-rate-hz"], "1000");
    let text = csv.text().await.unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "time_s,displacement_m");
    assert_eq!(rows.len(), 201);
    let first: Vec<f64> = rows[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert!((first[0] - 0.1).abs() < 1e-12 && (first[1] - y[0]).abs() <= 1e-12 * y[0].abs());
    let missing = server
        .client
        .get(server.url(&format!("{}/waveforms/2", job["href"].as_str().unwrap())))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status(), 404);
    // The orbit plot still draws from the kept samples.
    let orbit = server
        .client
        .get(server.url(&format!(
            "{}/plots/orbit.svg?channel=7",
            job["href"].as_str().unwrap()
        )))
        .send()
        .await
        .unwrap();
    assert_eq!(orbit.status(), 200);
    server.stop().await;
}

/// Opens a connection that sends most of a declared megabyte of JSON to `/v1/diagnoses`,
/// then stalls (written off the runtime, which must read it meanwhile).
async fn stalled_megabyte(address: &str) -> std::net::TcpStream {
    let address = address.to_owned();
    tokio::task::spawn_blocking(move || {
        let mut held = std::net::TcpStream::connect(&address).unwrap();
        let head = format!(
            "POST /v1/diagnoses HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{{\"samples\": [",
            1 << 20
        );
        held.write_all(head.as_bytes()).unwrap();
        held.write_all("0.0,".repeat((1 << 18) - 64).as_bytes())
            .unwrap();
        held.set_nonblocking(true).unwrap();
        held
    })
    .await
    .unwrap()
}

/// Whether the service has answered `held` (a non-blocking connection).
fn answered(held: &std::net::TcpStream) -> bool {
    match held.peek(&mut [0; 1]) {
        Ok(_) => true,
        Err(e) => e.kind() != std::io::ErrorKind::WouldBlock,
    }
}

/// Sixteen concurrent uploads near the limit used 1.2 GB, and 64 used 4 GB. Now the bodies in
/// flight share a budget: one that does not fit is answered 503, and small requests go on.
#[tokio::test]
async fn request_bodies_in_flight_share_one_budget() {
    let mut server = TestServer::start("body-budget", |c| {
        c.upload_body_limit = 1 << 20;
        c.json_body_limit = 1 << 20;
        c.body_bytes_in_flight = 1 << 20;
    })
    .await;
    let address = server.base.trim_start_matches("http://").to_owned();
    // Bodies count by the bytes that arrived. The held body's write ends once its bytes are
    // in the loopback buffers, before the service has read (and counted) them all: wait until
    // a one-KiB body is refused, so the held one holds the whole budget. A probe taken
    // meanwhile may leave the held body's last KiB no room; that body is then refused 503
    // (its connection answered), and a new one is sent.
    let tiny = serde_json::json!({"samples": [0.0], "sample_rate_hz": 1000.0});
    let mut held = stalled_megabyte(&address).await;
    let mut holds = false;
    for _ in 0..400 {
        if answered(&held) {
            held = stalled_megabyte(&address).await;
        }
        if server.post_json("/v1/diagnoses", &tiny).await.status() == 503 {
            holds = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(holds, "the held body never held the whole budget");
    let samples: Vec<f64> = (0..40_000).map(|k| (k as f64 * 0.1).sin()).collect();
    let body = serde_json::json!({"samples": samples, "sample_rate_hz": 1000.0});
    let response = server.post_json("/v1/diagnoses", &body).await;
    assert_eq!(
        response.status(),
        503,
        "a second body was taken beside one holding the whole budget"
    );
    let refused: serde_json::Value = response.json().await.unwrap();
    assert!(
        refused["detail"]
            .as_str()
            .unwrap()
            .contains("--body-bytes-in-flight"),
        "{refused}"
    );
    assert!(
        !answered(&held),
        "the held body was answered while it should hold the budget"
    );
    assert_eq!(server.get("/v1/presets").await.0, 200);
    drop(held);
    let mut taken = false;
    for _ in 0..200 {
        // Taken: read and judged (this signal has too few lines for speeds, a 422).
        if server.post_json("/v1/diagnoses", &body).await.status() != 503 {
            taken = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(taken, "the budget came back once the held body went");
    server.stop().await;
}

/// n1 = n2, or speeds above Nyquist, were answered 200 with no warning. Now they are 422
/// naming the speed (or, for a simulation, the sample rate).
#[tokio::test]
async fn degenerate_speeds_are_refused_naming_the_field() {
    let mut server = TestServer::start("degenerate-speeds", |_| {}).await;
    let rate = 1000.0;
    let samples: Vec<f64> = (0..4000)
        .map(|k| {
            let t = k as f64 / rate;
            (std::f64::consts::TAU * 33.3 * t).sin()
                + 0.5 * (std::f64::consts::TAU * 52.7 * t).sin()
        })
        .collect();
    for (n1, n2, field, words) in [
        (2000.0, 2000.0, "n2_rpm", "too close"),
        (2000.0, 2010.0, "n2_rpm", "too close"),
        (2000.0, 40_000.0, "n2_rpm", "Nyquist"),
    ] {
        let body = serde_json::json!({"samples": samples, "sample_rate_hz": rate,
            "n1_rpm": n1, "n2_rpm": n2});
        let response = server.post_json("/v1/diagnoses", &body).await;
        assert_eq!(response.status(), 422, "{n1} {n2}");
        let problem: serde_json::Value = response.json().await.unwrap();
        assert_eq!(problem["field"], field, "{problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains(words),
            "{problem}"
        );
    }
    let slow_record = serde_json::json!({"preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160}, "record_time": 1, "sample_rate_hz": 100});
    let response = server.post_json("/v1/simulations", &slow_record).await;
    assert_eq!(response.status(), 422);
    let problem: serde_json::Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "sample_rate_hz", "{problem}");
    assert!(
        problem["detail"].as_str().unwrap().contains("Nyquist"),
        "{problem}"
    );
    server.stop().await;
}
