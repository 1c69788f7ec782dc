//! Cascades as jobs, and plots of every job kind: their answers and their refusals.

use std::time::Duration;

use serde_json::{Value, json};

use super::errors::problem;
use super::{TestServer, is_state};

/// A small cascade: three speeds around the paper's point, node 7 x and y.
fn cascade() -> Value {
    json!({
        "preset": "dual-rotor-rig",
        "speeds": {"range": {"lp_rpm_start": 1800, "lp_rpm_stop": 2200, "steps": 3, "speed_ratio": 1.58}},
        "transient_time": 0.3,
        "record_time": 0.5,
        "max_frequency_hz": 250,
        "channels": [{"node": 7, "direction": "x"}, {"node": 7, "direction": "y"}],
    })
}

/// GETs an SVG, checks that it is one and that it parses as XML; its text.
async fn svg(server: &TestServer, path: &str) -> String {
    let response = server.client.get(server.url(path)).send().await.unwrap();
    assert_eq!(response.status(), 200, "{path}");
    assert_eq!(
        response.headers()["content-type"],
        "image/svg+xml",
        "{path}"
    );
    let text = response.text().await.unwrap();
    let document = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(document.root_element().tag_name().name(), "svg");
    text
}

async fn plot_problem(server: &TestServer, path: &str, status: u16) -> Value {
    problem(
        server.client.get(server.url(path)).send().await.unwrap(),
        status,
    )
    .await
}

#[tokio::test]
async fn a_cascade_runs_as_one_job_and_is_drawn() {
    let mut server = TestServer::start("cascade", |c| c.max_running = Some(2)).await;
    let response = server.post_json("/v1/cascades?wait=60", &cascade()).await;
    assert_eq!(response.status(), 200);
    let job: Value = response.json().await.unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    assert_eq!(job["kind"], "cascade");
    assert_eq!(job["progress"], 1.0);
    let result = &job["result"];
    assert_eq!(
        result["threads"], 2,
        "three points on the runner's two places"
    );
    assert_eq!(result["rotors"], json!(["lp", "hp"]));
    let bins = result["frequencies"]["bins"].as_u64().unwrap() as usize;
    // 0.5 s at 5000 Hz: 2 Hz bins up to 250 Hz.
    assert_eq!(result["frequencies"]["resolution_hz"], 2.0);
    assert_eq!(bins, 126);
    let points = result["points"].as_array().unwrap();
    assert_eq!(points.len(), 3);
    for (point, lp) in points.iter().zip([1800.0, 2000.0, 2200.0]) {
        assert_eq!(point["speeds_rpm"]["lp"], lp);
        assert!((point["speeds_rpm"]["hp"].as_f64().unwrap() - 1.58 * lp).abs() < 1e-9);
        for channel in point["channels"].as_array().unwrap() {
            assert_eq!(channel["amplitudes"].as_array().unwrap().len(), bins);
        }
    }
    let id = job["id"].as_str().unwrap();
    let n1 = result["components"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["label"] == "N1" && t["direction"] == "y")
        .expect("N1 is tracked");
    assert!(
        n1["amplitudes"]
            .as_array()
            .unwrap()
            .iter()
            .all(Value::is_number)
    );

    for path in [
        "cascade.svg",
        "cascade.svg?style=heatmap&channel=7x",
        "cascade.svg?scale=log",
        "tracks.svg?channel=7y",
        "spectrum.svg?point=2&scale=log",
    ] {
        let text = svg(&server, &format!("/v1/jobs/{id}/plots/{path}")).await;
        assert!(text.contains("N1"), "{path}: the N1 line is named");
    }
    let text = svg(&server, &format!("/v1/jobs/{id}/plots/cascade.svg")).await;
    assert!(text.contains("Frequency (Hz)") && text.contains("Speed of rotor lp"));
    let text = svg(&server, &format!("/v1/jobs/{id}/plots/tracks.svg")).await;
    assert!(text.contains("Amplitude of the labelled peak (µm)"));

    // Refusals, each naming what is wrong.
    let base = format!("/v1/jobs/{id}/plots");
    let body = plot_problem(&server, &format!("{base}/orbit.svg"), 409).await;
    assert_eq!(body["field"], "kind");
    let body = plot_problem(&server, &format!("{base}/cascade.svg?channel=5y"), 404).await;
    assert_eq!(body["field"], "channel");
    assert!(
        body["detail"].as_str().unwrap().contains("7x, 7y"),
        "{body}"
    );
    let body = plot_problem(&server, &format!("{base}/spectrum.svg?point=3"), 404).await;
    assert_eq!(body["field"], "point");
    let body = plot_problem(&server, &format!("{base}/bode.svg"), 400).await;
    assert_eq!(body["field"], "file");
    let body = plot_problem(&server, &format!("{base}/cascade.png"), 400).await;
    assert_eq!(body["field"], "file");
    let body = plot_problem(&server, &format!("{base}/cascade.svg?scale=cubic"), 400).await;
    assert_eq!(body["field"], "scale");
    let body = plot_problem(&server, &format!("{base}/cascade.svg?style=3d"), 400).await;
    assert_eq!(body["field"], "style");
    let body = plot_problem(&server, &format!("{base}/cascade.svg?channel=7z"), 400).await;
    assert_eq!(body["field"], "channel");
    plot_problem(&server, "/v1/jobs/nope/plots/cascade.svg", 404).await;
    server.stop().await;
}

