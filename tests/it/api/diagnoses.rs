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

/// An upload of several value columns names the one to read: without `channel` it is
/// refused (422, field `channel`) with the list of columns, never guessed; its time column
/// is found by its values, whatever its header.
#[tokio::test]
async fn a_multipart_csv_of_several_columns_needs_its_channel() {
    let mut server = TestServer::start("diagnose-csv-columns", |_| {}).await;
    let csv: String = std::iter::once("Zeit,probe_a,probe_b\n".to_owned())
        .chain(
            rig_signal()
                .iter()
                .enumerate()
                .map(|(n, x)| format!("{:.4},{x:e},{x:e}\n", n as f64 / RATE)),
        )
        .collect();
    let post = |channel: Option<&str>| {
        let mut form = Form::new().part(
            "file",
            Part::bytes(csv.clone().into_bytes()).file_name("run.csv"),
        );
        if let Some(channel) = channel {
            form = form.text("channel", channel.to_owned());
        }
        server
            .client
            .post(server.url("/v1/diagnoses"))
            .multipart(form)
            .send()
    };
    let refused = post(None).await.unwrap();
    let problem = super::errors::problem(refused, 422).await;
    assert_eq!(problem["field"], "channel");
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("[\"probe_a\", \"probe_b\"]"), "{detail}");
    let chosen = post(Some("probe_b")).await.unwrap();
    assert_eq!(chosen.status(), 200);
    check_report(&chosen.json().await.unwrap());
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

/// The preset measured at node 7 (y) with its nominal rub limiter: a simulation's waveform.
async fn measured_rub(server: &TestServer) -> (Vec<f64>, f64) {
    let body = json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2400, "hp": 3720},
        "sample_rate_hz": 2000, "channels": [{"node": 7, "direction": "y"}],
        "include_waveforms": true});
    let job = super::run_to_end(server, &body).await;
    let samples = super::waveform(server, &job, 0).await;
    (
        samples,
        job["result"]["rub"][0]["contact_fraction"]
            .as_f64()
            .unwrap(),
    )
}

