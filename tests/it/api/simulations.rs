//! Simulations as jobs: submission to labelled result, waiting, listing, cancelling, the
//! full queue, and surviving a restart.

use std::time::Duration;

use serde_json::{Value, json};

use super::{
    TestServer, admit_long_jobs, config, is_state, long_simulation, run_to_end, simulation, submit,
};

const LIMIT: Duration = Duration::from_secs(60);

#[tokio::test]
async fn a_preset_simulation_runs_from_submission_to_a_labelled_result() {
    let mut server = TestServer::start("simulation", |_| {}).await;
    let response = server.post_json("/v1/simulations", &simulation(2.0)).await;
    assert_eq!(response.status(), 202);
    let location = response.headers()["location"].to_str().unwrap().to_owned();
    let job: Value = response.json().await.unwrap();
    assert_eq!(
        location,
        format!("/v1/jobs/{}", job["id"].as_str().unwrap())
    );
    assert!(
        matches!(job["state"].as_str(), Some("queued" | "running")),
        "{job}"
    );

    let done = server
        .wait_for_job(job["id"].as_str().unwrap(), LIMIT, |j| {
            j["state"] != "queued" && j["state"] != "running"
        })
        .await;
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_eq!(done["progress"], 1.0);
    let result = &done["result"];
    let channel = &result["channels"][0];
    assert_eq!(channel["node"], 7);
    let peaks = channel["spectrum"]["peaks"].as_array().unwrap();
    let labels: Vec<&str> = peaks.iter().map(|p| p["label"].as_str().unwrap()).collect();
    for expected in ["N1", "N2", "N2-N1", "N1+N2"] {
        assert!(labels.contains(&expected), "{expected} not in {labels:?}");
    }
    assert!(channel["verdict"]["rub_impact"].is_boolean());
    assert!(result["rub"][0]["impacts"].as_u64().unwrap() > 0);
    assert!(result["solver"]["accepted_steps"].as_u64().unwrap() > 0);

    let metrics = server
        .client
        .get(server.url("/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics.contains("rotordiag_simulated_seconds_total 2"),
        "{metrics}"
    );
    server.stop().await;
}

#[tokio::test]
async fn a_short_run_answers_in_one_call_with_wait() {
    let mut server = TestServer::start("wait", admit_long_jobs).await;
    let response = server
        .post_json("/v1/simulations?wait=30", &simulation(1.5))
        .await;
    assert_eq!(response.status(), 200);
    let job: Value = response.json().await.unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    // A wait too short for the run answers 202 with the job under way.
    let response = server
        .post_json("/v1/simulations?wait=0", &long_simulation())
        .await;
    assert_eq!(response.status(), 202);
    let job: Value = response.json().await.unwrap();
    server
        .delete(&format!("/v1/jobs/{}", job["id"].as_str().unwrap()))
        .await;
    server.stop().await;
}

#[tokio::test]
async fn a_running_job_is_cancelled_and_an_ended_one_is_a_conflict() {
    let mut server = TestServer::start("cancel", admit_long_jobs).await;
    let job = submit(&server, &long_simulation()).await;
    let id = job["id"].as_str().unwrap();
    let running = server
        .wait_for_job(id, LIMIT, |j| {
            j["state"] == "running" && j["progress"].as_f64().unwrap() > 0.0
        })
        .await;
    assert!(running["progress"].as_f64().unwrap() < 1.0);
    let response = server.cancel(id).await;
    assert_eq!(response.status(), 202);
    let cancelled = server.wait_for_job(id, LIMIT, is_state("cancelled")).await;
    assert!(cancelled["result"].is_null());
    let again = server.cancel(id).await;
    assert_eq!(again.status(), 409);
    assert_eq!(again.headers()["content-type"], "application/problem+json");
    let problem: Value = again.json().await.unwrap();
    assert_eq!(problem["status"], 409);
    assert_eq!(problem["code"], "job_ended");
    server.stop().await;
}

#[tokio::test]
async fn a_deleted_job_is_gone_whether_it_ran_or_had_ended() {
    let mut server = TestServer::start("delete", admit_long_jobs).await;
    let running = submit(&server, &long_simulation()).await;
    let id = running["id"].as_str().unwrap();
    server.wait_for_job(id, LIMIT, is_state("running")).await;
    let response = server.delete(&format!("/v1/jobs/{id}")).await;
    assert_eq!(response.status(), 204);
    // Gone, and it stays gone: the stopped run saves nothing behind the delete.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    for _ in 0..2 {
        let (status, _) = server.get(&format!("/v1/jobs/{id}")).await;
        assert_eq!(status, 404);
        assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 404);
    }
    let ended: Value = run_to_end(&server, &simulation(1.2)).await;
    let id = ended["id"].as_str().unwrap();
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 204);
    assert_eq!(server.get(&format!("/v1/jobs/{id}")).await.0, 404);
    let (_, page) = server.get("/v1/jobs").await;
    assert_eq!(page["total"], 0, "{page}");
    server.stop().await;
}

