//! Every error status, each with its problem body.

use reqwest::multipart::{Form, Part};
use serde_json::{Value, json};

use super::TestServer;
use rotordiag::api::Code;

pub async fn problem(response: reqwest::Response, status: u16) -> Value {
    assert_eq!(response.status().as_u16(), status);
    assert_eq!(
        response.headers()["content-type"],
        "application/problem+json"
    );
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["status"], status, "{body}");
    for field in ["type", "title", "detail", "code"] {
        assert!(body[field].is_string(), "{field} missing in {body}");
    }
    body
}

#[tokio::test]
async fn every_error_is_a_problem() {
    let mut server = TestServer::start("errors", |c| c.json_body_limit = 4096).await;
    let post = |path: &str| server.client.post(server.url(path));

    // 400: malformed JSON, a bad query, malformed multipart.
    let body = problem(
        post("/v1/simulations")
            .header("content-type", "application/json")
            .body("{\"preset\": ")
            .send()
            .await
            .unwrap(),
        400,
    )
    .await;
    assert_eq!(body["code"], "malformed_json");
    let body = problem(
        post("/v1/simulations?wait=-1")
            .json(&super::simulation(1.5))
            .send()
            .await
            .unwrap(),
        400,
    )
    .await;
    assert_eq!(body["field"], "wait");
    let body = problem(
        post("/v1/diagnoses")
            .header("content-type", "multipart/form-data; boundary=X")
            .body("--X\r\nnot a part")
            .send()
            .await
            .unwrap(),
        400,
    )
    .await;
    assert_eq!(body["code"], "malformed_multipart");
    let form = Form::new().part("signal", Part::bytes(b"1\n2\n".to_vec()));
    let body = problem(
        post("/v1/diagnoses").multipart(form).send().await.unwrap(),
        400,
    )
    .await;
    assert_eq!(body["field"], "signal");
    // A part given twice was silently taken once; now it is named.
    for twice in ["file", "n1_rpm"] {
        let form = Form::new()
            .part("file", Part::bytes(b"1\n2\n".to_vec()).file_name("a.csv"))
            .text("n1_rpm", "2000")
            .text(twice, "3000");
        let body = problem(
            post("/v1/diagnoses").multipart(form).send().await.unwrap(),
            400,
        )
        .await;
        assert_eq!(body["code"], "duplicate_part", "{body}");
        assert_eq!(body["field"], twice, "{body}");
    }
    problem(
        server
            .client
            .get(server.url("/v1/jobs?limit=1000"))
            .send()
            .await
            .unwrap(),
        400,
    )
    .await;

    // 404: an unknown job, preset, route; 405 has a problem body too.
    let client = &server.client;
    for (request, status) in [
        (client.get(server.url("/v1/jobs/nope")), 404),
        (client.delete(server.url("/v1/jobs/nope")), 404),
        (client.get(server.url("/v1/presets/none")), 404),
        (client.get(server.url("/v2/anything")), 404),
        (client.put(server.url("/v1/presets")), 405),
    ] {
        problem(request.send().await.unwrap(), status).await;
    }

    // 413: a JSON body over the JSON limit.
    let big = json!({"samples": vec![1.0; 2000], "sample_rate_hz": 100.0});
    let body = problem(post("/v1/diagnoses").json(&big).send().await.unwrap(), 413).await;
    assert_eq!(body["code"], "payload_too_large");
    let mut huge = super::simulation(1.5);
    huge["system"] = json!({"name": "x".repeat(5000)});
    problem(
        post("/v1/simulations").json(&huge).send().await.unwrap(),
        413,
    )
    .await;

    // 415: neither JSON nor multipart.
    problem(
        post("/v1/simulations")
            .header("content-type", "text/plain")
            .body("{}")
            .send()
            .await
            .unwrap(),
        415,
    )
    .await;
    problem(
        post("/v1/diagnoses")
            .header("content-type", "text/csv")
            .body("1\n2\n")
            .send()
            .await
            .unwrap(),
        415,
    )
    .await;

    // 422: each names its field.
    let cases: Vec<(Value, &str)> = vec![
        (json!({"speeds_rpm": {"lp": 2000, "hp": 3160}}), "preset"),
        (
            json!({"preset": "nothing", "speeds_rpm": {"lp": 2000, "hp": 3160}}),
            "preset",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000}}),
            "speeds_rpm.hp",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "record_time": -1}),
            "record_time",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "record_time": 100}),
            "record_time",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "channels": [{"node": 42, "direction": "y"}]}),
            "channels[0].node",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "colour": "red"}),
            "colour",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": "fast", "hp": 3160}}),
            "speeds_rpm.lp",
        ),
        // The service's limits: samples per channel and channels per job.
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "record_time": 2, "sample_rate_hz": 600000}),
            "sample_rate_hz",
        ),
        (
            json!({"preset": "dual-rotor-rig", "speeds_rpm": {"lp": 2000, "hp": 3160}, "channels": vec![json!({"node": 7, "direction": "y"}); 33]}),
            "channels",
        ),
    ];
    for (body, field) in cases {
        let answer = problem(
            post("/v1/simulations").json(&body).send().await.unwrap(),
            422,
        )
        .await;
        assert!(
            answer["field"]
                .as_str()
                .unwrap_or_default()
                .starts_with(field),
            "{field}: {answer}"
        );
        assert!(
            answer["detail"].as_str().unwrap().contains(field),
            "{field}: {answer}"
        );
    }
    let mut system: Value = server.get("/v1/presets/dual-rotor-rig").await.1;
    system["nodes"][3]["mass"] = json!(-1.0);
    let body = json!({"system": system, "speeds_rpm": {"lp": 2000, "hp": 3160}});
    let answer = problem(
        post("/v1/simulations").json(&body).send().await.unwrap(),
        422,
    )
    .await;
    assert_eq!(answer["field"], "system.nodes[3].mass");
    let answer = problem(
        post("/v1/diagnoses")
            .json(&json!({"samples": [1.0, 2.0], "sample_rate_hz": 10.0}))
            .send()
            .await
            .unwrap(),
        422,
    )
    .await;
    assert_eq!(answer["field"], "resolution_hz");
    let answer = problem(
        post("/v1/diagnoses")
            .json(&json!({"samples": [1.0], "sample_rate_hz": 0.0}))
            .send()
            .await
            .unwrap(),
        422,
    )
    .await;
    assert_eq!(answer["field"], "sample_rate_hz");
    let form = Form::new().part(
        "file",
        Part::bytes(b"t,x\n0,1\n1,abc\n".to_vec()).file_name("a.csv"),
    );
    let answer = problem(
        post("/v1/diagnoses").multipart(form).send().await.unwrap(),
        422,
    )
    .await;
    assert!(
        answer["detail"]
            .as_str()
            .unwrap()
            .contains("row 3, column 2"),
        "{answer}"
    );

    assert_eq!(server.get("/healthz").await.0, 200);
    server.stop().await;
}

