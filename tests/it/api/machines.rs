//! Machines over HTTP with a real server: a machine's whole life (references at several
//! speeds, a stream of measurements from a rig whose rub clearance shrinks, the health trend,
//! the metrics, deletion), every refusal with nothing stored, and what concurrent requests
//! cannot break: changes of different fields, If-Match, a machine deleted while measurements
//! arrive, `--max-machines`.

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::with_noise;
use rotordiag::model::{RigSampler, RotorSystem, preset};
use rotordiag::simulation::{Channel, Direction, Progress, SimulationRequest, simulate};
use serde_json::{Value, json};

use super::TestServer;
use super::errors::problem;

/// Sample rate of the simulated measurements, Hz: 2 s records of 10 000 samples.
pub const RATE_HZ: f64 = 5000.0;
/// The speed ratio N2/N1 of the stream.
pub const RATIO: f64 = 1.58;

/// A rig of the preset's family, drawn with `seed` (its own stiffnesses, masses, clearance).
pub fn drawn_rig(seed: u64) -> RotorSystem {
    let system = preset("dual-rotor-rig").unwrap();
    RigSampler::new(seed).rig(&system, &system.uncertainty())
}

/// Node 7's vertical displacement of `rig` at LP speed `lp_rpm` (2 s after a 2 s transient),
/// with the family's sensor noise, and the record's contact fraction.
pub fn record(rig: &RotorSystem, lp_rpm: f64, noise_seed: u64) -> (Vec<f64>, f64) {
    let mut request = SimulationRequest::at_speeds(
        [("lp".to_owned(), lp_rpm), ("hp".to_owned(), lp_rpm * RATIO)].into(),
    );
    request.sample_rate_hz = RATE_HZ;
    request.include_waveforms = true;
    request.channels = vec![Channel {
        node: 7,
        direction: Direction::Y,
    }];
    let cancel = AtomicBool::new(false);
    let mut result = simulate(
        rig,
        &request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap();
    let samples = result.channels[0].samples.take().unwrap();
    let noise = rig.uncertainty().noise;
    let contact = result.rub.first().map_or(0.0, |r| r.contact_fraction);
    (
        with_noise(samples, noise, &mut RigSampler::new(noise_seed)),
        contact,
    )
}

/// The machine of these tests: the preset, its node 7 vertical probe, a speed range.
pub(crate) fn machine_body(name: &str) -> Value {
    json!({
        "name": name,
        "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y", "sample_rate_hz": RATE_HZ}],
        "tags": {"site": "test cell B", "serial": "1207"},
        "operating_range": {"n1": {"min_rpm": 1500.0, "max_rpm": 2600.0}}
    })
}

/// A measurement body of `samples` at LP speed `lp_rpm`.
pub(crate) fn measurement(samples: &[f64], lp_rpm: f64, taken_at: &str) -> Value {
    json!({
        "sensor": "7y",
        "samples": samples,
        "n1_rpm": lp_rpm,
        "n2_rpm": lp_rpm * RATIO,
        "taken_at": taken_at,
    })
}

async fn created(server: &TestServer, path: &str, body: &Value) -> Value {
    let response = server.post_json(path, body).await;
    let status = response.status();
    let location = response.headers().get("location").cloned();
    let body: Value = response.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    let location = location.expect("a Location").to_str().unwrap().to_owned();
    assert!(
        location.ends_with(body["id"].as_str().unwrap()),
        "{location}"
    );
    body
}

pub(crate) async fn count(server: &TestServer, machine: &str) -> usize {
    let (status, page) = server
        .get(&format!("/v1/machines/{machine}/measurements?limit=1000"))
        .await;
    assert_eq!(status, 200, "{page}");
    page["measurements"].as_array().unwrap().len()
}

/// The value of a series in the exposition text.
pub(crate) fn gauge(text: &str, series: &str) -> Option<f64> {
    text.lines()
        .find_map(|line| line.strip_prefix(series))
        .and_then(|rest| rest.trim().parse().ok())
}

