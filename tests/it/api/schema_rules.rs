//! The rules the service holds its inputs to, stated in the document (issue 31, part 10): a
//! request built from a stated minimum is accepted, and one the service refuses is invalid by
//! the document it serves.

use serde_json::{Value, json};

use super::TestServer;

fn schemas(spec: &Value) -> &Value {
    &spec["components"]["schemas"]
}

fn machine(name: &str, tags: Value) -> Value {
    json!({
        "name": name,
        "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y"}],
        "tags": tags,
    })
}

/// Tag keys and names: 1 to 100 characters, not blank, no control or format character, at
/// most 32 tags; a machine names one of `preset` and `system`, and its system two rotors and a
/// rub limiter.
#[tokio::test]
async fn machines_state_their_names_tags_and_system() {
    let mut server = TestServer::start("schema-machines", |_| {}).await;
    let (_, spec) = server.get("/openapi.json").await;
    let schemas = schemas(&spec);
    for variant in ["MachineSpecPreset", "MachineSpecSystem"] {
        let tags = &schemas[variant]["properties"]["tags"];
        assert_eq!(tags["maxProperties"], 32, "{variant}");
        let keys = &tags["propertyNames"];
        assert_eq!(
            (&keys["minLength"], &keys["maxLength"]),
            (&json!(1), &json!(100))
        );
        let pattern = keys["pattern"].as_str().unwrap();
        // Control characters, the zero-width space and the BOM are outside the class.
        for excluded in ["\\x00-\\x1f", "\\u200b-\\u200f", "\\ufeff"] {
            assert!(pattern.contains(excluded), "{variant}: {pattern}");
        }
        assert_eq!(tags["additionalProperties"]["maxLength"], 100);
        assert!(schemas[variant]["properties"]["name"]["pattern"].is_string());
    }
    let one_of: Vec<&str> = schemas["MachineSpec"]["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["$ref"].as_str().unwrap())
        .collect();
    assert_eq!(
        one_of,
        [
            "#/components/schemas/MachineSpecPreset",
            "#/components/schemas/MachineSpecSystem"
        ]
    );
    assert_eq!(
        schemas["MachineSpecPreset"]["properties"]["system"],
        json!({"type": "null"})
    );
    let judged = &schemas["MachineSpecSystem"]["properties"]["system"]["allOf"][1];
    assert_eq!(judged["properties"]["rotors"]["minItems"], 2);
    assert_eq!(judged["properties"]["rubs"]["minItems"], 1);
    assert_eq!(
        schemas["MachinePatch"]["properties"]["tags"]["propertyNames"]["minLength"],
        1
    );

    // The stated bounds, accepted at their edge and refused past it.
    let long_key = "k".repeat(100);
    let edge = machine("edge", json!({ long_key: "v".repeat(100), " site ": "" }));
    let response = server.post_json("/v1/machines", &edge).await;
    assert_eq!(response.status(), 201, "{}", response.text().await.unwrap());
    for (name, tags) in [
        ("empty-key", json!({"": "x"})),
        ("blank-key", json!({"  ": "x"})),
        ("long-key", json!({ "k".repeat(101): "x" })),
        ("zero-width", json!({"si\u{200b}te": "x"})),
    ] {
        let response = server.post_json("/v1/machines", &machine(name, tags)).await;
        let problem = super::errors::problem(response, 422).await;
        assert!(
            problem["field"].as_str().unwrap().starts_with("tags"),
            "{name}: {problem}"
        );
    }
    // Both preset and system: invalid by the document (the variants' `null`), refused.
    let (_, system) = server.get("/v1/presets/dual-rotor-rig").await;
    let mut both = machine("both", json!({}));
    both["system"] = system;
    let problem = super::errors::problem(server.post_json("/v1/machines", &both).await, 422).await;
    assert_eq!(problem["field"], "preset", "{problem}");
    server.stop().await;
}

/// The lowest sample rate a simulation takes is stated (16 samples in the longest record
/// allowed), and a request at it is accepted; the model's numbers state their bounds, and a
/// system at a stated minimum (no damping) is accepted.
#[tokio::test]
async fn simulations_state_their_lowest_rate_and_the_models_bounds() {
    let mut server = TestServer::start("schema-simulations", |config| {
        config.max_simulated_seconds = 2.0;
    })
    .await;
    let (_, spec) = server.get("/openapi.json").await;
    let schemas = schemas(&spec);
    let rate = &schemas["SimulationJobRequestPreset"]["properties"]["sample_rate_hz"];
    let lowest = rate["minimum"].as_f64().unwrap();
    assert_eq!(lowest, 8.0, "{rate}");
    // Slow shafts (1 and 1.6 Hz), under the record's Nyquist frequency of 4 Hz.
    let at_lowest = json!({
        "preset": "dual-rotor-rig",
        "speeds_rpm": {"lp": 60, "hp": 96},
        "transient_time": 0.0,
        "record_time": 2.0,
        "sample_rate_hz": lowest,
    });
    let response = server.post_json("/v1/simulations", &at_lowest).await;
    assert!(
        response.status().is_success(),
        "{}",
        response.text().await.unwrap()
    );

    let node = &schemas["Node"]["properties"];
    assert_eq!(node["mass"]["exclusiveMinimum"], 0);
    assert_eq!(node["damping"]["minimum"], 0);
    assert_eq!(
        schemas["RotorSystem"]["properties"]["rotors"]["minItems"],
        1
    );
    assert_eq!(schemas["RotorSystem"]["properties"]["nodes"]["minItems"], 1);
    let restitution = &schemas["RubLimiter"]["properties"]["restitution"];
    assert_eq!(restitution["minimum"], 0);
    assert_eq!(restitution["maximum"], 1);
    let (_, mut system) = server.get("/v1/presets/dual-rotor-rig").await;
    system["nodes"][0]["damping"] = json!(0.0);
    let undamped = json!({
        "system": system,
        "speeds_rpm": {"lp": 2000, "hp": 3160},
        "transient_time": 0.0,
        "record_time": 0.1,
        "sample_rate_hz": 1000,
    });
    let response = server.post_json("/v1/simulations", &undamped).await;
    assert!(
        response.status().is_success(),
        "{}",
        response.text().await.unwrap()
    );
    // An upload's system part is a rotor system, sent as JSON.
    assert_eq!(
        schemas["DiagnosisUpload"]["properties"]["system"]["$ref"],
        "#/components/schemas/RotorSystem"
    );
    server.stop().await;
}
