//! Real answers checked against the published OpenAPI document. The core's schemas are derived
//! from its types; this checks that the derivation says what serde really writes.

use serde_json::{Value, json};

use super::{TestServer, simulation};

/// A validator for the JSON Schema the document uses: $ref, type (with null), properties,
/// required, additionalProperties, items, enum, oneOf, allOf, minItems, maxItems, minimum,
/// maximum. An object may carry only the keys its `type: object` schema names, even where the
/// document does not say `additionalProperties: false`: that is how an answer's drift from its
/// schema shows.
struct Validator<'a> {
    components: &'a Value,
}

impl Validator<'_> {
    fn resolve<'s>(&'s self, schema: &'s Value, path: &str) -> Result<&'s Value, String> {
        match schema.get("$ref").and_then(Value::as_str) {
            Some(reference) => {
                let name = reference.trim_start_matches("#/components/schemas/");
                let target = self
                    .components
                    .get(name)
                    .ok_or(format!("{path}: unknown schema {name}"))?;
                self.resolve(target, path)
            }
            None => Ok(schema),
        }
    }

    /// The object keys a schema declares for `value`: its properties, those of every part of
    /// an allOf, and those of the oneOf branch that matches.
    fn declared(&self, schema: &Value, value: &Value, keys: &mut Vec<String>) {
        let Ok(schema) = self.resolve(schema, "") else {
            return;
        };
        if let Some(properties) = schema.get("properties").and_then(Value::as_object) {
            keys.extend(properties.keys().cloned());
        }
        for part in schema
            .get("allOf")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            self.declared(part, value, keys);
        }
        for branch in schema
            .get("oneOf")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if self.check_loosely(branch, value, "").is_ok() {
                self.declared(branch, value, keys);
            }
        }
    }

    fn check(&self, schema: &Value, value: &Value, path: &str) -> Result<(), String> {
        self.check_with(schema, value, path, true)
    }

    fn check_loosely(&self, schema: &Value, value: &Value, path: &str) -> Result<(), String> {
        self.check_with(schema, value, path, false)
    }

    fn check_with(
        &self,
        schema: &Value,
        value: &Value,
        path: &str,
        strict: bool,
    ) -> Result<(), String> {
        let schema = self.resolve(schema, path)?;
        if let Some(parts) = schema.get("allOf").and_then(Value::as_array) {
            for part in parts {
                self.check_loosely(part, value, path)?;
            }
            if let (true, Some(object)) = (strict, value.as_object()) {
                let mut keys = Vec::new();
                self.declared(schema, value, &mut keys);
                if let Some(key) = object.keys().find(|k| !keys.contains(k)) {
                    return Err(format!("{path}.{key}: not in the schema"));
                }
            }
        }
        if let Some(number) = value.as_f64() {
            let below = schema
                .get("minimum")
                .and_then(Value::as_f64)
                .is_some_and(|m| number < m);
            let above = schema
                .get("maximum")
                .and_then(Value::as_f64)
                .is_some_and(|m| number > m);
            if below || above {
                return Err(format!("{path}: {number} is out of the schema's bounds"));
            }
        }
        if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
            let matches = options
                .iter()
                .filter(|o| self.check_with(o, value, path, strict).is_ok())
                .count();
            if matches != 1 {
                let reasons: Vec<String> = options
                    .iter()
                    .filter_map(|o| self.check_with(o, value, path, strict).err())
                    .collect();
                return Err(format!(
                    "{path}: {matches} of the oneOf match {value}: {reasons:?}"
                ));
            }
        }
        if let Some(kind) = schema.get("type") {
            let kinds: Vec<&str> = match kind {
                Value::String(k) => vec![k.as_str()],
                Value::Array(ks) => ks.iter().filter_map(Value::as_str).collect(),
                _ => vec![],
            };
            let fits = kinds.iter().any(|k| match *k {
                "null" => value.is_null(),
                "boolean" => value.is_boolean(),
                "string" => value.is_string(),
                "number" => value.is_number(),
                "integer" => value.is_i64() || value.is_u64(),
                "array" => value.is_array(),
                "object" => value.is_object(),
                _ => false,
            });
            if !fits {
                return Err(format!("{path}: {value} is not of type {kind}"));
            }
        }
        if let Some(allowed) = schema.get("enum").and_then(Value::as_array)
            && !allowed.contains(value)
        {
            return Err(format!("{path}: {value} is not one of {allowed:?}"));
        }
        if let Some(object) = value.as_object() {
            let properties = schema.get("properties").and_then(Value::as_object);
            for required in schema
                .get("required")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                let key = required.as_str().unwrap();
                if !object.contains_key(key) {
                    return Err(format!("{path}: required {key} is missing"));
                }
            }
            for (key, item) in object {
                match properties.and_then(|p| p.get(key)) {
                    Some(property) => self.check(property, item, &format!("{path}.{key}"))?,
                    None => match schema.get("additionalProperties") {
                        Some(Value::Bool(false)) => {
                            return Err(format!("{path}.{key}: not in the schema"));
                        }
                        Some(extra @ Value::Object(_)) => {
                            self.check(extra, item, &format!("{path}.{key}"))?
                        }
                        _ if strict && schema["type"] == "object" => {
                            return Err(format!("{path}.{key}: not in the schema"));
                        }
                        _ => {}
                    },
                }
            }
        }
        if let (Some(items), Some(array)) = (schema.get("items"), value.as_array()) {
            for (k, item) in array.iter().enumerate() {
                self.check(items, item, &format!("{path}[{k}]"))?;
            }
            let count = array.len() as u64;
            if schema
                .get("minItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| count < m)
                || schema
                    .get("maxItems")
                    .and_then(Value::as_u64)
                    .is_some_and(|m| count > m)
            {
                return Err(format!("{path}: {count} items is out of bounds"));
            }
        }
        Ok(())
    }
}

