//! The OpenAPI document as the service serves it. The schemas come from the types (utoipa's
//! derives, with their doc comments and static bounds); this adds what a derive cannot know:
//!
//! - the limits this service was started with (`--max-channels`, `--max-simulated-seconds`,
//!   …), so that the document served is the contract of this very server (the checked-in
//!   `openapi/openapi.json` carries the defaults);
//! - the preset names, as an enum;
//! - that a job names exactly one of `preset` and `system`;
//! - a named component for every variant of a `oneOf`, so that client generators can name
//!   them (`SpeedSweepRange`, `SupportNode`, `BearingKindBall`, …).
//!
//! Rules no schema can say (a channel's node must exist in the system, the speeds must name its
//! rotors, transient + record time, the sample count) are listed in the operations'
//! descriptions and answered 422 with the field named.

use serde_json::{Map, Value, json};

use super::ServiceConfig;
use crate::model::PRESET_NAMES;

/// The document for a service with these settings.
pub fn document(mut api: Value, config: &ServiceConfig) -> Value {
    let schemas = api
        .pointer_mut("/components/schemas")
        .and_then(Value::as_object_mut)
        .expect("the document has component schemas");
    name_variants(schemas);
    for job in ["SimulationJobRequest", "CascadeJobRequest"] {
        preset_or_system(&mut schemas[job]);
    }
    for name in [
        "SimulationJobRequest",
        "CascadeJobRequest",
        "DiagnosisJsonRequest",
    ] {
        schemas[name]["properties"]["preset"]["enum"] = preset_names(true);
    }
    schemas["DiagnosisUpload"]["properties"]["preset"]["enum"] = preset_names(false);
    apply_limits(schemas, config);
    api
}

/// The preset names, and null for none where the field is nullable.
fn preset_names(nullable: bool) -> Value {
    let mut names: Vec<Value> = PRESET_NAMES.iter().map(|n| json!(n)).collect();
    if nullable {
        names.push(Value::Null);
    }
    Value::Array(names)
}

/// Exactly one of `preset` (a string) and `system` (an object); the other absent or null.
fn preset_or_system(schema: &mut Value) {
    schema["oneOf"] = json!([
        {"required": ["preset"], "properties": {"preset": {"type": "string"}}},
        {"required": ["system"], "properties": {"system": {"type": "object"}}},
    ]);
}

/// Sets `key` of the schema at `pointer` (below the component schemas) to `value`.
fn set(schemas: &mut Map<String, Value>, pointer: &str, key: &str, value: Value) {
    let (name, rest) = pointer.split_once('/').unwrap_or((pointer, ""));
    let target = schemas
        .get_mut(name)
        .and_then(|s| {
            if rest.is_empty() {
                Some(s)
            } else {
                s.pointer_mut(&format!("/{rest}"))
            }
        })
        .and_then(Value::as_object_mut)
        .unwrap_or_else(|| panic!("the document has no schema at {pointer}"));
    target.insert(key.to_owned(), value);
}

/// The configured limits as maxima.
fn apply_limits(schemas: &mut Map<String, Value>, config: &ServiceConfig) {
    let simulated = json!(config.max_simulated_seconds);
    let points = json!(config.max_cascade_points);
    let samples = json!(config.max_signal_samples);
    let mut limits = vec![
        (
            "SpeedSweepRange/properties/range/properties/steps".to_owned(),
            "maximum",
            points.clone(),
        ),
        (
            "SpeedSweepPoints/properties/points".to_owned(),
            "maxItems",
            points,
        ),
        (
            "SpeedSweepPoints/properties/points".to_owned(),
            "minItems",
            json!(1),
        ),
        (
            "DiagnosisJsonRequest/properties/samples".to_owned(),
            "maxItems",
            samples.clone(),
        ),
        (
            "SignalBody/properties/samples".to_owned(),
            "maxItems",
            samples,
        ),
    ];
    for job in ["SimulationJobRequest", "CascadeJobRequest"] {
        let field = |name: &str| format!("{job}/properties/{name}");
        limits.push((field("transient_time"), "maximum", simulated.clone()));
        limits.push((field("record_time"), "maximum", simulated.clone()));
        limits.push((field("channels"), "maxItems", json!(config.max_channels)));
    }
    for (pointer, key, value) in limits {
        set(schemas, &pointer, key, value);
    }
}

/// Moves every inline variant of a component's `oneOf` into a component of its own, named
/// after the component and the variant: its one required key (`SpeedSweepRange`), its `type`
/// tag (`BearingKindBall`), or its one enum value (`SupportGround`).
fn name_variants(schemas: &mut Map<String, Value>) {
    let mut lifted = Vec::new();
    for (parent, schema) in schemas.iter_mut() {
        let Some(variants) = schema.get_mut("oneOf").and_then(Value::as_array_mut) else {
            continue;
        };
        for (index, variant) in variants.iter_mut().enumerate() {
            if variant.get("$ref").is_some() || variant["type"] == "null" {
                continue;
            }
            let name = format!(
                "{parent}{}",
                variant_name(variant).unwrap_or(index.to_string())
            );
            let reference = json!({"$ref": format!("#/components/schemas/{name}")});
            lifted.push((name, std::mem::replace(variant, reference)));
        }
    }
    for (name, schema) in lifted {
        assert!(
            schemas.insert(name.clone(), schema).is_none(),
            "{name} is named twice"
        );
    }
}

fn variant_name(variant: &Value) -> Option<String> {
    let single = |value: Option<&Value>| match value.and_then(Value::as_array)?.as_slice() {
        [only] => only.as_str().map(pascal_case),
        _ => None,
    };
    single(variant.pointer("/properties/type/enum"))
        .or_else(|| single(variant.get("required")))
        .or_else(|| single(variant.get("enum")))
}

/// `static_equilibrium` → `StaticEquilibrium`.
fn pascal_case(snake: &str) -> String {
    snake
        .split(['_', '-'])
        .map(|word| {
            let mut letters = word.chars();
            letters.next().map_or(String::new(), |first| {
                first.to_uppercase().chain(letters).collect()
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_variants_become_named_components() {
        let mut schemas = json!({
            "Support": {"oneOf": [
                {"type": "object", "required": ["node"], "properties": {"node": {"type": "integer"}}},
                {"type": "string", "enum": ["ground"]},
                {"$ref": "#/components/schemas/Elsewhere"},
            ]},
            "BearingKind": {"oneOf": [
                {"type": "object", "required": ["stiffness", "type"],
                 "properties": {"type": {"type": "string", "enum": ["linear"]}}},
            ]},
        });
        name_variants(schemas.as_object_mut().unwrap());
        assert_eq!(
            schemas["Support"]["oneOf"][0]["$ref"],
            "#/components/schemas/SupportNode"
        );
        assert_eq!(
            schemas["Support"]["oneOf"][1]["$ref"],
            "#/components/schemas/SupportGround"
        );
        assert_eq!(
            schemas["Support"]["oneOf"][2]["$ref"],
            "#/components/schemas/Elsewhere"
        );
        assert_eq!(schemas["SupportGround"]["enum"], json!(["ground"]));
        assert!(schemas["BearingKindLinear"]["properties"]["type"].is_object());
        assert_eq!(pascal_case("static_equilibrium"), "StaticEquilibrium");
    }
}