#[tokio::test]
async fn a_diagnosis_with_its_machine_is_judged_against_the_machines_family() {
    // Half the default population (`--population-rigs`), which the job keeps.
    let rigs = rotordiag::assessment::DEFAULT_RIGS / 2;
    let mut server = TestServer::start("diagnose-model", |c| c.population_rigs = rigs).await;
    let (samples, contact) = measured_rub(&server).await;
    assert!(
        contact > 0.1,
        "the nominal limiter touches at 2400 rpm: {contact}"
    );
    // A healthy reference of the same machine at other speeds: the preset without its limiter.
    let mut healthy =
        serde_json::to_value(rotordiag::model::preset("dual-rotor-rig").unwrap()).unwrap();
    healthy["rubs"] = json!([]);
    let reference = json!({"system": healthy, "speeds_rpm": {"lp": 2100, "hp": 3255},
        "sample_rate_hz": 2000, "channels": [{"node": 7, "direction": "y"}],
        "include_waveforms": true});
    let reference =
        super::waveform(&server, &super::run_to_end(&server, &reference).await, 0).await;
    let body = json!({"samples": samples, "sample_rate_hz": 2000, "preset": "dual-rotor-rig",
        "node": 7, "n1_rpm": 2400, "n2_rpm": 3720,
        "references": [{"samples": reference, "sample_rate_hz": 2000, "n1_rpm": 2100, "n2_rpm": 3255}]});

    let accepted = server.post_json("/v1/diagnoses", &body).await;
    assert_eq!(accepted.status(), 202);
    let location = accepted.headers()["location"].to_str().unwrap().to_owned();
    let job: Value = accepted.json().await.unwrap();
    assert_eq!(job["kind"], "diagnosis");
    assert_eq!(location, job["href"]);
    let id = job["id"].as_str().unwrap().to_owned();
    let ended = server
        .wait_for_job(&id, std::time::Duration::from_secs(300), |j| {
            j["state"] != "queued" && j["state"] != "running"
        })
        .await;
    assert_eq!(ended["state"], "succeeded", "{ended}");
    assert_eq!(ended["progress"], 1.0);
    let verdict = &ended["result"]["verdict"];
    assert_eq!(verdict["basis"], "model", "{verdict}");
    assert_ne!(verdict["reading"], "healthy", "{verdict}");
    let p = verdict["probability"].as_f64().unwrap();
    assert!(p > 0.5, "{verdict}");
    assert!(
        verdict["false_alarm_rate"].as_f64().unwrap() <= 0.5,
        "{verdict}"
    );
    // The service's population, and a second round of half as many near the reference.
    assert_eq!(verdict["population"]["rigs"], rigs + rigs / 2, "{verdict}");
    // Calibrated on the reference: the rigs that read like it there weigh more, and at
    // least 32 effectively remain.
    assert_eq!(verdict["population"]["references"], 1, "{verdict}");
    let effective = verdict["population"]["effective_rigs"].as_f64().unwrap();
    let most = (rigs + rigs / 2) as f64;
    assert!((32.0 - 1e-9..=most).contains(&effective), "{verdict}");
    let calibration = &verdict["population"]["calibration"];
    assert_eq!(calibration["references"], 1, "{verdict}");
    let parameters = calibration["parameters"].as_array().unwrap();
    assert!(parameters.iter().any(|p| p["name"] == "rubs[0].clearance"));
    for parameter in parameters {
        let (low, high) = (
            parameter["prior"][0].as_f64().unwrap(),
            parameter["prior"][1].as_f64().unwrap(),
        );
        let fitted = &parameter["posterior"];
        let (a, v, b) = (
            fitted["low"].as_f64().unwrap(),
            fitted["value"].as_f64().unwrap(),
            fitted["high"].as_f64().unwrap(),
        );
        assert!(low <= a && a <= v && v <= b && b <= high, "{parameter}");
    }
    assert!(
        verdict["estimate"]["contact_fraction"]["value"]
            .as_f64()
            .unwrap()
            > 0.0,
        "{verdict}"
    );
    assert!(!verdict["evidence"].as_array().unwrap().is_empty());
    // The labels are those of any diagnosis, the bearings' VC lines included.
    assert!(
        ended["result"]["peaks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["label"] == "N1")
    );

    let plot = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/plots/spectrum.svg")))
        .send()
        .await
        .unwrap();
    assert_eq!(plot.status(), 200);
    assert!(plot.text().await.unwrap().starts_with("<svg"));
    let orbit = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/plots/orbit.svg")))
        .send()
        .await
        .unwrap();
    assert_eq!(orbit.status(), 409);
    server.stop().await;
}

/// A diagnosis job's population has the service's `--population-rigs`, kept in the job, and a
/// second diagnosis of the same record at the same point judges against the population kept
/// from the first: the same verdict.
#[tokio::test]
async fn a_diagnosis_job_is_judged_against_the_services_population_size() {
    let mut server = TestServer::start("diagnose-rigs", |c| c.population_rigs = 12).await;
    let (samples, _) = measured_rub(&server).await;
    let body = json!({"samples": samples, "sample_rate_hz": 2000, "preset": "dual-rotor-rig",
        "node": 7, "n1_rpm": 2400, "n2_rpm": 3720});
    let mut verdicts = Vec::new();
    for _ in 0..2 {
        let accepted = server.post_json("/v1/diagnoses", &body).await;
        assert_eq!(accepted.status(), 202);
        let job: Value = accepted.json().await.unwrap();
        let id = job["id"].as_str().unwrap().to_owned();
        let ended = server
            .wait_for_job(&id, std::time::Duration::from_secs(120), |j| {
                j["state"] != "queued" && j["state"] != "running"
            })
            .await;
        assert_eq!(ended["state"], "succeeded", "{ended}");
        let verdict = ended["result"]["verdict"].clone();
        assert_eq!(verdict["population"]["rigs"], 12, "{verdict}");
        verdicts.push(verdict);
    }
    assert_eq!(verdicts[0], verdicts[1]);
    server.stop().await;
}

#[tokio::test]
async fn a_model_based_diagnosis_refuses_what_it_cannot_judge() {
    let mut server = TestServer::start("diagnose-model-bad", |_| {}).await;
    let signal: Vec<f64> = (0..2000).map(|n| (n as f64 * 0.2).sin() * 1e-6).collect();
    let base = json!({"samples": signal, "sample_rate_hz": 1000, "n1_rpm": 2400, "n2_rpm": 3720});
    let with = |extra: Value| {
        let mut body = base.clone();
        body.as_object_mut()
            .unwrap()
            .extend(extra.as_object().unwrap().clone());
        body
    };
    let mut skewed =
        serde_json::to_value(rotordiag::model::preset("dual-rotor-rig").unwrap()).unwrap();
    skewed["uncertainty"]["damping"] = json!({"low": 1.4, "high": 0.7});
    let mut no_limiter =
        serde_json::to_value(rotordiag::model::preset("dual-rotor-rig").unwrap()).unwrap();
    no_limiter["rubs"] = json!([]);
    let short: Vec<f64> = signal[..100].to_vec();
    let cases = [
        (with(json!({"node": 7})), "node", "needs the machine"),
        (
            with(json!({"node": 99, "preset": "dual-rotor-rig"})),
            "node",
            "no node with id 99",
        ),
        (
            with(
                json!({"node": 7, "preset": "dual-rotor-rig", "references": [{"samples": signal, "sample_rate_hz": 1000, "n1_rpm": 3300, "n2_rpm": 5115}]}),
            ),
            "references[0].n1_rpm",
            "at most ±30%",
        ),
        (
            with(
                json!({"node": 7, "preset": "dual-rotor-rig", "references": [{"samples": signal, "sample_rate_hz": 1000, "n1_rpm": 2400, "n2_rpm": 5000}]}),
            ),
            "references[0].n1_rpm",
            "speed ratio",
        ),
        (
            with(
                json!({"node": 7, "preset": "dual-rotor-rig", "references": [{"samples": signal, "sample_rate_hz": 1000, "n1_rpm": 2400}]}),
            ),
            "references[0].n2_rpm",
            "give it with n1_rpm",
        ),
        (
            with(json!({"node": 7, "system": skewed})),
            "system.uncertainty.damping.high",
            "between 1.4",
        ),
        (
            with(json!({"node": 7, "system": no_limiter})),
            "system.rubs",
            "rub limiter",
        ),
        (
            json!({"samples": short, "sample_rate_hz": 1000, "resolution_hz": 10, "n1_rpm": 2400, "n2_rpm": 3720, "node": 7, "preset": "dual-rotor-rig"}),
            "samples",
            "N2 − N1",
        ),
    ];
    for (body, field, words) in cases {
        let response = server.post_json("/v1/diagnoses", &body).await;
        assert_eq!(response.status(), 422, "{field}");
        let problem: Value = response.json().await.unwrap();
        assert_eq!(problem["field"], field, "{problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains(words),
            "{problem}"
        );
    }
    // ?wait= is checked on every diagnosis, a job or not.
    let response = server.post_json("/v1/diagnoses?wait=-1", &base).await;
    assert_eq!(response.status(), 400);
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "wait", "{problem}");
    // An upload's system part that is not a rotor system is a bad field, not a bad request.
    let csv: String = signal.iter().map(|x| format!("{x}\n")).collect();
    let form = Form::new()
        .part("file", Part::text(csv).file_name("signal.csv"))
        .text("sample_rate_hz", "1000")
        .text("system", "not json");
    let response = server
        .client
        .post(server.url("/v1/diagnoses"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 422);
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "system", "{problem}");
    // Repeated reference parts, their speeds in reference_rpm parts in the same order.
    let csv: String = signal.iter().map(|x| format!("{x}\n")).collect();
    for (speeds, field, words) in [
        ("2400", "references[1].n1_rpm", "N1_RPM:N2_RPM"),
        ("4000:6200", "references[1].n1_rpm", "at most ±30%"),
    ] {
        let form = Form::new()
            .part("file", Part::text(csv.clone()).file_name("signal.csv"))
            .part("reference", Part::text(csv.clone()).file_name("a.csv"))
            .part("reference", Part::text(csv.clone()).file_name("b.csv"))
            .text("reference_rpm", "2300:3565")
            .text("reference_rpm", speeds)
            .text("sample_rate_hz", "1000")
            .text("n1_rpm", "2400")
            .text("n2_rpm", "3720")
            .text("node", "7")
            .text("preset", "dual-rotor-rig");
        let response = server
            .client
            .post(server.url("/v1/diagnoses"))
            .multipart(form)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), 422, "{speeds}");
        let problem: Value = response.json().await.unwrap();
        assert_eq!(problem["field"], field, "{problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains(words),
            "{problem}"
        );
    }
    server.stop().await;
}