#[tokio::test]
async fn answers_and_examples_match_the_published_schemas() {
    let mut server = TestServer::start("schema", |_| {}).await;
    let (_, spec) = server.get("/openapi.json").await;
    let validator = Validator {
        components: &spec["components"]["schemas"],
    };
    let schema = |name: &str| json!({"$ref": format!("#/components/schemas/{name}")});

    let (_, system) = server.get("/v1/presets/dual-rotor-rig").await;
    validator
        .check(&schema("RotorSystem"), &system, "system")
        .unwrap();
    // The validator can fail: through the flattened bearing kind, a missing field, a stray
    // one, and a value of the wrong type are all seen.
    let bearing = |change: &dyn Fn(&mut serde_json::Map<String, Value>)| {
        let mut broken = system.clone();
        change(broken["bearings"][0].as_object_mut().unwrap());
        validator
            .check(&schema("RotorSystem"), &broken, "s")
            .is_err()
    };
    assert!(bearing(&|b| drop(b.remove("balls"))));
    assert!(bearing(&|b| drop(b.insert("ball_count".into(), json!(8)))));
    assert!(bearing(&|b| drop(
        b.insert("outer".into(), json!({"rotor": "hp"}))
    )));
    let (_, presets) = server.get("/v1/presets").await;
    validator
        .check(&schema("PresetEntry"), &presets[0], "preset")
        .unwrap();

    let mut request = simulation(1.5);
    request["include_waveforms"] = json!(true);
    validator
        .check(&schema("SimulationJobRequest"), &request, "request")
        .unwrap();
    let job: Value = server
        .post_json("/v1/simulations?wait=30", &request)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded");
    validator.check(&schema("Job"), &job, "job").unwrap();
    let (_, page) = server.get("/v1/jobs").await;
    validator.check(&schema("JobPage"), &page, "page").unwrap();

    let samples = super::waveform(&server, &job, 0).await;
    let body = json!({"samples": samples, "sample_rate_hz": 5000.0, "n1_rpm": 2000, "n2_rpm": 3160,
        "baseline": {"samples": samples, "sample_rate_hz": 5000.0}, "preset": "dual-rotor-rig"});
    validator
        .check(&schema("DiagnosisJsonRequest"), &body, "diagnosis request")
        .unwrap();
    let report: Value = server
        .post_json("/v1/diagnoses", &body)
        .await
        .json()
        .await
        .unwrap();
    validator
        .check(&schema("DiagnosisReport"), &report, "report")
        .unwrap();

    let problem: Value = server
        .client
        .get(server.url("/v1/jobs/none"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    validator
        .check(&schema("Problem"), &problem, "problem")
        .unwrap();

    let cascade = json!({"preset": "dual-rotor-rig",
        "speeds": {"points": [{"lp": 1900, "hp": 3000}, {"lp": 2000, "hp": 3160}]},
        "transient_time": 0.2, "record_time": 0.4, "start": "static_equilibrium",
        "channels": [{"node": 7, "direction": "y"}]});
    validator
        .check(&schema("CascadeJobRequest"), &cascade, "cascade request")
        .unwrap();
    let job: Value = server
        .post_json("/v1/cascades?wait=30", &cascade)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    validator
        .check(&schema("Job"), &job, "cascade job")
        .unwrap();
    validator
        .check(&schema("CascadeResult"), &job["result"], "cascade result")
        .unwrap();

    // The documented examples are requests the service takes.
    let example = &spec["components"]["schemas"]["CascadeJobRequestPreset"]["example"];
    let response = server.post_json("/v1/cascades?wait=30", example).await;
    assert_eq!(response.status(), 200, "{example}");
    let example = &spec["components"]["schemas"]["SimulationJobRequestPreset"]["example"];
    let response = server.post_json("/v1/simulations?wait=30", example).await;
    assert_eq!(response.status(), 200, "{example}");
    let example = &spec["components"]["schemas"]["DiagnosisJsonRequest"]["example"];
    let response = server.post_json("/v1/diagnoses", example).await;
    assert_eq!(
        response.status(),
        200,
        "{example}: {}",
        response.text().await.unwrap()
    );

    // And the validator does reject what does not fit.
    let mut wrong = system.clone();
    wrong["nodes"][0]["masss"] = json!(1.0);
    assert!(
        validator
            .check(&schema("RotorSystem"), &wrong, "system")
            .is_err()
    );
    server.stop().await;
}