/// The rub alert's value of the evidence gauge (the sequential test's reading), read from the
/// rule file.
fn alert_value() -> f64 {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docker/alerts.yml");
    let rules: Value = serde_yaml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let expr = rules["groups"][0]["rules"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["alert"] == "MachineRubEvidence")
        .expect("the rub alert")["expr"]
        .as_str()
        .unwrap()
        .to_owned();
    let (metric, value) = expr.split_once("==").expect("metric == value");
    assert_eq!(metric.trim(), "rotordiag_machine_evidence");
    value.trim().parse().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_machine_lives_references_a_rising_trend_metrics_and_deletion() {
    // A population of 32 rigs, a quarter of the default, to keep the test short.
    let server = TestServer::start("machine-life", |settings| settings.population_rigs = 32).await;
    let machine = created(&server, "/v1/machines", &machine_body("rig-7")).await;
    let id = machine["id"].as_str().unwrap().to_owned();
    let measurements = format!("/v1/machines/{id}/measurements");
    let rig = drawn_rig(77);
    let mut healthy = rig.clone();
    healthy.rubs.clear();

    // Three healthy references at their own speeds, each judged against those before it.
    let mut references = Vec::new();
    for (k, lp) in [1700.0, 2300.0, 2000.0].into_iter().enumerate() {
        let (samples, _) = tokio::task::block_in_place(|| record(&healthy, lp, 10 + k as u64));
        let mut body = measurement(&samples, lp, &format!("2026-12-0{}T08:00:00Z", k + 1));
        body["reference"] = json!(true);
        body["reference_reason"] = json!("after overhaul");
        let stored = created(&server, &measurements, &body).await;
        assert_eq!(stored["reference"]["reason"], "after overhaul", "{stored}");
        assert_ne!(stored["report"]["verdict"]["reading"], "rub", "{stored}");
        assert_eq!(stored["references_used"].as_array().unwrap().len(), k);
        references.push(stored["id"].as_str().unwrap().to_owned());
    }

    // The stream: the rig's clearance shrinks step by step, from no contact to 80%, past the
    // family's least clearance (60 µm): there a record may read unlike every rig instead.
    let drawn = rig.rubs[0].clearance;
    let mut truth = Vec::new();
    for (k, factor) in [1.5, 1.2, 1.0, 0.9, 0.8, 0.7, 0.6, 0.5]
        .into_iter()
        .enumerate()
    {
        let mut worn = rig.clone();
        worn.rubs[0].clearance = drawn * factor;
        let (samples, contact) =
            tokio::task::block_in_place(|| record(&worn, 2000.0, 100 + k as u64));
        truth.push(contact);
        let taken_at = format!("2026-12-10T{:02}:00:00Z", k + 8);
        let stored = created(
            &server,
            &measurements,
            &measurement(&samples, 2000.0, &taken_at),
        )
        .await;
        let used = stored["references_used"].as_array().unwrap();
        assert_eq!(used.len(), 3, "every reference is within reach: {used:?}");
        let verdict = &stored["report"]["verdict"];
        let population = &verdict["population"];
        println!(
            "clearance ×{factor}: contact {contact:.2}, read {} p = {}, score {} (rub above {}, healthy below {}, {} effective rigs of {}, detection {})",
            verdict["reading"],
            verdict["probability"],
            verdict["indicator"],
            population["rub_threshold"],
            population["healthy_threshold"],
            population["effective_rigs"],
            population["rigs"],
            population["detection_rate"]
        );
    }

    // The trend: healthy while nothing touches, rub once contact is well under way.
    let (status, health) = server.get(&format!("/v1/machines/{id}/health")).await;
    assert_eq!(status, 200, "{health}");
    let sensor = &health["sensors"][0];
    assert_eq!(sensor["sensor"], "7y");
    let trend = sensor["trend"].as_array().unwrap();
    assert_eq!(trend.len(), 11, "3 references and 8 measurements");
    let stream = &trend[3..];
    let p = |point: &Value| point["probability"].as_f64().unwrap();
    // Above even odds once contact is well under way.
    let threshold = 0.5;
    for (point, contact) in stream.iter().zip(&truth) {
        if *contact == 0.0 {
            assert!(p(point) < threshold, "no contact yet, read {point}");
            assert_ne!(point["reading"], "rub", "no contact yet, read {point}");
        }
        // Past the family's range (a clearance below its least, contact beyond any rig's)
        // a record may read unlike the model instead: never healthy.
        if *contact > 0.5 && point["reading"] != "unlike_model" {
            assert!(p(point) > threshold, "contact {contact}: {point}");
        }
        if *contact > 0.5 {
            assert_ne!(point["reading"], "healthy", "contact {contact}: {point}");
        }
    }
    // The trend rises: the heaviest rub that reads rub stands well above the healthy start.
    let heaviest = stream
        .iter()
        .rev()
        .find(|point| point["reading"] == "rub")
        .expect("a rub read rub");
    assert!(
        p(heaviest) > p(&stream[0]) + 0.4,
        "the trend rises: {stream:?}"
    );
    let contact_estimate = |point: &Value| point["contact_fraction"].as_f64().unwrap_or(0.0);
    assert!(
        contact_estimate(heaviest) > contact_estimate(&stream[0]),
        "{stream:?}"
    );
    assert_ne!(sensor["latest"]["reading"], "healthy", "{sensor}");

    // Evidence over time: the stream's measurements at 2000 rpm judged together (the
    // references at their own speeds and the readings unlike the model left out); the rubs
    // at its end make it read rub, decided by the latest run.
    let evidence = &sensor["evidence"];
    let judged = evidence["measurements"].as_u64().unwrap();
    let modelled = stream
        .iter()
        .filter(|p| p["reading"] != "unlike_model")
        .count() as u64;
    assert_eq!(judged, modelled, "{evidence}");
    assert_eq!(evidence["reading"], "rub", "{evidence}");
    assert_eq!(health["reading"], "rub", "the machine's combined reading");
    assert_eq!(health["rubbing_sensors"], json!(["7y"]));
    assert!(
        evidence["decided_after"].as_u64().unwrap() <= judged,
        "{evidence}"
    );

    // The metrics carry the evidence, at the alert rule's value, and the latest verdict (the
    // verdict gauge at -1 when it reads unlike the model).
    let text = server.metrics().await;
    let series = "rotordiag_machine_evidence{machine=\"rig-7\",sensor=\"7y\"}";
    assert_eq!(gauge(&text, series), Some(alert_value()), "{text}");
    let latest_reading = stream[7]["reading"].as_str().unwrap();
    if latest_reading == "unlike_model" {
        let series = "rotordiag_machine_verdict{machine=\"rig-7\",sensor=\"7y\"}";
        assert_eq!(gauge(&text, series), Some(-1.0), "{latest_reading}");
    }
    assert!(text.contains(
        "rotordiag_machine_mixed_line_amplitude_metres{machine=\"rig-7\",sensor=\"7y\",line="
    ));

    // A rubbing measurement is no reference, unless forced; refused, nothing is stored.
    let latest_id = sensor["latest_measurement"].as_str().unwrap();
    let mark = format!("{measurements}/{latest_id}/reference");
    let response = server
        .client
        .put(server.url(&mark))
        .json(&json!({"reason": "looks fine"}))
        .send()
        .await
        .unwrap();
    let refusal = problem(response, 422).await;
    assert_eq!(refusal["field"], "force", "{refusal}");
    // At 0.6 of the drawn clearance (60% contact in the stream), as heavy a rub as this
    // test's 32-rig population resolves: at 0.5 (80% contact, far past the family) its verdict
    // depends on the noise, read rub in the stream and marginal at probability 0.46 with
    // another noise draw (docs/validation.md, "The biphase").
    let (samples, _) = tokio::task::block_in_place(|| {
        let mut worn = rig.clone();
        worn.rubs[0].clearance = drawn * 0.6;
        record(&worn, 2000.0, 999)
    });
    let mut body = measurement(&samples, 2000.0, "2026-12-11T08:00:00Z");
    body["reference"] = json!(true);
    let refusal = problem(server.post_json(&measurements, &body).await, 422).await;
    assert_eq!(refusal["field"], "force_reference", "{refusal}");
    assert!(
        refusal["detail"]
            .as_str()
            .unwrap()
            .contains("nothing was stored"),
        "{refusal}"
    );
    assert_eq!(count(&server, &id).await, 11);

    // Its report, its plot, a page of the list, a re-diagnosis.
    let (status, one) = server.get(&format!("{measurements}/{latest_id}")).await;
    assert_eq!(status, 200);
    assert_eq!(one["report"]["verdict"]["basis"], "model", "{one}");
    let plot = server
        .client
        .get(server.url(one["plot"].as_str().unwrap()))
        .send()
        .await
        .unwrap();
    assert_eq!(plot.headers()["content-type"], "image/svg+xml");
    assert!(plot.text().await.unwrap().contains("N2-N1"));
    let (_, page) = server
        .get(&format!(
            "{measurements}?limit=4&since=2026-12-10T00:00:00Z"
        ))
        .await;
    let listed = page["measurements"].as_array().unwrap();
    assert_eq!(listed.len(), 4);
    assert_eq!(
        listed[0]["taken_at"], "2026-12-10T15:00:00Z",
        "newest first"
    );
    let (_, older) = server.get(page["next"].as_str().unwrap()).await;
    assert_eq!(older["measurements"].as_array().unwrap().len(), 4);
    assert_eq!(older["measurements"][0]["taken_at"], "2026-12-10T11:00:00Z");
    let again = server
        .post_json(
            &format!("{measurements}/{latest_id}/rediagnose"),
            &json!({}),
        )
        .await;
    assert_eq!(again.status(), 200);
    let again: Value = again.json().await.unwrap();
    // The same machine, references and record: the same verdict.
    assert_eq!(again["report"]["verdict"], one["report"]["verdict"]);

    // Deleting the machine removes its data, and its series leave /metrics.
    assert_eq!(
        server.delete(&format!("/v1/machines/{id}")).await.status(),
        204
    );
    let (status, _) = server.get(&format!("/v1/machines/{id}")).await;
    assert_eq!(status, 404);
    let (status, _) = server.get(&format!("{measurements}/{latest_id}")).await;
    assert_eq!(status, 404);
    let text = server.metrics().await;
    assert!(
        !text.contains("rig-7"),
        "the deleted machine's series are gone"
    );
    // On SQLite, the file holds none of its rows (PostgreSQL's ON DELETE CASCADE is the
    // conformance suite's to show).
    let file = server.folder.join("jobs.db");
    if file.exists() {
        let database = rusqlite::Connection::open(file).unwrap();
        let rows: i64 = database
            .query_row("SELECT COUNT(*) FROM measurements", [], |r| r.get(0))
            .unwrap();
        assert_eq!(rows, 0);
    }
}

#[tokio::test]
async fn bad_machines_and_measurements_are_refused_naming_the_field_and_nothing_is_stored() {
    let server = TestServer::start("machine-refusals", |_| {}).await;
    let machine = created(&server, "/v1/machines", &machine_body("rig-1")).await;
    let id = machine["id"].as_str().unwrap();
    let measurements = format!("/v1/machines/{id}/measurements");

    // A duplicate name.
    let refusal = problem(
        server
            .post_json("/v1/machines", &machine_body("rig-1"))
            .await,
        409,
    )
    .await;
    assert_eq!(
        (refusal["code"].as_str(), refusal["field"].as_str()),
        (Some("name_taken"), Some("name"))
    );
    // Machines that cannot be judged or read.
    let mut bad = machine_body("rig-2");
    bad["sensors"][0]["units"] = json!("m/s");
    let refusal = problem(server.post_json("/v1/machines", &bad).await, 422).await;
    assert_eq!(refusal["field"], "sensors[0].units", "{refusal}");
    assert!(
        refusal["detail"].as_str().unwrap().contains("velocity"),
        "{refusal}"
    );
    let mut bad = machine_body("rig-2");
    bad["sensors"][0]["node"] = json!(99);
    let refusal = problem(server.post_json("/v1/machines", &bad).await, 422).await;
    assert_eq!(refusal["field"], "sensors[0].node", "{refusal}");
    let mut bad = machine_body("rig-2");
    let twin = bad["sensors"][0].clone();
    bad["sensors"].as_array_mut().unwrap().push(twin);
    let refusal = problem(server.post_json("/v1/machines", &bad).await, 422).await;
    assert_eq!(refusal["field"], "sensors[1].name", "{refusal}");
    let (_, list) = server.get("/v1/machines").await;
    assert_eq!(list["machines"].as_array().unwrap().len(), 1);

    // Measurements: an unknown sensor, speeds outside the range, a bad time.
    let samples = vec![0.0; 10_000];
    let mut body = measurement(&samples, 2000.0, "2026-12-10T08:00:00Z");
    body["sensor"] = json!("5x");
    let refusal = problem(server.post_json(&measurements, &body).await, 422).await;
    assert_eq!(refusal["field"], "sensor", "{refusal}");
    let body = measurement(&samples, 3000.0, "2026-12-10T08:00:00Z");
    let refusal = problem(server.post_json(&measurements, &body).await, 422).await;
    assert_eq!(refusal["field"], "n1_rpm", "{refusal}");
    assert!(
        refusal["detail"]
            .as_str()
            .unwrap()
            .contains("outside the machine's range")
    );
    let body = measurement(&samples, 2000.0, "yesterday");
    let refusal = problem(server.post_json(&measurements, &body).await, 422).await;
    assert_eq!(refusal["field"], "taken_at", "{refusal}");
    assert_eq!(count(&server, id).await, 0);

    // An unknown machine; a bad query.
    let (status, _) = server.get("/v1/machines/nope/health").await;
    assert_eq!(status, 404);
    let response = server
        .client
        .get(server.url(&format!("{measurements}?limit=0")))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(response, 400).await["field"], "limit");
    // A patch that breaks the machine is refused whole.
    let response = server
        .client
        .patch(server.url(&format!("/v1/machines/{id}")))
        .json(&json!({"sensors": []}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(response, 422).await["field"], "sensors");
    let (_, kept) = server.get(&format!("/v1/machines/{id}")).await;
    assert_eq!(kept["sensors"].as_array().unwrap().len(), 1);
}

/// `PATCH /v1/machines/{id}` with `body`, and `If-Match` when given.
async fn patch(
    server: &TestServer,
    id: &str,
    body: &Value,
    if_match: Option<&str>,
) -> reqwest::Response {
    let url = server.url(&format!("/v1/machines/{id}"));
    let request = server.client.patch(url).json(body);
    send(request, if_match).await
}

/// A request, with `If-Match` when given.
async fn send(request: reqwest::RequestBuilder, if_match: Option<&str>) -> reqwest::Response {
    let request = match if_match {
        Some(tag) => request.header("if-match", tag),
        None => request,
    };
    request.send().await.unwrap()
}

/// Requests sent at once, each on a task of its own; their answers in order.
async fn all_at_once(requests: Vec<reqwest::RequestBuilder>) -> Vec<reqwest::Response> {
    let tasks: Vec<_> = requests
        .into_iter()
        .map(|r| tokio::spawn(async move { r.send().await.unwrap() }))
        .collect();
    let mut answers = Vec::new();
    for task in tasks {
        answers.push(task.await.unwrap());
    }
    answers
}

/// An answer's `ETag`.
fn etag(response: &reqwest::Response) -> String {
    response.headers()["etag"].to_str().unwrap().to_owned()
}

/// A machine answer that is 200 and its body, with its `ETag` checked against its version.
async fn versioned(response: reqwest::Response) -> Value {
    let (status, tag) = (response.status(), etag(&response));
    let body: Value = response.json().await.unwrap();
    assert_eq!(status, 200, "{body}");
    assert_eq!(tag, format!("\"{}\"", body["version"]), "{body}");
    body
}

/// A count from the server's own database: its SQLite file, or its PostgreSQL database with
/// `ROTORDIAG_TEST_STORE=postgres`.
fn count_rows(server: &TestServer, sql: &str) -> i64 {
    let file = server.folder.join("jobs.db");
    if file.exists() {
        let database = rusqlite::Connection::open(file).unwrap();
        return database.query_row(sql, [], |r| r.get(0)).unwrap();
    }
    let name = server.folder.file_name().unwrap().to_string_lossy();
    let url = crate::pg::cluster().unwrap().database(&name);
    crate::pg::off_runtime(|| {
        let mut client = postgres::Client::connect(&url, postgres::NoTls).unwrap();
        client.query_one(sql, &[]).unwrap().get(0)
    })
}

/// 200 rounds of three concurrent changes of different fields of one machine, none with
/// `If-Match`: every change is answered 200 and every one is in the machine after its round;
/// the version counts each.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_patches_of_different_fields_lose_nothing() {
    const ROUNDS: u64 = 200;
    let server = TestServer::start("machine-patches", |_| {}).await;
    let machine = created(&server, "/v1/machines", &machine_body("rig-0")).await;
    let id = machine["id"].as_str().unwrap();
    assert_eq!(machine["version"], 1);
    for round in 1..=ROUNDS {
        let name = format!("rig-{round}");
        let max_rpm = 2600.0 + round as f64;
        let bodies = [
            json!({"name": name}),
            json!({"tags": {"round": round.to_string()}}),
            json!({"operating_range": {"n1": {"min_rpm": 1500.0, "max_rpm": max_rpm}}}),
        ];
        let url = server.url(&format!("/v1/machines/{id}"));
        let requests = bodies.iter().map(|b| server.client.patch(&url).json(b));
        let answers = all_at_once(requests.collect()).await;
        let mut versions = Vec::new();
        for answer in answers {
            versions.push(versioned(answer).await["version"].as_u64().unwrap());
        }
        versions.sort_unstable();
        let before = 1 + 3 * (round - 1);
        assert_eq!(
            versions,
            [before + 1, before + 2, before + 3],
            "round {round}"
        );
        let response = server
            .client
            .get(server.url(&format!("/v1/machines/{id}")))
            .send()
            .await
            .unwrap();
        let now = versioned(response).await;
        assert_eq!(now["name"], name, "round {round}: {now}");
        assert_eq!(
            now["tags"],
            json!({"round": round.to_string()}),
            "round {round}: {now}"
        );
        assert_eq!(
            now["operating_range"]["n1"]["max_rpm"], max_rpm,
            "round {round}: {now}"
        );
        assert_eq!(now["version"], before + 3, "round {round}: {now}");
    }
}

