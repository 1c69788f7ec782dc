//! The document is the contract: what schemathesis found refused or accepted against it stays
//! fixed, and the document served states this server's own limits.

use serde_json::Value;

use super::{TestServer, is_state, submit};

/// Query values the document refuses are refused; values it allows are taken.
#[tokio::test]
async fn query_parameters_are_held_to_the_document_both_ways() {
    let mut server = TestServer::start("contract-query", |_| {}).await;
    // Found by schemathesis: offset 2^63 was taken although the document caps it at 2^63 − 1;
    // a negative wait and a limit above 100 are outside the document, and refused.
    for (path, status, field) in [
        ("/v1/jobs?offset=9223372036854775808", 400, "offset"),
        ("/v1/jobs?offset=9223372036854775807", 200, ""),
        ("/v1/jobs?limit=101", 400, "limit"),
        ("/v1/jobs?limit=100", 200, ""),
        // A cascade never has a point 1000, and the document says so.
        ("/v1/jobs/any/plots/spectrum.svg?point=1000", 400, "point"),
    ] {
        let (answer, body) = server.get(path).await;
        assert_eq!(answer, status, "{path}: {body}");
        if status == 400 {
            assert_eq!(body["field"], field, "{path}: {body}");
        }
    }
    let job = submit(&server, &super::simulation(1.2)).await;
    let id = job["id"].as_str().unwrap();
    let response = server
        .post_json("/v1/simulations?wait=-1e-59", &super::simulation(1.2))
        .await;
    assert_eq!(response.status(), 400);
    server
        .wait_for_job(
            id,
            std::time::Duration::from_secs(60),
            is_state("succeeded"),
        )
        .await;
    // The document says speeds are positive; the service refused nothing below zero before.
    let samples: Vec<f64> = (0..2000).map(|k| (k as f64 * 0.21).sin()).collect();
    let body = serde_json::json!({"samples": samples, "sample_rate_hz": 1000.0,
        "n1_rpm": -2000.0, "n2_rpm": 3160.0});
    let response = server.post_json("/v1/diagnoses", &body).await;
    assert_eq!(response.status(), 422);
    assert_eq!(response.json::<Value>().await.unwrap()["field"], "n1_rpm");
    // A channel the pattern allows but the job never recorded is a 404, not a 400.
    let (status, body) = server
        .get(&format!(
            "/v1/jobs/{id}/plots/spectrum.svg?channel=999999999x"
        ))
        .await;
    assert_eq!(status, 404, "{body}");
    server.stop().await;
}

/// The served document carries the limits this server was started with.
#[tokio::test]
async fn the_served_document_states_the_configured_limits() {
    let mut server = TestServer::start("contract-limits", |c| {
        c.max_channels = 3;
        c.max_simulated_seconds = 7.5;
        c.max_cascade_points = 11;
        c.max_signal_samples = 5000;
    })
    .await;
    let (_, document) = server.get("/openapi.json").await;
    let schema = |pointer: &str| -> Value {
        document["components"]["schemas"]
            .pointer(pointer)
            .cloned()
            .unwrap_or_else(|| panic!("no {pointer}"))
    };
    for variant in ["SimulationJobRequestPreset", "CascadeJobRequestSystem"] {
        let properties = schema(&format!("/{variant}/properties"));
        assert_eq!(properties["channels"]["maxItems"], 3);
        assert_eq!(properties["record_time"]["maximum"], 7.5);
    }
    assert_eq!(schema("/PresetName/enum/0"), "dual-rotor-rig");
    let parameters = &document["paths"]["/v1/jobs/{id}/plots/{file}"]["get"]["parameters"];
    let point = parameters
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "point")
        .unwrap();
    let last = rotordiag::simulation::MAX_CASCADE_POINTS - 1;
    assert_eq!(
        point["schema"]["maximum"], last,
        "the service refuses the points after it"
    );
    assert_eq!(
        schema("/SpeedSweepRange/properties/range/properties/steps/maximum"),
        11
    );
    assert_eq!(schema("/SpeedSweepPoints/properties/points/maxItems"), 11);
    assert_eq!(
        schema("/DiagnosisJsonRequest/properties/samples/maxItems"),
        5000
    );
    // Every oneOf variant is a named component, for client generators.
    for (name, component) in document["components"]["schemas"].as_object().unwrap() {
        for variant in component["oneOf"].as_array().into_iter().flatten() {
            let named = variant.get("$ref").is_some() || variant["type"] == "null";
            let rule = variant.get("required").is_some() && variant.get("type").is_none();
            assert!(named || rule, "{name} has an inline variant: {variant}");
        }
    }
    server.stop().await;
}