/// A delete right behind a cancel meets the job's task as it saves its cancelled state; the
/// task, seeing the delete, removes the row itself. The delete still answers 204 (the job
/// existed), never 404 (found by the generated client's run in CI).
#[tokio::test]
async fn a_delete_right_after_a_cancel_answers_204() {
    let mut server = TestServer::start("cancel-delete", admit_long_jobs).await;
    for round in 0..12 {
        let job = submit(&server, &long_simulation()).await;
        let id = job["id"].as_str().unwrap();
        if round % 2 == 1 {
            server.wait_for_job(id, LIMIT, is_state("running")).await;
        }
        let cancel = server.cancel(id).await;
        assert_eq!(cancel.status(), 202, "round {round}");
        let delete = server.delete(&format!("/v1/jobs/{id}")).await;
        assert_eq!(delete.status(), 204, "round {round}");
        assert_eq!(server.get(&format!("/v1/jobs/{id}")).await.0, 404);
    }
    server.stop().await;
}

#[tokio::test]
async fn ended_jobs_past_the_retention_leave_by_count_and_by_age() {
    let mut server = TestServer::start("retention", |c| {
        c.retention_jobs = 2;
        c.retention_days = 1.0 / 86_400.0;
    })
    .await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        let job: Value = run_to_end(&server, &simulation(1.1)).await;
        assert_eq!(job["state"], "succeeded", "{job}");
        ids.push(job["id"].as_str().unwrap().to_owned());
    }
    // By count: the oldest of three goes as the third ends (a replica prunes right after it
    // writes the end, which a waiter on another connection may see first).
    let started = std::time::Instant::now();
    while server.get(&format!("/v1/jobs/{}", ids[0])).await.0 != 404 {
        assert!(started.elapsed() < LIMIT, "the oldest job was not pruned");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    assert_eq!(server.get(&format!("/v1/jobs/{}", ids[2])).await.0, 200);
    // By age: a second later, the next job's end removes the two left.
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    let last: Value = run_to_end(&server, &simulation(1.1)).await;
    let started = std::time::Instant::now();
    let page = loop {
        let (_, page) = server.get("/v1/jobs").await;
        if page["total"] == 1 || started.elapsed() > LIMIT {
            break page;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    };
    assert_eq!(page["total"], 1, "{page}");
    assert_eq!(page["jobs"][0]["id"], last["id"]);
    server.stop().await;
}

#[tokio::test]
async fn a_full_queue_answers_503_with_retry_after() {
    let mut server = TestServer::start("full", |c| {
        c.max_running = Some(1);
        c.queue_capacity = 1;
        admit_long_jobs(c);
    })
    .await;
    let running = submit(&server, &long_simulation()).await;
    server
        .wait_for_job(running["id"].as_str().unwrap(), LIMIT, is_state("running"))
        .await;
    let queued = submit(&server, &long_simulation()).await;
    let response = server
        .post_json("/v1/simulations", &long_simulation())
        .await;
    assert_eq!(response.status(), 503);
    assert!(response.headers().contains_key("retry-after"));
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["code"], "queue_full");

    // A queued job is cancelled at once, without waiting for a run permit.
    let id = queued["id"].as_str().unwrap();
    let response = server.cancel(id).await;
    assert_eq!(response.status(), 202);
    let (_, job) = server.get(&format!("/v1/jobs/{id}")).await;
    assert_eq!(job["state"], "cancelled", "{job}");
    server
        .delete(&format!("/v1/jobs/{}", running["id"].as_str().unwrap()))
        .await;
    server.stop().await;
}

