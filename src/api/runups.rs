//! A measured run-up uploaded to `POST /v1/cascades`, read into the use case's request
//! (`app::runup::runup_job` analyses it and makes the job).

use serde::Deserialize;
use utoipa::ToSchema;

use super::ServiceConfig;
use super::diagnoses::{TachChannels, read_upload, signal_diagnosis};
use super::error::ApiError;
use super::upload::{UploadPart, number};
use crate::app::runup::MeasuredRunup;
use crate::simulation::{Channel, DEFAULT_MAX_FREQUENCY_HZ, Direction};

/// The parts a measured run-up's upload takes.
pub(super) const RUNUP_PARTS: [&str; 14] = [
    "file",
    "channel",
    "sample_rate_hz",
    "tach",
    "n1_rpm",
    "n2_rpm",
    "speed_window",
    "max_order",
    "resolution_hz",
    "max_frequency_hz",
    "preset",
    "system",
    "node",
    "direction",
];

/// A measured run-up as an upload: the record as a file and the parameters of a diagnosis
/// upload as text fields of the same names. Each part at most once.
// Its fields repeat `DiagnosisUpload`'s on purpose: the document lists the parts each route
// takes, and this one takes no baseline, references or `runup`, and a `max_frequency_hz`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // Never built: the document is what it is for.
pub struct RunupUpload {
    /// The record: CSV, WAV, JSON, TDMS, MAT or UFF 58.
    #[schema(value_type = String, format = Binary)]
    file: Vec<u8>,
    /// The channel holding the measured signal (by name, or from 0); default the first.
    #[schema(nullable = false)]
    channel: Option<String>,
    /// Sample rate, Hz, for a file that carries none.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    sample_rate_hz: Option<f64>,
    /// The file's tach channels as JSON text, `{"lp": "tach_lp", "hp": "tach_hp",
    /// "pulses_per_rev": 1}`; without them the speeds are tracked from the spectrum.
    #[schema(value_type = Option<TachChannels>, nullable = false)]
    tach: Option<String>,
    /// As in a diagnosis upload.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n1_rpm: Option<f64>,
    /// As in a diagnosis upload.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    n2_rpm: Option<f64>,
    /// As in a diagnosis upload.
    #[schema(minimum = 0.0, maximum = 0.5, nullable = false)]
    speed_window: Option<f64>,
    /// As in a diagnosis upload.
    #[schema(minimum = 1, maximum = 10, nullable = false)]
    max_order: Option<u32>,
    /// As in a diagnosis upload.
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    resolution_hz: Option<f64>,
    /// Highest frequency kept in the spectra, Hz (default 250; at most the record's Nyquist
    /// frequency).
    #[schema(exclusive_minimum = 0.0, nullable = false)]
    max_frequency_hz: Option<f64>,
    /// The machine, as a preset: its cascade is simulated over the run-up's speeds, beside
    /// the measured one (needs `node`).
    #[schema(nullable = false)]
    preset: Option<String>,
    /// The machine, as a rotor system in JSON text; instead of `preset`.
    #[schema(nullable = false)]
    system: Option<String>,
    /// The node the record was measured at: the cascades' channel (default 0 without a
    /// machine).
    #[schema(nullable = false)]
    node: Option<u32>,
    /// The direction measured at `node`: `x` or `y` (default `y`).
    #[schema(nullable = false)]
    direction: Option<Direction>,
}

/// Reads a measured run-up's upload (a machine's node is its channel).
pub(super) fn read_runup(
    parts: Vec<UploadPart>,
    config: &ServiceConfig,
) -> Result<MeasuredRunup, ApiError> {
    let mut max_frequency_hz = DEFAULT_MAX_FREQUENCY_HZ;
    let mut rest = Vec::with_capacity(parts.len());
    for part in parts {
        match part.name.as_str() {
            "max_frequency_hz" => {
                max_frequency_hz = number(&part.name, &String::from_utf8_lossy(&part.bytes))?;
            }
            _ => rest.push(part),
        }
    }
    let (signal, _, parameters) = read_upload(rest, config.max_signal_samples)?;
    let machine = parameters.preset.is_some() || parameters.system.is_some();
    let node = match (parameters.node, machine) {
        (Some(node), _) => node,
        (None, false) => 0,
        (None, true) => {
            return Err(ApiError::unprocessable(
                "node: the model's cascade is simulated at the measured sensor; give node with preset or system",
            )
            .with_field("node"));
        }
    };
    let channel = Channel {
        node,
        direction: parameters.direction.unwrap_or(Direction::Y),
    };
    Ok(MeasuredRunup {
        diagnosis: signal_diagnosis(parameters, signal, None, config)?,
        channel,
        max_frequency_hz,
    })
}
