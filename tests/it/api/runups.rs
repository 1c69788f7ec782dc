//! A measured run-up uploaded to `POST /v1/cascades`: its cascade as a job, drawn by the
//! cascade plots; with a machine, beside the model's cascade over the same speeds.

use reqwest::multipart::{Form, Part};
use serde_json::{Value, json};

use super::TestServer;
use super::errors::problem;
use crate::diagnosis::runup::runup_csv;

const TACH: &str = r#"{"lp": "tach_lp", "hp": "tach_hp", "pulses_per_rev": 2}"#;

/// The run-up's upload with the tach channels and the `extra` text parts.
fn upload(extra: &[(&str, &str)]) -> Form {
    let mut form = Form::new()
        .part(
            "file",
            Part::bytes(runup_csv().into_bytes()).file_name("runup.csv"),
        )
        .text("channel", "vib_7y")
        .text("tach", TACH);
    for (name, value) in extra {
        form = form.text((*name).to_owned(), (*value).to_owned());
    }
    form
}

async fn post(server: &TestServer, path: &str, form: Form) -> reqwest::Response {
    server
        .client
        .post(server.url(path))
        .multipart(form)
        .send()
        .await
        .unwrap()
}

/// GETs an SVG that parses as XML; every `<text>` in it, trimmed.
async fn svg(server: &TestServer, path: &str) -> Vec<String> {
    let response = server.client.get(server.url(path)).send().await.unwrap();
    assert_eq!(response.status(), 200, "{path}");
    assert_eq!(response.headers()["content-type"], "image/svg+xml");
    let text = response.text().await.unwrap();
    let document = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    document
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or_default().trim().to_owned())
        .collect()
}

fn has(texts: &[String], wanted: &str) -> bool {
    texts.iter().any(|t| t.starts_with(wanted))
}

/// A measured cascade: 14 windows of 2 s, each a point at its mean speeds (1.58 apart), on
/// the grid of a 2 s record up to `max_hz`, with the N1 line tracked at every window and
/// rising through the sweep's speeds.
fn check_measured(cascade: &Value, max_hz: f64) {
    let points = cascade["points"].as_array().unwrap();
    assert_eq!(points.len(), 14, "{}", cascade["frequencies"]);
    assert_eq!(cascade["frequencies"]["resolution_hz"], 0.5);
    let top = cascade["frequencies"]["max_frequency_hz"].as_f64().unwrap();
    assert!(top <= max_hz && top > max_hz - 0.5, "{top}");
    let lp: Vec<f64> = points
        .iter()
        .map(|p| p["speeds_rpm"]["lp"].as_f64().unwrap())
        .collect();
    assert!(lp.windows(2).all(|w| w[1] > w[0]), "{lp:?}");
    assert!((lp[0] - 1443.75).abs() < 3.0, "{lp:?}");
    for p in points {
        let ratio =
            p["speeds_rpm"]["hp"].as_f64().unwrap() / p["speeds_rpm"]["lp"].as_f64().unwrap();
        assert!((ratio - 1.58).abs() < 0.003, "{ratio}");
        let channel = &p["channels"][0];
        assert_eq!(channel["node"], 7);
        assert_eq!(channel["direction"], "y");
        assert_eq!(
            channel["amplitudes"].as_array().unwrap().len() as u64,
            cascade["frequencies"]["bins"].as_u64().unwrap()
        );
    }
    let n1 = cascade["components"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["label"] == "N1")
        .expect("an N1 track");
    assert!(
        n1["amplitudes"]
            .as_array()
            .unwrap()
            .iter()
            .all(Value::is_f64),
        "{n1}"
    );
    let rubbing = points
        .iter()
        .filter(|p| p["channels"][0]["verdict"]["reading"] == "rub")
        .count();
    assert!((1..=7).contains(&rubbing), "{rubbing} windows read rub");
}