/// A seeded stream of bytes (SplitMix64).
fn bytes(seed: u64, count: usize) -> Vec<u8> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as u8
        })
        .collect()
}

#[tokio::test]
async fn arbitrary_and_mutated_multipart_bodies_never_get_a_5xx() {
    let mut server = TestServer::start("multipart-fuzz", |_| {}).await;
    let valid = b"--X\r\nContent-Disposition: form-data; name=\"file\"; filename=\"a.csv\"\r\n\r\nt,x\n0,1\n0.001,2\n0.002,3\n\r\n--X\r\nContent-Disposition: form-data; name=\"n1_rpm\"\r\n\r\n2000\r\n--X--\r\n".to_vec();
    for seed in 0..300u64 {
        let body = if seed % 2 == 0 {
            bytes(seed, (seed as usize * 7) % 600)
        } else {
            let mut body = valid.clone();
            let noise = bytes(seed, 8);
            for pair in noise.chunks(2) {
                let at = usize::from(pair[0]) * body.len() / 256;
                body[at] = pair[1];
            }
            body
        };
        let response = server
            .client
            .post(server.url("/v1/diagnoses"))
            .header("content-type", "multipart/form-data; boundary=X")
            .body(body)
            .send()
            .await
            .unwrap();
        let status = response.status();
        assert!(status.is_client_error(), "seed {seed}: {status}");
        assert_eq!(
            response.headers()["content-type"],
            "application/problem+json",
            "seed {seed}"
        );
    }
    server.stop().await;
}

