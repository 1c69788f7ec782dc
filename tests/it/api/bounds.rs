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

#[tokio::test]
async fn requests_over_the_concurrency_bound_are_shed_with_503() {
    let mut server = TestServer::start("concurrency", |c| c.max_concurrent_requests = 1).await;
    let slow = {
        let client = server.client.clone();
        let url = server.url("/v1/simulations?wait=20");
        tokio::spawn(async move {
            client
                .post(url)
                .json(&super::simulation(40.0))
                .send()
                .await
                .unwrap()
                .status()
        })
    };
    let mut shed = None;
    for _ in 0..200 {
        let response = server
            .client
            .get(server.url("/v1/presets"))
            .send()
            .await
            .unwrap();
        if response.status() == 503 {
            shed = Some(response);
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let shed = shed.expect("a request was shed while the slow one held the only place");
    assert!(shed.headers().contains_key("retry-after"));
    assert_eq!(
        shed.json::<Value>().await.unwrap()["code"],
        "too_many_requests"
    );
    // Health stays answerable meanwhile.
    assert_eq!(server.get("/healthz").await.0, 200);
    assert_eq!(slow.await.unwrap(), 200);
    assert_eq!(
        server
            .client
            .get(server.url("/v1/presets"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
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
