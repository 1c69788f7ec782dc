//! Issue 31, parts 3 and 5: requests that end, end (a 408 stores nothing, a retried POST with
//! its Idempotency-Key gets the first one's resource, the diagnosis permit is the work's), and
//! slots and budgets that cannot be held idle (stalled bodies closed at the read timeout, the
//! JSON limit answered before the body is read, one client's share of the places).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::machines::{count, drawn_rig, gauge, machine_body, measurement, record};
use super::{TestServer, simulation};

async fn new_machine(server: &TestServer, name: &str) -> String {
    let response = server.post_json("/v1/machines", &machine_body(name)).await;
    assert_eq!(response.status(), 201);
    let machine: Value = response.json().await.unwrap();
    machine["id"].as_str().unwrap().to_owned()
}

/// Polls /metrics until no measurement diagnosis runs; the most that ran at once.
async fn diagnoses_settled(server: &TestServer) -> f64 {
    let started = Instant::now();
    loop {
        let text = server.metrics().await;
        let running = gauge(&text, "rotordiag_measurement_diagnoses_running ");
        if running == Some(0.0) {
            return gauge(&text, "rotordiag_measurement_diagnoses_running_peak ").unwrap();
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "diagnoses still running after 300 s: {running:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test]
async fn measurements_timed_out_store_nothing_and_their_diagnoses_keep_their_permits() {
    let mut server = TestServer::start("timeout-stores-nothing", |c| {
        c.request_timeout = 1.0;
        c.max_running = Some(1);
        // Half the default population: seconds each, still.
        c.population_rigs = 64;
    })
    .await;
    let machine = new_machine(&server, "timeouts").await;
    let rig = drawn_rig(3);
    // Three new operating points: each simulates its population, far longer than 1 s.
    let mut posts = Vec::new();
    for (k, lp) in [1700.0, 2000.0, 2300.0].into_iter().enumerate() {
        let (samples, _) = record(&rig, lp, k as u64);
        let body = measurement(&samples, lp, "2026-12-16T13:04:00Z");
        let client = server.client.clone();
        let url = server.url(&format!("/v1/machines/{machine}/measurements"));
        posts.push(tokio::spawn(async move {
            client.post(url).json(&body).send().await.unwrap().status()
        }));
    }
    for post in posts {
        assert_eq!(post.await.unwrap(), 408);
    }
    let peak = diagnoses_settled(&server).await;
    assert_eq!(
        count(&server, &machine).await,
        0,
        "a measurement answered 408 was stored"
    );
    assert_eq!(
        peak, 1.0,
        "more measurement diagnoses ran at once than --max-running 1"
    );
    server.stop().await;
}

#[tokio::test]
async fn a_retried_measurement_with_its_idempotency_key_gets_the_first_ones_resource() {
    // A population of 8 rigs: the retry's answer is what is tested, not the verdict.
    let mut server = TestServer::start("idempotent-measurement", |c| c.population_rigs = 8).await;
    let machine = new_machine(&server, "retries").await;
    let (samples, _) = record(&drawn_rig(5), 2000.0, 1);
    let body = measurement(&samples, 2000.0, "2026-12-16T13:04:00Z");
    let url = server.url(&format!("/v1/machines/{machine}/measurements"));
    let post = |body: Value, key: &'static str| {
        let request = server.client.post(&url).header("idempotency-key", key);
        async move { request.json(&body).send().await.unwrap() }
    };
    let first = post(body.clone(), "retry-1").await;
    assert_eq!(first.status(), 201);
    let first: Value = first.json().await.unwrap();
    let again = post(body.clone(), "retry-1").await;
    assert_eq!(again.status(), 201);
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    assert_eq!(count(&server, &machine).await, 1, "the retry stored twice");
    // The same key with another body.
    let mut other = body.clone();
    other["taken_at"] = json!("2026-12-16T14:00:00Z");
    let refused = post(other, "retry-1").await;
    assert_eq!(refused.status(), 422);
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["field"], "Idempotency-Key", "{problem}");
    assert_eq!(count(&server, &machine).await, 1);
    server.stop().await;
}

#[tokio::test]
async fn a_retried_job_with_its_idempotency_key_is_the_same_job() {
    let mut server = TestServer::start("idempotent-job", |_| {}).await;
    let body = simulation(1.5);
    let post = |body: Value, key: &'static str| {
        let request = server
            .client
            .post(server.url("/v1/simulations"))
            .header("idempotency-key", key);
        async move { request.json(&body).send().await.unwrap() }
    };
    let first = post(body.clone(), "job-1").await;
    assert_eq!(first.status(), 202);
    let first: Value = first.json().await.unwrap();
    let again = post(body.clone(), "job-1").await;
    assert!([200, 202].contains(&again.status().as_u16()));
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    let mut other = body.clone();
    other["record_time"] = json!(0.5);
    let refused = post(other, "job-1").await;
    assert_eq!(refused.status(), 422);
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["field"], "Idempotency-Key", "{problem}");
    // Without a key, the same body is a new job.
    let fresh = server.post_json("/v1/simulations", &body).await;
    assert_eq!(fresh.status(), 202);
    let (_, jobs) = server.get("/v1/jobs").await;
    assert_eq!(jobs["total"], 2, "{jobs}");
    server.stop().await;
}