#[test]
fn every_code_has_a_client_or_server_error_status_and_a_title() {
    for code in [
        Code::BadQuery,
        Code::JobEnded,
        Code::QueueFull,
        Code::InternalError,
    ] {
        assert!(code.status().is_client_error() || code.status().is_server_error());
        assert!(!code.title().is_empty());
    }
    assert_eq!(Code::ValidationFailed.name(), "validation_failed");
    assert_eq!(Code::ValidationFailed.status().as_u16(), 422);
}

/// Writes a spec that does not decode into machine `id`'s row, through a connection of the
/// test's own: text that is not JSON in SQLite; in PostgreSQL, which keeps the spec as jsonb
/// and refuses text that is not JSON, JSON that is not a machine's spec.
fn corrupt_spec(settings: &rotordiag::api::ServiceConfig, id: &str) {
    match settings.store().unwrap() {
        rotordiag::api::Database::Sqlite(file) => {
            let connection = rusqlite::Connection::open(file).unwrap();
            let sql = "UPDATE machines SET spec = '{not json' WHERE id = ?1";
            assert_eq!(connection.execute(sql, [id]).unwrap(), 1);
        }
        rotordiag::api::Database::Postgres(url) => crate::pg::off_runtime(|| {
            let mut client = postgres::Client::connect(&url, postgres::NoTls).unwrap();
            let sql = "UPDATE machines SET spec = '{\"not\": \"a spec\"}'::jsonb WHERE id = $1";
            assert_eq!(client.execute(sql, &[&id]).unwrap(), 1);
        }),
    }
}

/// A stored row that does not decode is a 500 of its own, `store_corrupt`, with no
/// `Retry-After`: a retry reads the same row.
#[tokio::test]
async fn a_corrupt_row_is_a_500_store_corrupt_without_retry_after() {
    let mut server = TestServer::start("corrupt-row", |_| {}).await;
    let body = serde_json::json!({
        "name": "rig-corrupt",
        "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y"}]
    });
    let created: Value = server
        .post_json("/v1/machines", &body)
        .await
        .json()
        .await
        .unwrap();
    let id = created["id"].as_str().unwrap().to_owned();
    corrupt_spec(&super::config(&server.folder), &id);
    let response = server
        .client
        .get(server.url(&format!("/v1/machines/{id}")))
        .send()
        .await
        .unwrap();
    assert!(response.headers().get("retry-after").is_none());
    let problem = problem(response, 500).await;
    assert_eq!(problem["code"], "store_corrupt", "{problem}");
    assert!(
        !problem["detail"].as_str().unwrap().contains(&id),
        "{problem}"
    );
    server.stop().await;
}

/// `serve` on a zero-length database file refuses to start, saying how to make a new one;
/// with `--create-database` it starts.
#[tokio::test]
async fn serve_on_an_empty_database_file_needs_create_database() {
    let folder = super::folder("empty-database");
    let mut settings = super::config(&folder);
    let file = folder.join("empty.db");
    std::fs::write(&file, b"").unwrap();
    settings.database = file.display().to_string();
    let error = rotordiag::api::start(settings.clone()).await.err();
    let error = error.expect("an empty database file started");
    assert!(error.contains("is an empty file"), "{error}");
    assert!(error.contains("--create-database"), "{error}");
    settings.create_database = true;
    let mut server = TestServer::on(folder, settings).await;
    let (status, _) = server.get("/v1/machines").await;
    assert_eq!(status, 200);
    server.stop().await;
}
