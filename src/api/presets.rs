//! `GET /v1/presets` and `GET /v1/presets/{name}`: the preset rotor systems as editable JSON.

use axum::Json;
use axum::extract::Path;
use serde::Serialize;
use utoipa::ToSchema;

use super::error::ApiError;
use crate::model::{PRESET_NAMES, preset};

/// A preset and its rotor system.
#[derive(Debug, Serialize, ToSchema)]
pub struct PresetEntry {
    /// The preset's name, for `preset` in a simulation request.
    pub name: String,
    /// The rotor system, in SI units (m, kg, s, N/m, N·s/m, Pa, rad): edit it and send it back
    /// as `system`.
    pub system: crate::model::RotorSystem,
}

/// List the preset rotor systems.
#[utoipa::path(get, path = "/v1/presets", tag = "presets",
    responses((status = 200, description = "Every preset with its rotor system", body = Vec<PresetEntry>)))]
pub async fn list_presets() -> Json<Vec<PresetEntry>> {
    Json(
        PRESET_NAMES
            .iter()
            .filter_map(|&name| {
                preset(name).map(|system| PresetEntry {
                    name: name.to_owned(),
                    system,
                })
            })
            .collect(),
    )
}

/// One preset rotor system, as JSON a simulation request takes as `system`.
#[utoipa::path(get, path = "/v1/presets/{name}", tag = "presets",
    params(("name" = String, Path, description = "The preset's name", example = "dual-rotor-rig")),
    responses(
        (status = 200, description = "The rotor system (SI units)", body = crate::model::RotorSystem),
        (status = 404, description = "No such preset", body = super::Problem, content_type = "application/problem+json")))]
pub async fn get_preset(
    Path(name): Path<String>,
) -> Result<Json<crate::model::RotorSystem>, ApiError> {
    preset(&name).map(Json).ok_or_else(|| {
        ApiError::not_found(format!(
            "no preset named {name:?}; the presets are {PRESET_NAMES:?}"
        ))
    })
}