#[tokio::test]
async fn an_upload_with_tach_channels_is_diagnosed_as_a_run_up() {
    let csv = crate::diagnosis::runup::runup_csv();
    let mut server = TestServer::start("diagnose-runup", |_| {}).await;
    let post = |tach: &str| {
        let form = Form::new()
            .part(
                "file",
                Part::bytes(csv.clone().into_bytes()).file_name("runup.csv"),
            )
            .text("channel", "vib_7y")
            .text("tach", tach.to_owned());
        server
            .client
            .post(server.url("/v1/diagnoses"))
            .multipart(form)
            .send()
    };
    let response = post(r#"{"lp": "tach_lp", "hp": "tach_hp", "pulses_per_rev": 2}"#)
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let report: Value = response.json().await.unwrap();
    assert_eq!(report["speeds"]["source"], "tach");
    assert_eq!(report["runup"]["windows"].as_array().unwrap().len(), 14);
    let band = &report["runup"]["rub_speed_range_rpm"];
    let low = band[0].as_f64().unwrap();
    assert!((low - 2100.0).abs() <= 100.0, "{band}");

    let response = post(r#"{"lp": "keyphasor", "hp": "tach_hp"}"#)
        .await
        .unwrap();
    assert_eq!(response.status(), 422);
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "tach.lp.channel", "{problem}");
    server.stop().await;
}

/// Upload parts named by sensor (`7x`) are the record's further channels: checked as the
/// JSON body's `channels` are, each error under `channels[k]`.
#[tokio::test]
async fn upload_parts_named_by_sensor_are_further_channels() {
    let mut server = TestServer::start("diagnose-sensor-parts", |_| {}).await;
    let signal: Vec<f64> = (0..4000).map(|n| (n as f64 * 0.2).sin() * 1e-6).collect();
    let csv = |samples: &[f64]| -> String { samples.iter().map(|x| format!("{x}\n")).collect() };
    for (part, samples, status, field, words) in [
        (
            "12x",
            &signal[..],
            422,
            "channels[1].node",
            "no node with id 12",
        ),
        (
            "7x",
            &signal[..3000],
            422,
            "channels[1].samples",
            "3000 samples",
        ),
        ("7z", &signal[..], 400, "7z", "not a part this upload takes"),
    ] {
        let form = Form::new()
            .part("file", Part::text(csv(&signal)).file_name("7y.csv"))
            .part(part, Part::text(csv(samples)).file_name("other.csv"))
            .text("sample_rate_hz", "1000")
            .text("n1_rpm", "2400")
            .text("n2_rpm", "3720")
            .text("node", "7")
            .text("preset", "dual-rotor-rig");
        let response = server
            .client
            .post(server.url("/v1/diagnoses"))
            .multipart(form)
            .send()
            .await
            .unwrap();
        let code = response.status().as_u16();
        let problem: Value = response.json().await.unwrap();
        assert_eq!(code, status, "{part}: {problem}");
        assert_eq!(problem["field"], field, "{problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains(words),
            "{problem}"
        );
    }
    server.stop().await;
}