#[tokio::test]
async fn a_cascade_counts_finished_speeds_as_progress() {
    let mut server = TestServer::start("cascade-progress", |c| c.max_running = Some(1)).await;
    let mut body = cascade();
    body["speeds"]["range"]["steps"] = json!(4);
    // About half a second of work per speed, on one thread: progress is seen between speeds.
    body["transient_time"] = json!(15.0);
    body["record_time"] = json!(1.0);
    let response = server.post_json("/v1/cascades", &body).await;
    assert_eq!(response.status(), 202);
    let job: Value = response.json().await.unwrap();
    let id = job["id"].as_str().unwrap();
    let partial = server
        .wait_for_job(id, Duration::from_secs(60), |job| {
            let p = job["progress"].as_f64().unwrap();
            assert_ne!(
                job["state"], "succeeded",
                "ended before any progress was seen"
            );
            p > 0.0 && p < 1.0
        })
        .await;
    let progress = partial["progress"].as_f64().unwrap();
    assert_eq!(progress * 4.0, (progress * 4.0).round(), "{partial}");
    // Not drawn before it has succeeded.
    let body = plot_problem(&server, &format!("/v1/jobs/{id}/plots/cascade.svg"), 409).await;
    assert_eq!(body["code"], "job_not_succeeded");
    server
        .wait_for_job(id, Duration::from_secs(120), is_state("succeeded"))
        .await;
    server.stop().await;
}

#[tokio::test]
async fn bad_cascades_are_refused_naming_the_field() {
    let mut server = TestServer::start("cascade-errors", |c| c.max_cascade_points = 50).await;
    // (where, what, the field named)
    let cases = [
        ("/speeds/range/steps", json!(0), "speeds.range.steps"),
        ("/speeds/range/steps", json!(51), "speeds"),
        (
            "/speeds/range/speed_ratio",
            json!(0),
            "speeds.range.speed_ratio",
        ),
        ("/max_frequency_hz", json!(2600), "max_frequency_hz"),
        ("/max_frequency_hz", json!(-1), "max_frequency_hz"),
        ("/speeds", json!({"points": []}), "speeds.points"),
        (
            "/speeds",
            json!({"points": [{"lp": 1000, "hp": 1580}, {"lp": 1000}]}),
            "speeds.points[1]",
        ),
        ("/record_time", json!(70), "record_time"),
        ("/record_time", json!(0), "record_time"),
        (
            "/channels",
            json!([{"node": 99, "direction": "y"}]),
            "channels[0].node",
        ),
        ("/preset", json!("no-such-rig"), "preset"),
    ];
    for (pointer, value, field) in cases {
        let mut body = cascade();
        *body.pointer_mut(pointer).expect("the field is there") = value;
        let response = server.post_json("/v1/cascades", &body).await;
        let problem = problem(response, 422).await;
        assert_eq!(problem["field"], field, "{body}: {problem}");
    }
    // Shapes serde refuses: an unknown field, both kinds of sweep, a bad start.
    for change in [
        json!({"stepz": 3}),
        json!({"speeds": {"range": {"lp_rpm_start": 1, "lp_rpm_stop": 2, "steps": 2, "speed_ratio": 1.5}, "points": []}}),
        json!({"start": "upside_down"}),
    ] {
        let mut body = cascade();
        for (k, v) in change.as_object().unwrap() {
            body[k] = v.clone();
        }
        let response = server.post_json("/v1/cascades", &body).await;
        assert_eq!(response.status().as_u16() / 100, 4, "{body}");
        let problem: Value = response.json().await.unwrap();
        assert!(problem["detail"].is_string(), "{problem}");
    }
    server.stop().await;
}

#[tokio::test]
async fn a_simulation_is_drawn_as_spectrum_orbit_and_waveform() {
    let mut server = TestServer::start("simulation-plots", |_| {}).await;
    let request = json!({
        "preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": 0.5,
        "record_time": 0.5,
        "channels": [{"node": 7, "direction": "x"}, {"node": 7, "direction": "y"}],
        "include_waveforms": true,
        "start": "static_equilibrium",
    });
    let job: Value = server
        .post_json("/v1/simulations?wait=30", &request)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    let id = job["id"].as_str().unwrap();
    let orbit = svg(&server, &format!("/v1/jobs/{id}/plots/orbit.svg?channel=7")).await;
    assert!(orbit.contains("rub clearance δ = 70 µm") && orbit.contains("y, vertical (µm)"));
    let waveform = svg(
        &server,
        &format!("/v1/jobs/{id}/plots/waveform.svg?channel=7y"),
    )
    .await;
    assert!(waveform.contains("Time (s)") && waveform.contains("Displacement (µm)"));
    let spectrum = svg(
        &server,
        &format!("/v1/jobs/{id}/plots/spectrum.svg?channel=7y"),
    )
    .await;
    assert!(spectrum.contains("N2-N1") && spectrum.contains("Frequency (Hz)"));
    let body = plot_problem(&server, &format!("/v1/jobs/{id}/plots/tracks.svg"), 409).await;
    assert_eq!(body["field"], "kind");

    // Without the samples: the spectrum as stems, but no orbit.
    let mut request = request.clone();
    request["include_waveforms"] = json!(false);
    let job: Value = server
        .post_json("/v1/simulations?wait=30", &request)
        .await
        .json()
        .await
        .unwrap();
    let id = job["id"].as_str().unwrap();
    svg(&server, &format!("/v1/jobs/{id}/plots/spectrum.svg")).await;
    let body = plot_problem(&server, &format!("/v1/jobs/{id}/plots/orbit.svg"), 409).await;
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("include_waveforms"),
        "{body}"
    );
    server.stop().await;
}