#[tokio::test]
async fn jobs_list_newest_first_in_pages() {
    let mut server = TestServer::start("list", |_| {}).await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        let job = server
            .post_json("/v1/simulations?wait=30", &simulation(1.1))
            .await
            .json::<Value>()
            .await
            .unwrap();
        ids.push(job["id"].as_str().unwrap().to_owned());
    }
    let (status, page) = server.get("/v1/jobs?limit=2").await;
    assert_eq!(status, 200);
    assert_eq!(page["total"], 3);
    let listed: Vec<&str> = page["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(listed, [ids[2].as_str(), ids[1].as_str()]);
    assert!(
        page["jobs"][0]["result"].is_null(),
        "pages leave results out"
    );
    assert_eq!(page["next"], "/v1/jobs?offset=2&limit=2");
    let (_, rest) = server.get("/v1/jobs?offset=2&limit=2").await;
    assert_eq!(rest["jobs"][0]["id"], ids[0].as_str());
    assert!(rest.get("next").is_none());
    server.stop().await;
}

#[tokio::test]
async fn a_job_survives_a_restart_of_the_server() {
    let folder = super::folder("restart");
    // Two slots, so that the dispatcher may be in the middle of a claim when the stop puts the
    // job back in the queue: that claim's attempt is given back (`jobs::runner`).
    let settings = || {
        let mut settings = config(&folder);
        admit_long_jobs(&mut settings);
        settings.max_running = Some(2);
        settings
    };
    let mut first = TestServer::on(folder.clone(), settings()).await;
    // A quarter of a long job: the second server runs it to its end.
    let job = submit(&first, &simulation(super::LONG_JOB_SECONDS / 4.0)).await;
    let id = job["id"].as_str().unwrap().to_owned();
    first
        .wait_for_job(&id, LIMIT, |j| {
            j["state"] == "running" && j["progress"].as_f64().unwrap() > 0.02
        })
        .await;
    first.stop().await;

    let mut second = TestServer::on(folder.clone(), settings()).await;
    let done = second
        .wait_for_job(&id, LIMIT, |j| {
            j["state"] == "succeeded" || j["state"] == "failed"
        })
        .await;
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_eq!(done["attempts"], 2, "run again after the restart: {done}");
    assert!(done["result"]["channels"][0]["spectrum"]["peaks"].is_array());
    second.stop().await;
    std::fs::remove_dir_all(folder).ok();
}

#[tokio::test]
async fn presets_are_listed_and_served_as_editable_json() {
    let mut server = TestServer::start("presets", |_| {}).await;
    let (status, list) = server.get("/v1/presets").await;
    assert_eq!(status, 200);
    assert_eq!(list[0]["name"], "dual-rotor-rig");
    let (status, mut system) = server.get("/v1/presets/dual-rotor-rig").await;
    assert_eq!(status, 200);
    assert_eq!(system["nodes"].as_array().unwrap().len(), 9);
    // Edit it and feed it back.
    system["rubs"] = json!([]);
    let body = json!({"system": system, "speeds_rpm": {"lp": 2000, "hp": 3160}, "transient_time": 0.5, "record_time": 0.5});
    let job: Value = server
        .post_json("/v1/simulations?wait=30", &body)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    assert_eq!(job["result"]["rub"], json!([]));
    server.stop().await;
}
