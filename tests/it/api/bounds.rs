//! Resource bounds: a job's memory estimated before it runs, a bound on requests handled at
//! once, and a slow client that cannot hold a worker past the request timeout.

use std::time::Duration;

use serde_json::{Value, json};
use std::io::{Read, Write};

use super::TestServer;

#[tokio::test]
async fn a_job_needing_more_memory_than_the_cap_is_refused_up_front() {
    let mut server = TestServer::start("memory", |c| c.max_job_memory = 1_000_000).await;
    let mut small = json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": 0.1, "record_time": 2, "channels": [{"node": 7, "direction": "y"}, {"node": 5, "direction": "y"}]});
    let response = server.post_json("/v1/simulations?wait=30", &small).await;
    assert_eq!(
        response.status(),
        200,
        "2 channels × 10 000 samples fit in 1 MB"
    );
    small["channels"] = json!([]); // the default: 8 channels
    let response = server.post_json("/v1/simulations", &small).await;
    assert_eq!(response.status(), 422);
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "channels");
    assert!(
        problem["detail"].as_str().unwrap().contains("1000000"),
        "{problem}"
    );
    server.stop().await;
}

/// Holds a `/v1` request open by sending its header and part of its body; the request keeps
/// its place under the bound until the stream is dropped.
fn hold_a_request(address: &str) -> std::net::TcpStream {
    let mut stream = std::net::TcpStream::connect(address).unwrap();
    let head = format!(
        "POST /v1/simulations HTTP/1.1\r\nHost: {address}\r\ncontent-type: application/json\r\ncontent-length: 1000\r\n\r\n{{\"preset\":"
    );
    stream.write_all(head.as_bytes()).unwrap();
    stream
}

/// Polls `/v1/presets` until it is shed (or 2 s pass).
async fn shed_presets(server: &TestServer) -> Option<reqwest::Response> {
    for _ in 0..200 {
        let response = server
            .client
            .get(server.url("/v1/presets"))
            .send()
            .await
            .unwrap();
        if response.status() == 503 {
            return Some(response);
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    None
}

#[tokio::test]
async fn requests_over_the_concurrency_bound_are_shed_with_503() {
    let mut server = TestServer::start("concurrency", |c| c.max_concurrent_requests = 1).await;
    let held = hold_a_request(server.base.trim_start_matches("http://"));
    let shed = shed_presets(&server)
        .await
        .expect("a request was shed while the slow one held the only place");
    assert!(shed.headers().contains_key("retry-after"));
    assert_eq!(
        shed.json::<Value>().await.unwrap()["code"],
        "too_many_requests"
    );
    // Health stays answerable meanwhile.
    assert_eq!(server.get("/healthz").await.0, 200);
    drop(held);
    let mut answered = false;
    for _ in 0..200 {
        if server.get("/v1/presets").await.0 == 200 {
            answered = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(answered, "the place came back once the slow request went");
    server.stop().await;
}

/// 64 clients on `?wait=30` took every `/v1` place for 30 s. Now a request gives up its place
/// before it waits: with one place, a waiting submission leaves room for others.
#[tokio::test]
async fn a_waiting_request_does_not_hold_a_place_under_the_bound() {
    let mut server = TestServer::start("wait-slot", |c| {
        c.max_concurrent_requests = 1;
        super::admit_long_jobs(c);
    })
    .await;
    let waiting = {
        let client = server.client.clone();
        let url = server.url("/v1/simulations?wait=20");
        tokio::spawn(async move {
            loop {
                // Shed while the test's own polling holds the one place: try again.
                let response = client
                    .post(&url)
                    // Long enough to be still running when the test looks (seconds), short
                    // enough to end inside the wait.
                    .json(&super::simulation(super::LONG_JOB_SECONDS / 5.0))
                    .send()
                    .await;
                let status = response.unwrap().status();
                if status != 503 {
                    return status;
                }
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        })
    };
    // Wait until the job exists, so the submission is past its work and waiting.
    let mut submitted = false;
    for _ in 0..1000 {
        let (status, page) = server.get("/v1/jobs").await;
        if status == 200 && page["total"] == 1 {
            submitted = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(
        submitted,
        "the job list never answered with the waiting job"
    );
    assert!(
        shed_presets(&server).await.is_none(),
        "a request was shed while the only other one was waiting on its job"
    );
    assert_eq!(waiting.await.unwrap(), 200);
    server.stop().await;
}

#[tokio::test]
async fn a_slow_client_is_cut_off_at_the_request_timeout() {
    let mut server = TestServer::start("slow-client", |c| c.request_timeout = 1.0).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let answer = tokio::task::spawn_blocking(move || {
        let mut stream = std::net::TcpStream::connect(&address).unwrap();
        stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        // Headers promising 1000 bytes, then 10 of them, then nothing.
        let head = format!("POST /v1/simulations HTTP/1.1\r\nHost: {address}\r\ncontent-type: application/json\r\ncontent-length: 1000\r\n\r\n{{\"preset\":");
        stream.write_all(head.as_bytes()).unwrap();
        let mut answer = Vec::new();
        let mut buffer = [0u8; 4096];
        loop {
            match stream.read(&mut buffer) {
                Ok(0) => break,
                Ok(n) => answer.extend_from_slice(&buffer[..n]),
                Err(e) => panic!("the server held the slow client past 10 s: {e}"),
            }
            if answer.windows(4).any(|w| w == b"\r\n\r\n") && answer.ends_with(b"}") {
                break;
            }
        }
        answer
    })
    .await
    .unwrap();
    let text = String::from_utf8_lossy(&answer);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.contains("application/problem+json"), "{text}");
    server.stop().await;
}

#[tokio::test]
async fn many_concurrent_large_uploads_stay_within_the_body_limit_and_the_bound() {
    let mut server = TestServer::start("uploads", |c| {
        c.upload_body_limit = 2 << 20;
        c.max_concurrent_requests = 4;
        // One client here: its share is every place.
        c.max_requests_per_client = Some(4);
    })
    .await;
    // About 1 MB of CSV: 60 000 samples at 1 kHz of two shaft lines.
    let tau = std::f64::consts::TAU;
    let csv: String = std::iter::once("t,x\n".to_owned())
        .chain((0..60_000).map(|n| {
            let t = n as f64 / 1000.0;
            let x = (tau * 33.3 * t).sin() + 0.7 * (tau * 52.7 * t).sin();
            format!("{t:.3},{x:.9}\n")
        }))
        .collect();
    let upload = |body: String| {
        let client = server.client.clone();
        let url = server.url("/v1/diagnoses");
        tokio::spawn(async move {
            let form = reqwest::multipart::Form::new().part(
                "file",
                reqwest::multipart::Part::bytes(body.into_bytes()).file_name("big.csv"),
            );
            let response = client.post(url).multipart(form).send().await.unwrap();
            response.status().as_u16()
        })
    };
    let tasks: Vec<_> = (0..24).map(|_| upload(csv.clone())).collect();
    let mut counts = std::collections::BTreeMap::new();
    for task in tasks {
        *counts.entry(task.await.unwrap()).or_insert(0) += 1;
    }
    assert!(counts.keys().all(|s| *s == 200 || *s == 503), "{counts:?}");
    assert!(counts.get(&200).copied().unwrap_or(0) >= 4, "{counts:?}");
    // Over the upload limit: 413, not read to the end.
    let too_big = upload(csv.repeat(3)).await.unwrap();
    assert_eq!(too_big, 413);
    assert_eq!(server.get("/healthz").await.0, 200);
    server.stop().await;
}
