//! Issue 31, part 6: the admission estimate knows the system's stiffest mode, so a stiff system
//! is refused up front with its estimate instead of running to the wall-clock limit.

use serde_json::{Value, json};

use super::TestServer;

/// The preset with pedestal `w` on a support of `stiffness` N/m.
async fn stiff_preset(server: &TestServer, stiffness: f64) -> Value {
    let (status, preset) = server.get("/v1/presets/dual-rotor-rig").await;
    assert_eq!(status, 200, "{preset}");
    // The preset itself, or wrapped with its name.
    let mut system = preset.get("system").cloned().unwrap_or(preset);
    let pedestal = system["pedestals"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|p| p["id"] == "w")
        .unwrap();
    pedestal["stiffness"] = json!(stiffness);
    system
}

fn simulation_of(system: Value) -> Value {
    json!({
        "system": system,
        "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": 1.0,
        "record_time": 1.0,
        "channels": [{"node": 7, "direction": "y"}],
    })
}

#[tokio::test]
async fn a_stiff_system_is_refused_with_its_estimate() {
    // A low limit, so that a job let through ends soon at the wall-clock limit.
    let mut server = TestServer::start("stiff", |c| c.max_job_seconds = 5.0).await;
    // 1e18 N/m on a 3 kg pedestal: ω ≈ 5.8e8 rad/s, an explicit step of about 5e-9 s, some
    // hundreds of seconds of wall time for 2 simulated seconds. Its tolerance alone would let
    // it through at a fraction of a second.
    let system = stiff_preset(&server, 1e18).await;
    let response = server
        .post_json("/v1/simulations", &simulation_of(system))
        .await;
    let status = response.status();
    let problem: Value = response.json().await.unwrap();
    assert_eq!(status, 422, "{problem}");
    assert_eq!(problem["field"], "system", "{problem}");
    let detail = problem["detail"].as_str().unwrap();
    for said in ["pedestal w", "ω ≥ 5.77", "--max-job-seconds", "about "] {
        assert!(detail.contains(said), "{said:?} not in {detail}");
    }
    let (_, jobs) = server.get("/v1/jobs").await;
    assert_eq!(jobs["total"], 0, "a refused job was queued: {jobs}");
    server.stop().await;
}

#[tokio::test]
async fn a_system_as_stiff_as_the_preset_is_still_admitted() {
    let mut server = TestServer::start("stiff-ok", |_| {}).await;
    // Ten times the preset's support stiffness: its tolerance, not its stiffness, bounds it.
    let system = stiff_preset(&server, 1e9).await;
    let mut body = simulation_of(system);
    body["record_time"] = json!(0.1);
    body["transient_time"] = json!(0.0);
    let response = server.post_json("/v1/simulations", &body).await;
    assert_eq!(response.status(), 202, "{}", response.text().await.unwrap());
    server.stop().await;
}
