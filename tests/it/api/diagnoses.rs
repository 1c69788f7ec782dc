//! Diagnoses from a multipart CSV, a multipart WAV and a JSON body.

use std::io::Cursor;

use reqwest::multipart::{Form, Part};
use serde_json::{Value, json};

use super::TestServer;

const RATE: f64 = 1000.0;

/// Table 2's strongest lines (docs/model.md §6), 4 s at 1 kHz.
fn rig_signal() -> Vec<f64> {
    let lines = [
        (15.94, 0.05),
        (18.0, 0.15),
        (33.89, 1.0),
        (51.89, 0.7),
        (67.78, 0.15),
        (85.72, 0.05),
    ];
    (0..4000)
        .map(|n| {
            let t = n as f64 / RATE;
            lines
                .iter()
                .map(|(f, a)| a * (std::f64::consts::TAU * f * t).cos())
                .sum::<f64>()
                * 1e-5
        })
        .collect()
}

fn check_report(report: &Value) {
    assert!(
        (report["speeds"]["n1_hz"].as_f64().unwrap() - 33.89).abs() < 0.05,
        "{report}"
    );
    assert!(
        (report["speeds"]["n2_hz"].as_f64().unwrap() - 51.89).abs() < 0.05,
        "{report}"
    );
    let labels: Vec<&str> = report["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap())
        .collect();
    // Every line is there and labelled (16-bit WAV quantisation adds a small 2N1+N2).
    for expected in ["2N1-N2", "N2-N1", "N1", "N2", "2N1", "N1+N2"] {
        assert!(labels.contains(&expected), "{expected} not in {labels:?}");
    }
    assert!(!labels.contains(&""), "an unmatched line in {labels:?}");
    assert!(report["verdict"]["rub_impact"].is_boolean());
}

#[tokio::test]
async fn a_json_body_is_diagnosed() {
    let mut server = TestServer::start("diagnose-json", |_| {}).await;
    let body = json!({"samples": rig_signal(), "sample_rate_hz": RATE});
    let response = server.post_json("/v1/diagnoses", &body).await;
    assert_eq!(response.status(), 200);
    check_report(&response.json().await.unwrap());

    // With nominal speeds and a baseline (the same signal: nothing grew).
    let body = json!({"samples": rig_signal(), "sample_rate_hz": RATE, "n1_rpm": 2030, "n2_rpm": 3110,
        "baseline": {"samples": rig_signal(), "sample_rate_hz": RATE}, "preset": "dual-rotor-rig"});
    let report: Value = server
        .post_json("/v1/diagnoses", &body)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(report["speeds"]["estimated"], false);
    assert_eq!(report["verdict"]["basis"], "baseline");
    assert_eq!(report["verdict"]["rub_impact"], false);
    server.stop().await;
}

#[tokio::test]
async fn a_diagnosis_answers_its_labelled_spectrum_as_svg_when_asked() {
    let mut server = TestServer::start("diagnose-svg", |_| {}).await;
    let body = json!({"samples": rig_signal(), "sample_rate_hz": RATE});
    for (accept, svg) in [
        ("image/svg+xml", true),
        ("application/json;q=0.5, image/svg+xml", true),
        ("application/json, image/svg+xml;q=0.9", false),
        ("*/*", false),
        ("text/html", false),
    ] {
        let response = server
            .client
            .post(server.url("/v1/diagnoses?scale=log"))
            .header("accept", accept)
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), 200, "{accept}");
        let kind = response.headers()["content-type"]
            .to_str()
            .unwrap()
            .to_owned();
        let text = response.text().await.unwrap();
        if svg {
            assert_eq!(kind, "image/svg+xml", "{accept}");
            let document = roxmltree::Document::parse(&text).unwrap();
            let words: String = document
                .descendants()
                .filter(|n| n.has_tag_name("text"))
                .filter_map(|n| n.text())
                .map(str::trim)
                .collect::<Vec<_>>()
                .join("|");
            for label in [
                "N1",
                "N2",
                "N2-N1",
                "2N1-N2",
                "Frequency (Hz)",
                "Amplitude (signal units)",
            ] {
                assert!(
                    words.split('|').any(|w| w.starts_with(label)),
                    "{label} in {words}"
                );
            }
        } else {
            assert_eq!(kind, "application/json", "{accept}");
        }
    }
    let response = server
        .client
        .post(server.url("/v1/diagnoses?scale=cubic"))
        .header("accept", "image/svg+xml")
        .json(&body)
        .send()
        .await
        .unwrap();
    let problem = super::errors::problem(response, 400).await;
    assert_eq!(problem["field"], "scale");
    server.stop().await;
}

#[tokio::test]
async fn a_multipart_csv_is_diagnosed() {
    let mut server = TestServer::start("diagnose-csv", |_| {}).await;
    let csv: String = std::iter::once("time,probe\n".to_owned())
        .chain(
            rig_signal()
                .iter()
                .enumerate()
                .map(|(n, x)| format!("{:.3},{x:e}\n", n as f64 / RATE)),
        )
        .collect();
    let form = Form::new()
        .part("file", Part::bytes(csv.into_bytes()).file_name("run.csv"))
        .text("max_order", "4")
        .text("channel", "probe");
    let response = server
        .client
        .post(server.url("/v1/diagnoses"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    check_report(&response.json().await.unwrap());
    server.stop().await;
}

#[tokio::test]
async fn a_multipart_wav_is_diagnosed() {
    let mut server = TestServer::start("diagnose-wav", |_| {}).await;
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 1000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut cursor = Cursor::new(Vec::new());
    {
        let mut writer = hound::WavWriter::new(&mut cursor, spec).unwrap();
        for x in rig_signal() {
            writer.write_sample((x / 3e-5 * 30000.0) as i16).unwrap();
        }
        writer.finalize().unwrap();
    }
    let form = Form::new().part(
        "file",
        Part::bytes(cursor.into_inner()).file_name("probe.wav"),
    );
    let response = server
        .client
        .post(server.url("/v1/diagnoses"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    check_report(&response.json().await.unwrap());
    server.stop().await;
}