/// `If-Match` on PATCH and DELETE: a version other than the machine's is 412
/// `version_mismatch` naming the field and both versions, and changes nothing; the version
/// read is 200 with the next `ETag`; `*` and lists are honoured, weak tags never match. Of
/// two changes sent at once with the same `If-Match`, one is made and the other refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn if_match_is_honoured_on_patch_and_delete() {
    let server = TestServer::start("machine-if-match", |_| {}).await;
    let response = server
        .post_json("/v1/machines", &machine_body("rig-1"))
        .await;
    assert_eq!(
        (response.status().as_u16(), etag(&response)),
        (201, "\"1\"".into())
    );
    let machine: Value = response.json().await.unwrap();
    assert_eq!(machine["version"], 1, "{machine}");
    let id = machine["id"].as_str().unwrap();
    let url = server.url(&format!("/v1/machines/{id}"));
    let read = versioned(server.client.get(&url).send().await.unwrap()).await;
    assert_eq!(read["version"], 1);

    let tags = |site: &str| json!({"tags": {"site": site}});
    let refusal = problem(patch(&server, id, &tags("A"), Some("\"7\"")).await, 412).await;
    assert_eq!(
        (refusal["code"].as_str(), refusal["field"].as_str()),
        (Some("version_mismatch"), Some("If-Match")),
        "{refusal}"
    );
    let detail = refusal["detail"].as_str().unwrap();
    assert!(
        detail.contains("\"7\"") && detail.contains("version 1"),
        "{detail}"
    );
    let refusal = problem(patch(&server, id, &tags("A"), Some("W/\"1\"")).await, 412).await;
    assert_eq!(
        refusal["code"], "version_mismatch",
        "a weak tag never matches"
    );
    let unchanged = versioned(server.client.get(&url).send().await.unwrap()).await;
    assert_eq!(unchanged, read, "refused changes change nothing");

    let changed = versioned(patch(&server, id, &tags("A"), Some("\"1\"")).await).await;
    assert_eq!(
        (
            changed["version"].as_u64(),
            changed["tags"]["site"].as_str()
        ),
        (Some(2), Some("A"))
    );
    let refusal = problem(patch(&server, id, &tags("B"), Some("\"1\"")).await, 412).await;
    assert!(
        refusal["detail"].as_str().unwrap().contains("version 2"),
        "{refusal}"
    );
    let changed = versioned(patch(&server, id, &tags("B"), Some("\"5\", \"2\"")).await).await;
    assert_eq!(changed["version"], 3);
    let changed = versioned(patch(&server, id, &tags("C"), Some("*")).await).await;
    assert_eq!(
        (
            changed["version"].as_u64(),
            changed["tags"]["site"].as_str()
        ),
        (Some(4), Some("C"))
    );

    // Two changes from one read: the first is made, the second refused, 50 rounds over.
    for round in 0..50u64 {
        let tag = format!("\"{}\"", 4 + round);
        let requests = ["x", "y"]
            .map(|site| {
                server
                    .client
                    .patch(&url)
                    .header("if-match", &tag)
                    .json(&tags(site))
            })
            .into();
        let mut statuses: Vec<u16> = all_at_once(requests)
            .await
            .iter()
            .map(|r| r.status().as_u16())
            .collect();
        statuses.sort_unstable();
        assert_eq!(statuses, [200, 412], "round {round}");
    }
    let now = versioned(server.client.get(&url).send().await.unwrap()).await;
    assert_eq!(now["version"], 54);

    let stale = send(server.client.delete(&url), Some("\"53\"")).await;
    let refusal = problem(stale, 412).await;
    assert_eq!(refusal["field"], "If-Match", "{refusal}");
    assert_eq!(server.client.get(&url).send().await.unwrap().status(), 200);
    let deleted = send(server.client.delete(&url), Some("\"54\"")).await;
    assert_eq!(deleted.status(), 204);
    assert_eq!(
        patch(&server, id, &tags("D"), Some("*")).await.status(),
        404
    );
    assert_eq!(
        send(server.client.delete(&url), Some("*")).await.status(),
        404
    );
}

