//! The OpenAPI document as the service serves it. The schemas come from the types (utoipa's
//! derives, with their doc comments and static bounds); this adds what a derive cannot know:
//!
//! - the limits this service was started with (`--max-channels`, `--max-simulated-seconds`,
//!   …), so that the document served is the contract of this very server (the checked-in
//!   `openapi/openapi.json` carries the defaults);
//! - the preset names, as an enum;
//! - that a job, and a machine, names exactly one of `preset` and `system`, and that a
//!   machine's system has two rotors and a rub limiter;
//! - the lowest sample rate a record of the longest time allowed takes (16 samples in it);
//! - a named component for every variant of a `oneOf`, so that client generators can name
//!   them (`SpeedSweepRange`, `SupportNode`, …), and a bearing as a `oneOf` of its kinds
//!   (`BearingBall`, `BearingLinear`) rather than an `allOf` of itself and its kind.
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
    name_presets(schemas);
    apply_limits(schemas, config);
    for job in ["SimulationJobRequest", "CascadeJobRequest", "MachineSpec"] {
        preset_or_system(schemas, job);
    }
    machine_system(schemas);
    distribute_union(schemas, "Bearing", "BearingKind");
    // On the named kind, which exists once the union is distributed.
    let balls = json!(config.max_balls_per_bearing);
    set(schemas, "BearingBall/properties/balls", "maximum", balls);
    api
}

/// The preset names as a component, `PresetName`, which every `preset` field refers to.
fn name_presets(schemas: &mut Map<String, Value>) {
    let names: Vec<&str> = PRESET_NAMES.to_vec();
    let preset_name =
        json!({"type": "string", "enum": names, "description": "A preset rotor system."});
    schemas.insert("PresetName".to_owned(), preset_name);
    let reference = json!({"$ref": "#/components/schemas/PresetName"});
    for name in [
        "SimulationJobRequest",
        "CascadeJobRequest",
        "DiagnosisJsonRequest",
        "MachineSpec",
    ] {
        let field = &mut schemas[name]["properties"]["preset"];
        let description = field["description"].clone();
        *field = json!({"oneOf": [reference, {"type": "null"}], "description": description});
    }
    let field = &mut schemas["DiagnosisUpload"]["properties"]["preset"];
    *field = json!({"$ref": reference["$ref"], "description": field["description"]});
}

/// Splits a job request in two named variants: one with `preset` (a name) and `system` absent
/// or null, one with `system` and `preset` absent or null. Exactly one of them is named.
fn preset_or_system(schemas: &mut Map<String, Value>, job: &str) {
    let request = schemas
        .remove(job)
        .expect("the job request is in the document");
    let variant = |given: &str, absent: &str| {
        let mut schema = request.clone();
        schema["properties"][absent] = json!({"type": "null"});
        let given_schema = &mut schema["properties"][given];
        if let Some(kinds) = given_schema.get_mut("type").and_then(Value::as_array_mut) {
            kinds.retain(|k| k != "null");
        }
        if let Some(one_of) = given_schema.get_mut("oneOf").and_then(Value::as_array_mut) {
            one_of.retain(|s| s["type"] != "null");
            if let [only] = one_of.as_slice() {
                *given_schema = only.clone();
            }
        }
        schema["required"]
            .as_array_mut()
            .expect("required fields")
            .push(json!(given));
        schema
    };
    let preset = format!("{job}Preset");
    let system = format!("{job}System");
    let mut with_system = variant("system", "preset");
    // The example names a preset.
    with_system
        .as_object_mut()
        .expect("an object")
        .remove("example");
    schemas.insert(preset.clone(), variant("preset", "system"));
    schemas.insert(system.clone(), with_system);
    schemas.insert(
        job.to_owned(),
        json!({
            "description": request["description"],
            "oneOf": [
                {"$ref": format!("#/components/schemas/{preset}")},
                {"$ref": format!("#/components/schemas/{system}")},
            ],
        }),
    );
}

/// A machine's system is judged by the model: two rotors (N1 and N2) and a rub limiter.
fn machine_system(schemas: &mut Map<String, Value>) {
    let judged = json!({"properties": {
        "rotors": {"minItems": 2},
        "rubs": {"minItems": 1},
    }});
    for pointer in [
        "MachineSpecSystem/properties/system",
        "MachinePatch/properties/system",
    ] {
        let (name, rest) = pointer.split_once('/').expect("a schema and its field");
        let field = schemas[name]
            .pointer_mut(&format!("/{rest}"))
            .expect("the machine has a system");
        let mut given = field.clone();
        let description = given
            .as_object_mut()
            .and_then(|g| g.remove("description"))
            .unwrap_or(Value::Null);
        *field = match given["oneOf"].as_array() {
            // Nullable (a patch): the system, or null.
            Some(kinds) => {
                let system = kinds.iter().find(|k| k["type"] != "null").cloned();
                json!({"oneOf": [{"allOf": [system, judged]}, {"type": "null"}]})
            }
            None => json!({"allOf": [given, judged]}),
        };
        if !description.is_null() {
            field["description"] = description;
        }
    }
}

/// A struct that flattens an enum (`Bearing` with its `BearingKind`, an `allOf` of the enum
/// and its own fields) as a `oneOf` of named variants, each with every field of the struct and
/// of its kind: `BearingBall`, `BearingLinear`. Client generators take that; not the `allOf`.
fn distribute_union(schemas: &mut Map<String, Value>, parent: &str, union: &str) {
    let own = schemas[parent]["allOf"]
        .as_array()
        .and_then(|parts| parts.iter().find(|p| p.get("$ref").is_none()))
        .cloned()
        .expect("the struct's own fields are a part of its allOf");
    let variants: Vec<String> = schemas[union]["oneOf"]
        .as_array()
        .expect("the union is a oneOf")
        .iter()
        .filter_map(|v| v["$ref"].as_str())
        .map(|r| r.trim_start_matches("#/components/schemas/").to_owned())
        .collect();
    let mut references = Vec::new();
    for variant in variants {
        let mut merged = schemas[&variant].clone();
        for (key, property) in own["properties"].as_object().into_iter().flatten() {
            merged["properties"][key] = property.clone();
        }
        let required = merged["required"].as_array_mut().expect("required fields");
        required.extend(own["required"].as_array().into_iter().flatten().cloned());
        merged["additionalProperties"] = json!(false);
        let name = format!("{parent}{}", variant.trim_start_matches(union));
        references.push(json!({"$ref": format!("#/components/schemas/{name}")}));
        schemas.insert(name, merged);
    }
    let description = schemas[parent]["description"].clone();
    schemas.insert(
        parent.to_owned(),
        json!({"description": description, "oneOf": references}),
    );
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
        (
            "RotorSystem/properties/nodes".to_owned(),
            "maxItems",
            json!(config.max_nodes),
        ),
    ];
    for job in ["SimulationJobRequest", "CascadeJobRequest"] {
        let field = |name: &str| format!("{job}/properties/{name}");
        limits.push((field("transient_time"), "maximum", simulated.clone()));
        limits.push((field("record_time"), "maximum", simulated.clone()));
        // A record holds at least 16 samples in at most the longest record allowed.
        let lowest_rate = crate::simulation::MIN_SAMPLES_PER_CHANNEL / config.max_simulated_seconds;
        limits.push((field("sample_rate_hz"), "minimum", json!(lowest_rate)));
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