#[tokio::test]
async fn a_measured_run_up_is_a_cascade_job_drawn_as_a_simulated_one_is() {
    let mut server = TestServer::start("runup-cascade", |_| {}).await;
    let form = upload(&[("node", "7"), ("max_frequency_hz", "200")]);
    let response = post(&server, "/v1/cascades?wait=60", form).await;
    assert_eq!(response.status(), 200);
    let job: Value = response.json().await.unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    assert_eq!(job["kind"], "cascade");
    check_measured(&job["result"], 200.0);
    assert!(job["result"].get("measured").is_none());
    let id = job["id"].as_str().unwrap();
    let cascade = svg(&server, &format!("/v1/jobs/{id}/plots/cascade.svg")).await;
    assert!(has(&cascade, "Spectrum cascade, node 7 y"), "{cascade:?}");
    assert!(
        has(&cascade, "N2-N1") || has(&cascade, "2N1"),
        "{cascade:?}"
    );
    svg(
        &server,
        &format!("/v1/jobs/{id}/plots/cascade.svg?style=heatmap"),
    )
    .await;
    let tracks = svg(&server, &format!("/v1/jobs/{id}/plots/tracks.svg")).await;
    assert!(has(&tracks, "Tracked lines against speed"), "{tracks:?}");
    assert!(tracks.iter().any(|t| t == "N1"), "{tracks:?}");
    svg(
        &server,
        &format!("/v1/jobs/{id}/plots/spectrum.svg?point=6"),
    )
    .await;
    let missing = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/plots/cascade.svg?source=model")))
        .send()
        .await
        .unwrap();
    let body = problem(missing, 409).await;
    assert_eq!(body["field"], "source", "{body}");
    server.stop().await;
}

#[tokio::test]
async fn a_measured_run_up_beside_the_models_cascade_over_the_same_speeds() {
    let mut server = TestServer::start("runup-compare", |c| c.max_running = Some(2)).await;
    let form = upload(&[("preset", "dual-rotor-rig"), ("node", "7")]);
    let response = post(&server, "/v1/cascades", form).await;
    assert_eq!(response.status(), 202);
    let job: Value = response.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    let job = server
        .wait_for_job(
            &id,
            std::time::Duration::from_secs(600),
            super::is_state("succeeded"),
        )
        .await;
    let result = &job["result"];
    check_measured(&result["measured"], 250.0);
    let model = result["points"].as_array().unwrap();
    let measured = result["measured"]["points"].as_array().unwrap();
    assert_eq!(model.len(), measured.len());
    for (m, s) in measured.iter().zip(model) {
        assert_eq!(m["speeds_rpm"], s["speeds_rpm"]);
        assert!(s["channels"][0]["verdict"].is_object(), "{s}");
    }
    assert_eq!(result["frequencies"], result["measured"]["frequencies"]);
    assert!(result["threads"].as_u64().unwrap() >= 1);
    let model_svg = svg(&server, &format!("/v1/jobs/{id}/plots/cascade.svg")).await;
    let measured_svg = svg(
        &server,
        &format!("/v1/jobs/{id}/plots/cascade.svg?source=measured"),
    )
    .await;
    assert_ne!(model_svg, measured_svg);
    svg(
        &server,
        &format!("/v1/jobs/{id}/plots/tracks.svg?source=measured"),
    )
    .await;
    let bad = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/plots/tracks.svg?source=both")))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(bad, 400).await["field"], "source");
    server.stop().await;
}