/// 30 creates at once against `--max-machines 10`, five rounds over: exactly 10 are
/// stored, the other 20 refused 422 naming `name`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_creates_hold_the_machine_limit() {
    let server = TestServer::start("machine-limit", |settings| settings.max_machines = 10).await;
    for round in 0..5 {
        let requests = (0..30)
            .map(|k| {
                server
                    .client
                    .post(server.url("/v1/machines"))
                    .json(&machine_body(&format!("rig-{round}-{k}")))
            })
            .collect();
        let mut statuses = Vec::new();
        for answer in all_at_once(requests).await {
            let status = answer.status().as_u16();
            if status == 422 {
                assert_eq!(problem(answer, 422).await["field"], "name");
            }
            statuses.push(status);
        }
        let created = statuses.iter().filter(|&&s| s == 201).count();
        let refused = statuses.iter().filter(|&&s| s == 422).count();
        assert_eq!((created, refused), (10, 20), "round {round}: {statuses:?}");
        let (_, list) = server.get("/v1/machines").await;
        let machines = list["machines"].as_array().unwrap();
        assert_eq!(machines.len(), 10, "round {round}");
        for machine in machines {
            let path = format!("/v1/machines/{}", machine["id"].as_str().unwrap());
            assert_eq!(server.delete(&path).await.status(), 204);
        }
    }
}