/// A POST of a chunked JSON body whose headers go out, then `sent` bytes of its body in one
/// chunk, then nothing, from the loopback address `from` (127.0.0.2, say) or the default: the
/// stream, to read the answer from.
async fn stalled_post(address: &str, path: &str, sent: usize, from: Option<&str>) -> TcpStream {
    let target: std::net::SocketAddr = address.parse().unwrap();
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    if let Some(local) = from {
        socket.bind(format!("{local}:0").parse().unwrap()).unwrap();
    }
    let stream = socket.connect(target).await.unwrap().into_std().unwrap();
    stream.set_nonblocking(false).unwrap();
    let mut stream = stream;
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: {address}\r\ncontent-type: application/json\r\ntransfer-encoding: chunked\r\n\r\n"
    );
    stream.write_all(head.as_bytes()).unwrap();
    if sent > 0 {
        let chunk = format!("{sent:x}\r\n{}\r\n", " ".repeat(sent));
        stream.write_all(chunk.as_bytes()).unwrap();
    }
    stream
}

/// The status line of the answer on `stream`, or what went wrong reading it.
fn status_line(stream: &mut TcpStream) -> String {
    let mut answer = Vec::new();
    let mut buffer = [0u8; 1024];
    while !answer.windows(2).any(|w| w == b"\r\n") {
        match stream.read(&mut buffer) {
            Ok(0) => return format!("closed unanswered: {:?}", String::from_utf8_lossy(&answer)),
            Ok(n) => answer.extend_from_slice(&buffer[..n]),
            Err(e) => return format!("no answer: {e}"),
        }
    }
    let text = String::from_utf8_lossy(&answer).into_owned();
    text.lines().next().unwrap_or_default().to_owned()
}

#[tokio::test]
async fn stalled_bodies_are_closed_at_the_read_timeout_and_block_no_one_meanwhile() {
    let mut server = TestServer::start("stalled-bodies", |c| c.body_read_timeout = 2.0).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let mut stalled = Vec::new();
    for _ in 0..4 {
        stalled.push(stalled_post(&address, "/v1/simulations", 0, None).await);
    }
    // Give the four time to be taken in: each once counted at the 64 MiB upload limit.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let response = server.post_json("/v1/simulations", &simulation(1.5)).await;
    assert_eq!(
        response.status(),
        202,
        "a well-behaved POST was refused while four bodies stalled: {}",
        response.text().await.unwrap()
    );
    let answers = tokio::task::spawn_blocking(move || {
        stalled
            .into_iter()
            .map(|mut stream| status_line(&mut stream))
            .collect::<Vec<_>>()
    })
    .await
    .unwrap();
    for answer in answers {
        assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    }
    server.stop().await;
}

#[tokio::test]
async fn a_json_body_over_the_limit_is_answered_413_before_it_ends() {
    let mut server = TestServer::start("json-limit-early", |c| c.json_body_limit = 1024).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    // 2 KiB sent, the body never ended: the limit must answer without waiting for more.
    let mut stream = stalled_post(&address, "/v1/simulations", 2048, None).await;
    let answer = tokio::task::spawn_blocking(move || status_line(&mut stream))
        .await
        .unwrap();
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    server.stop().await;
}

#[tokio::test]
async fn one_client_cannot_take_every_place() {
    let mut server = TestServer::start("client-share", |c| {
        c.max_concurrent_requests = 4;
        c.body_read_timeout = 30.0;
    })
    .await;
    let address = server.base.trim_start_matches("http://").to_owned();
    // Four stalled bodies from 127.0.0.2: it holds two places, its share; two are refused.
    let mut stalled = Vec::new();
    for _ in 0..4 {
        stalled.push(stalled_post(&address, "/v1/simulations", 0, Some("127.0.0.2")).await);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let response = server.post_json("/v1/simulations", &simulation(1.5)).await;
    assert_eq!(
        response.status(),
        202,
        "another client was refused while one held stalled bodies: {}",
        response.text().await.unwrap()
    );
    let refused = tokio::task::spawn_blocking(move || {
        stalled
            .into_iter()
            .take(4)
            .map(|mut stream| {
                stream
                    .set_read_timeout(Some(Duration::from_millis(500)))
                    .unwrap();
                status_line(&mut stream)
            })
            .filter(|answer| answer.starts_with("HTTP/1.1 503"))
            .count()
    })
    .await
    .unwrap();
    assert_eq!(refused, 2, "the client's share of 4 places is 2");
    server.stop().await;
}

#[tokio::test]
async fn concurrent_posts_with_one_idempotency_key_make_one_job() {
    let mut server = TestServer::start("idempotent-race", |_| {}).await;
    let body = simulation(1.5);
    let posts: Vec<_> = (0..8)
        .map(|_| {
            let request = server
                .client
                .post(server.url("/v1/simulations"))
                .header("idempotency-key", "race-1")
                .json(&body);
            tokio::spawn(async move {
                let response = request.send().await.unwrap();
                let status = response.status().as_u16();
                (status, response.json::<Value>().await.unwrap())
            })
        })
        .collect();
    let mut ids = std::collections::HashSet::new();
    for post in posts {
        let (status, answer) = post.await.unwrap();
        match status {
            200 | 202 => {
                ids.insert(answer["id"].as_str().unwrap().to_owned());
            }
            409 => assert_eq!(answer["field"], "Idempotency-Key", "{answer}"),
            other => panic!("{other}: {answer}"),
        }
    }
    assert_eq!(ids.len(), 1, "{ids:?}");
    let (_, jobs) = server.get("/v1/jobs").await;
    assert_eq!(jobs["total"], 1, "{jobs}");
    server.stop().await;
}