#[tokio::test]
async fn a_run_up_upload_is_refused_naming_its_part() {
    let mut server = TestServer::start("runup-refused", |_| {}).await;
    for (extra, status, field) in [
        (vec![("preset", "dual-rotor-rig")], 422, "node"),
        (vec![("max_frequency_hz", "lots")], 422, "max_frequency_hz"),
        (vec![("max_frequency_hz", "-5")], 422, "max_frequency_hz"),
        (vec![("reference_rpm", "2000:3160")], 400, "reference_rpm"),
        (
            vec![("preset", "no-such-rig"), ("node", "7")],
            422,
            "preset",
        ),
    ] {
        let response = post(&server, "/v1/cascades", upload(&extra)).await;
        let body = problem(response, status).await;
        assert_eq!(body["field"], field, "{extra:?}: {body}");
    }
    let form = Form::new()
        .part(
            "file",
            Part::bytes(runup_csv().into_bytes()).file_name("runup.csv"),
        )
        .text("channel", "vib_7y")
        .text("tach", r#"{"lp": "keyphasor", "hp": "tach_hp"}"#);
    let body = problem(post(&server, "/v1/cascades", form).await, 422).await;
    assert_eq!(body["field"], "tach.lp.channel", "{body}");
    server.stop().await;
}

#[tokio::test]
async fn a_machines_run_up_measurement_gives_its_health_the_rubs_speed_band() {
    let mut server = TestServer::start("runup-machine", |_| {}).await;
    let machine = json!({
        "name": "rig under run-up",
        "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y"}],
    });
    let response = server.post_json("/v1/machines", &machine).await;
    assert_eq!(response.status(), 201);
    let id = response.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let (status, health) = server.get(&format!("/v1/machines/{id}/health")).await;
    assert_eq!(status, 200, "{health}");
    assert!(health["rub_speed_range_rpm"].is_null(), "{health}");
    assert!(
        health["sensors"][0]["rub_speed_range_rpm"].is_null(),
        "{health}"
    );

    let form = upload(&[("sensor", "7y")]);
    let response = post(&server, &format!("/v1/machines/{id}/measurements"), form).await;
    let status = response.status();
    let stored: Value = response.json().await.unwrap();
    assert_eq!(status, 201, "{stored}");
    let report = &stored["report"];
    assert_eq!(report["speeds"]["source"], "tach");
    assert_eq!(report["runup"]["windows"].as_array().unwrap().len(), 14);
    let band = report["runup"]["rub_speed_range_rpm"].clone();
    let low = band[0].as_f64().expect("a rub band");
    assert!((low - 2100.0).abs() <= 100.0, "{band}");
    let mid = stored["id"].as_str().unwrap().to_owned();

    let (_, health) = server.get(&format!("/v1/machines/{id}/health")).await;
    let sensor = &health["sensors"][0];
    assert_eq!(sensor["rub_speed_range_rpm"], band, "{health}");
    assert_eq!(sensor["latest_runup"], mid.as_str(), "{health}");
    assert_eq!(health["rub_speed_range_rpm"], band, "{health}");

    // Diagnosed again without its tach (not kept): still a run-up, its speeds tracked.
    let response = server
        .client
        .post(server.url(&format!("/v1/machines/{id}/measurements/{mid}/rediagnose")))
        .send()
        .await
        .unwrap();
    let status = response.status();
    let again: Value = response.json().await.unwrap();
    assert_eq!(status, 200, "{again}");
    assert_eq!(again["report"]["speeds"]["source"], "estimated");
    let band = &again["report"]["runup"]["rub_speed_range_rpm"];
    assert!(
        (band[0].as_f64().unwrap() - 2100.0).abs() <= 100.0,
        "{band}"
    );

    // A tach channel the file lacks is refused, naming it; nothing is stored.
    let form = Form::new()
        .part(
            "file",
            Part::bytes(runup_csv().into_bytes()).file_name("runup.csv"),
        )
        .text("channel", "vib_7y")
        .text("sensor", "7y")
        .text("tach", r#"{"lp": "keyphasor", "hp": "tach_hp"}"#);
    let body = problem(
        post(&server, &format!("/v1/machines/{id}/measurements"), form).await,
        422,
    )
    .await;
    assert_eq!(body["field"], "tach.lp.channel", "{body}");
    let (_, page) = server.get(&format!("/v1/machines/{id}/measurements")).await;
    assert_eq!(page["measurements"].as_array().unwrap().len(), 1, "{page}");
    server.stop().await;
}
