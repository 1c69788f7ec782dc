//! Faults: the process killed with SIGKILL while jobs run, an unusable database path, a
//! simulation that cannot be integrated, and one that would run too long.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::{Value, json};

use super::{LONG_JOB_SECONDS, TestServer, config, folder, is_state, simulation};

/// The service as its own process, on port 0; returns it and its base URL.
fn spawn_service(database: &std::path::Path) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args(["serve", "--listen", "127.0.0.1:0", "--max-running", "2"])
        // The restarted process runs the killed one's jobs once their leases run out.
        .args(["--lease-seconds", "2"])
        .arg("--max-simulated-seconds")
        .arg(LONG_JOB_SECONDS.to_string())
        .arg("--database")
        .arg(database)
        .env("ROTORDIAG_LOG_FORMAT", "json")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the binary starts");
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let address = loop {
        let line = lines.next().expect("the service logs its address").unwrap();
        let entry: Value = serde_json::from_str(&line).unwrap_or(Value::Null);
        if entry["fields"]["message"] == "rotordiag listening" {
            break entry["fields"]["address"].as_str().unwrap().to_owned();
        }
    };
    // Keep reading so that the pipe never fills.
    std::thread::spawn(move || for _ in lines {});
    (child, format!("http://{address}"))
}

async fn job(client: &reqwest::Client, base: &str, id: &str) -> Value {
    client
        .get(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

#[tokio::test]
async fn a_sigkill_while_jobs_run_loses_nothing() {
    let folder = folder("sigkill");
    let database = folder.join("jobs.db");
    let client = reqwest::Client::new();
    let (mut first, base) = spawn_service(&database);
    let mut ids = Vec::new();
    for simulated in [LONG_JOB_SECONDS / 4.0, LONG_JOB_SECONDS / 4.0, 3.0] {
        let response = client
            .post(format!("{base}/v1/simulations"))
            .json(&simulation(simulated))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), 202);
        ids.push(
            response.json::<Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_owned(),
        );
    }
    // Two run (max-running 2), one waits; kill the process once both have made progress.
    for _ in 0..400 {
        let running = job(&client, &base, &ids[0]).await;
        if running["progress"].as_f64().unwrap_or(0.0) > 0.02 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    first.kill().unwrap();
    first.wait().unwrap();

    let (mut second, base) = spawn_service(&database);
    for id in &ids {
        let mut last = Value::Null;
        for _ in 0..2400 {
            last = job(&client, &base, id).await;
            if last["state"] == "succeeded" || last["state"] == "failed" {
                break;
            }
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
        assert_eq!(last["state"], "succeeded", "{id}: {last}");
    }
    let started_twice = job(&client, &base, &ids[0]).await;
    assert_eq!(started_twice["attempts"], 2, "{started_twice}");
    second.kill().unwrap();
    second.wait().unwrap();
    std::fs::remove_dir_all(folder).ok();
}

#[tokio::test]
async fn an_unusable_database_path_is_a_clear_start_up_error() {
    let folder = folder("bad-db");
    let mut settings = config(&folder);
    settings.database = folder
        .join("no-such-folder")
        .join("jobs.db")
        .display()
        .to_string();
    let error = rotordiag::api::start(settings)
        .await
        .err()
        .expect("the start fails");
    assert!(error.contains("no-such-folder/jobs.db"), "{error}");
    let output = Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--database",
            "/dev/null/jobs.db",
        ])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("/dev/null/jobs.db"));
    // A full disk at the start: /dev/full refuses every write.
    let output = Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--database",
            "/dev/full",
        ])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("/dev/full") && stderr.contains("full"),
        "{stderr}"
    );
    std::fs::remove_dir_all(folder).ok();
}

#[tokio::test]
async fn a_simulation_that_cannot_be_integrated_fails_with_the_solvers_reason() {
    // Its estimate knows the stiffness and would refuse it (api::stiffness): a limit far
    // above it lets it run, to fail.
    let mut server = TestServer::start("diverge", |c| c.max_job_seconds = 1e12).await;
    let (_, mut system) = server.get("/v1/presets/dual-rotor-rig").await;
    system["shaft_segments"][0]["stiffness"] = json!(1e30);
    let body = json!({"system": system, "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 0.5, "record_time": 0.5});
    let accepted: Value = server
        .post_json("/v1/simulations", &body)
        .await
        .json()
        .await
        .unwrap();
    let failed = server
        .wait_for_job(
            accepted["id"].as_str().unwrap(),
            Duration::from_secs(60),
            is_state("failed"),
        )
        .await;
    // The failure keeps its code, its detail with the numbers, and what the integrator had
    // done when it stopped.
    let error = &failed["error"];
    assert_eq!(error["code"], "solver_stopped", "{error}");
    let reason = error["detail"].as_str().unwrap();
    assert!(reason.contains("step size collapsed"), "{reason}");
    assert!(
        error["solver"]["accepted_steps"].as_u64().unwrap() > 0,
        "{error}"
    );
    assert!(
        error["solver"]["rhs_evaluations"].as_u64().unwrap() > 0,
        "{error}"
    );
    assert!(failed["result"].is_null());
    server.stop().await;
}