/// Six measurements at once against `--max-measurements-per-machine 2`: two are stored, the
/// other four refused 422 naming `id` and the limit, and the machine lists two.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_measurements_hold_the_per_machine_limit() {
    let server = TestServer::start("measurement-limit", |settings| {
        settings.population_rigs = 8;
        settings.max_measurements_per_machine = 2;
    })
    .await;
    let mut healthy = drawn_rig(5);
    healthy.rubs.clear();
    let (samples, _) = tokio::task::block_in_place(|| record(&healthy, 2000.0, 1));
    let machine = created(&server, "/v1/machines", &machine_body("limited")).await;
    let path = format!(
        "/v1/machines/{}/measurements",
        machine["id"].as_str().unwrap()
    );
    let requests = (0..6)
        .map(|k| {
            let taken_at = format!("2026-12-10T08:0{k}:00Z");
            let body = measurement(&samples, 2000.0, &taken_at);
            server.client.post(server.url(&path)).json(&body)
        })
        .collect();
    let mut statuses = Vec::new();
    for answer in all_at_once(requests).await {
        let status = answer.status().as_u16();
        if status == 422 {
            let problem = problem(answer, 422).await;
            assert_eq!(problem["field"], "id", "{problem}");
            let detail = problem["detail"].as_str().unwrap();
            assert!(detail.contains("at most 2 measurements"), "{detail}");
        }
        statuses.push(status);
    }
    let stored = statuses.iter().filter(|&&s| s == 201).count();
    let refused = statuses.iter().filter(|&&s| s == 422).count();
    assert_eq!((stored, refused), (2, 4), "{statuses:?}");
    let (_, list) = server.get(&path).await;
    assert_eq!(list["measurements"].as_array().unwrap().len(), 2, "{list}");
}

