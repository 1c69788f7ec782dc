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
