//! OpenAPI schemas of the core's types. The core knows nothing of utoipa (STYLE.md), so its
//! request and result types are described here, in `schemas.json` (JSON Schema as OpenAPI 3.1
//! takes it), with the unit of every field. `tests/api` validates real requests and answers
//! against the published document, so a change to a core type that is not made here fails.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::LazyLock;

use utoipa::openapi::schema::Schema;
use utoipa::openapi::{Ref, RefOr};
use utoipa::{PartialSchema, ToSchema};

static SCHEMAS: LazyLock<BTreeMap<String, RefOr<Schema>>> = LazyLock::new(|| {
    serde_json::from_str(include_str!("schemas.json")).expect("schemas.json is valid OpenAPI")
});

/// Every core schema, for the document's components.
fn all(out: &mut Vec<(String, RefOr<Schema>)>) {
    out.extend(
        SCHEMAS
            .iter()
            .map(|(name, schema)| (name.clone(), schema.clone())),
    );
}

macro_rules! described {
    ($($type:ty => $name:literal),* $(,)?) => {$(
        impl PartialSchema for $type {
            fn schema() -> RefOr<Schema> {
                RefOr::Ref(Ref::from_schema_name($name))
            }
        }

        impl ToSchema for $type {
            fn name() -> Cow<'static, str> {
                Cow::Borrowed($name)
            }

            fn schemas(out: &mut Vec<(String, RefOr<Schema>)>) {
                all(out);
            }
        }
    )*};
}

described! {
    crate::model::RotorSystem => "RotorSystem",
    crate::simulation::Channel => "Channel",
    crate::simulation::SolverSettings => "SolverSettings",
    crate::simulation::Start => "Start",
    crate::simulation::SimulationResult => "SimulationResult",
    crate::diagnosis::DiagnosisReport => "DiagnosisReport",
    crate::simulation::SpeedSweep => "SpeedSweep",
    JobResult => "JobResult",
}

/// A job's result, as the document describes it: a simulation's or a cascade's.
pub struct JobResult;

#[cfg(test)]
mod tests {
    #[test]
    fn every_reference_in_the_schemas_resolves() {
        let text = include_str!("schemas.json");
        let names: Vec<&String> = super::SCHEMAS.keys().collect();
        for reference in text.split("#/components/schemas/").skip(1) {
            let name = reference.split('"').next().unwrap();
            assert!(
                names.iter().any(|n| n.as_str() == name),
                "{name} is referenced, not defined"
            );
        }
    }
}