/// Rounds of a machine deleted while measurements of it are posted: each post is 201 or
/// 404, nothing else; a 201's measurement was stored while its machine was there and went
/// with it (its Location answers 404 and no row is left); no row is ever without its machine.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_machine_deleted_while_measurements_arrive_leaves_none_behind() {
    const ROUNDS: usize = 100;
    const POSTS: usize = 3;
    let server = TestServer::start("machine-orphans", |settings| {
        settings.population_rigs = 8;
    })
    .await;
    let mut healthy = drawn_rig(5);
    healthy.rubs.clear();
    let (samples, _) = tokio::task::block_in_place(|| record(&healthy, 2000.0, 1));
    let body = measurement(&samples, 2000.0, "2026-12-10T08:00:00Z");
    // The population at this point, simulated once here rather than in the first round.
    let warm = created(&server, "/v1/machines", &machine_body("warm")).await;
    let warm_path = format!("/v1/machines/{}/measurements", warm["id"].as_str().unwrap());
    created(&server, &warm_path, &body).await;

    let (mut stored, mut refused) = (0, 0);
    for round in 0..ROUNDS {
        let machine = created(
            &server,
            "/v1/machines",
            &machine_body(&format!("rig-{round}")),
        )
        .await;
        let id = machine["id"].as_str().unwrap();
        let mut requests: Vec<_> = (0..POSTS)
            .map(|_| {
                server
                    .client
                    .post(server.url(&format!("/v1/machines/{id}/measurements")))
                    .json(&body)
            })
            .collect();
        requests.push(
            server
                .client
                .delete(server.url(&format!("/v1/machines/{id}"))),
        );
        let mut answers = all_at_once(requests).await;
        let deletion = answers.pop().unwrap();
        assert_eq!(deletion.status(), 204, "round {round}");
        for answer in answers {
            match answer.status().as_u16() {
                201 => {
                    stored += 1;
                    let location = answer.headers()["location"].to_str().unwrap().to_owned();
                    let stored: Value = answer.json().await.unwrap();
                    let (status, _) = server.get(&location).await;
                    assert_eq!(
                        status, 404,
                        "round {round}: {location} outlived its machine"
                    );
                    let sql = format!(
                        "SELECT count(*) FROM measurements WHERE id = '{}'",
                        stored["id"].as_str().unwrap()
                    );
                    assert_eq!(
                        tokio::task::block_in_place(|| count_rows(&server, &sql)),
                        0,
                        "round {round}: {location}'s row is left"
                    );
                }
                404 => refused += 1,
                other => panic!(
                    "round {round}: a post answered {other}: {}",
                    answer.text().await.unwrap()
                ),
            }
        }
    }
    let orphans = tokio::task::block_in_place(|| {
        count_rows(
            &server,
            "SELECT count(*) FROM measurements WHERE machine_id NOT IN (SELECT id FROM machines)",
        )
    });
    assert_eq!(orphans, 0, "measurements without a machine");
    assert_eq!(count(&server, warm["id"].as_str().unwrap()).await, 1);
    println!("{stored} measurements stored before their machine was deleted, {refused} refused");
}

/// Names are trimmed and normalised to NFC: a name spelled in NFD, or with spaces around it,
/// is the name already taken; a sensor found by its name as normalised.
#[tokio::test]
async fn names_are_trimmed_and_normalised_so_spellings_of_one_name_conflict() {
    let server = TestServer::start("machine-names-nfc", |_| {}).await;
    let mut body = machine_body("  Prüfstand\u{00e9}  ");
    body["sensors"][0]["name"] = json!(" 7y\t");
    body["tags"] = json!({" site ": " Zürich "});
    let machine = created(&server, "/v1/machines", &body).await;
    assert_eq!(machine["name"], "Prüfstand\u{00e9}");
    assert_eq!(machine["sensors"][0]["name"], "7y");
    assert_eq!(machine["tags"], json!({"site": "Zürich"}));
    for spelling in ["Pru\u{0308}fstande\u{0301}", "Prüfstand\u{00e9} "] {
        let refusal = problem(
            server
                .post_json("/v1/machines", &machine_body(spelling))
                .await,
            409,
        )
        .await;
        assert_eq!(refusal["code"], "name_taken", "{spelling:?}");
    }
    let (status, listed) = server.get("/v1/machines").await;
    assert_eq!(status, 200);
    assert_eq!(listed["machines"].as_array().unwrap().len(), 1, "{listed}");
}

/// Two tag keys that are one key once normalised (surrounding space; NFC against NFD) are
/// refused on create and on PATCH, naming `tags` and both keys as given, rather than one
/// silently dropped.
#[tokio::test]
async fn tag_keys_that_normalise_to_one_key_are_refused_naming_both() {
    let server = TestServer::start("machine-tag-keys", |_| {}).await;
    let cases = [
        (
            json!({"site": "Zürich", " site": "Basel"}),
            ["\" site\"", "\"site\""],
        ),
        (
            json!({"caf\u{00e9}": "1", "cafe\u{0301}": "2"}),
            ["\"café\"", "\"cafe\\u{301}\""],
        ),
    ];
    for (tags, keys) in &cases {
        let mut body = machine_body("rig-tags");
        body["tags"] = tags.clone();
        let refusal = problem(server.post_json("/v1/machines", &body).await, 422).await;
        assert_eq!(refusal["field"], "tags", "{refusal}");
        let detail = refusal["detail"].as_str().unwrap();
        for key in keys {
            assert!(detail.contains(key), "{key} not named: {detail}");
        }
    }
    let (_, listed) = server.get("/v1/machines").await;
    assert_eq!(listed["machines"], json!([]), "nothing stored");
    let machine = created(&server, "/v1/machines", &machine_body("rig-tags")).await;
    let id = machine["id"].as_str().unwrap();
    for (tags, keys) in &cases {
        let refusal = problem(patch(&server, id, &json!({"tags": tags}), None).await, 422).await;
        assert_eq!(refusal["field"], "tags", "{refusal}");
        assert!(refusal["detail"].as_str().unwrap().contains(keys[0]));
    }
    let (_, kept) = server.get(&format!("/v1/machines/{id}")).await;
    assert_eq!(kept["tags"], machine["tags"], "the PATCH changed nothing");
    assert_eq!(kept["version"], machine["version"]);
}

/// Control and format characters are refused in every name, naming the field and the
/// character's code point.
#[tokio::test]
async fn names_with_control_or_format_characters_are_refused_naming_the_code_point() {
    let server = TestServer::start("machine-names-invisible", |_| {}).await;
    let cases = [
        ("rig\u{200B}1", "name", "U+200B"),
        ("\u{FEFF}rig-1", "name", "U+FEFF"),
        ("rig-\u{202E}1", "name", "U+202E"),
        ("rig-\u{2066}1", "name", "U+2066"),
        ("rig-\u{0007}1", "name", "U+0007"),
    ];
    for (name, field, code_point) in cases {
        let refusal = problem(
            server.post_json("/v1/machines", &machine_body(name)).await,
            422,
        )
        .await;
        assert_eq!(refusal["field"], field, "{name:?}");
        let detail = refusal["detail"].as_str().unwrap();
        assert!(detail.contains(code_point), "{name:?}: {detail}");
    }
    let mut sensor = machine_body("rig-2");
    sensor["sensors"][0]["name"] = json!("7\u{200D}y");
    let refusal = problem(server.post_json("/v1/machines", &sensor).await, 422).await;
    assert_eq!(refusal["field"], "sensors[0].name");
    assert!(refusal["detail"].as_str().unwrap().contains("U+200D"));
    let mut tag = machine_body("rig-3");
    tag["tags"] = json!({"site": "cell\u{202A}B"});
    let refusal = problem(server.post_json("/v1/machines", &tag).await, 422).await;
    assert_eq!(refusal["field"], "tags.site");
    assert!(refusal["detail"].as_str().unwrap().contains("U+202A"));
    let (_, listed) = server.get("/v1/machines").await;
    assert_eq!(listed["machines"], json!([]), "nothing stored");
}
