//! A measurement of a machine, diagnosed against the machine's model and its references.

use serde::{Deserialize, Serialize};

use super::{Machine, Sensor};
use crate::assessment::{
    AssessmentError, MAX_REFERENCES, ModelDiagnosis, PopulationCache, PopulationSettings,
    Reference, diagnose_against_model_cached, speed_offset_reason,
};
use crate::diagnosis::runup::{RecordError, TachSignals, diagnose_record};
use crate::diagnosis::{
    DEFAULT_MAX_ORDER, DEFAULT_SPEED_WINDOW, DiagnosisOptions, DiagnosisReport, diagnose,
};
use crate::model::Model;
use crate::signal::readers::Signal;
use crate::simulation::{Progress, bearing_geometries};

/// Most references one diagnosis uses (the nearest in speed first).
pub const MAX_REFERENCES_USED: usize = MAX_REFERENCES;

/// Why and when a measurement was marked as a healthy reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ReferenceMark {
    /// Why it is healthy (`after overhaul, borescope clean`).
    pub reason: String,
    /// When it was marked, RFC 3339.
    pub marked_at: String,
    /// Whether it was marked although its own verdict read like rub.
    pub forced: bool,
}

/// A measurement as it arrives: the sensor, the samples in the sensor's units, the speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementInput {
    pub sensor: String,
    pub samples: Vec<f64>,
    pub sample_rate_hz: f64,
    /// Nominal speeds, rpm: both, or neither (then estimated from the spectrum).
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    /// Seconds since the Unix epoch.
    pub taken_at: f64,
    /// A run-up: judged window by window ([`crate::diagnosis::runup`]), with the speeds from
    /// `tach` or tracked from the spectrum.
    pub runup: bool,
    /// The record's tach channels (then it is a run-up).
    pub tach: Option<TachRecord>,
}

/// A run-up measurement's tach channels: each shaft's pulse train, sampled with the
/// vibration, and the pulses per revolution of both.
#[derive(Debug, Clone, PartialEq)]
pub struct TachRecord {
    pub lp: Signal,
    pub hp: Signal,
    pub pulses_per_rev: u32,
}

/// A measurement as the store keeps it. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredMeasurement {
    pub id: String,
    pub machine_id: String,
    pub sensor: String,
    pub taken_at: f64,
    pub created_at: f64,
    pub sample_rate_hz: f64,
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    pub sample_count: usize,
    /// The samples in metres, while they are kept.
    pub samples: Option<Vec<f64>>,
    pub report: DiagnosisReport,
    pub reference: Option<ReferenceMark>,
    /// The references the report was judged with, by id.
    pub references_used: Vec<String>,
}

impl StoredMeasurement {
    /// The refined speeds of its report, rpm.
    pub fn speeds_rpm(&self) -> [f64; 2] {
        [
            self.report.speeds.n1_hz * 60.0,
            self.report.speeds.n2_hz * 60.0,
        ]
    }
}

fn refused(field: impl Into<String>, reason: impl Into<String>) -> AssessmentError {
    AssessmentError::Machine {
        field: field.into(),
        reason: reason.into(),
    }
}

/// The references to judge a measurement at `speeds_rpm` with: the sensor's marked references
/// that still keep their samples, within the allowed distance in speed, nearest in N1 first,
/// at most [`MAX_REFERENCES_USED`]; never the measurement `excluding`.
pub fn pick_references<'a>(
    candidates: &'a [StoredMeasurement],
    speeds_rpm: [f64; 2],
    excluding: Option<&str>,
) -> Vec<&'a StoredMeasurement> {
    let mut usable: Vec<&StoredMeasurement> = candidates
        .iter()
        .filter(|m| m.reference.is_some() && m.samples.is_some())
        .filter(|m| Some(m.id.as_str()) != excluding)
        .filter(|m| speed_offset_reason(m.speeds_rpm(), speeds_rpm).is_none())
        .collect();
    usable.sort_by(|a, b| {
        let distance = |m: &StoredMeasurement| (m.speeds_rpm()[0] / speeds_rpm[0]).ln().abs();
        distance(a).total_cmp(&distance(b))
    });
    usable.truncate(MAX_REFERENCES_USED);
    usable
}

/// Diagnoses `input` (its samples already in metres) against `machine`: the speeds given or
/// estimated, checked against the machine's range, then the model-based verdict with the
/// nearest of `references` (the sensor's marked references). Returns the report and the ids
/// of the references used.
pub fn diagnose_against_machine(
    machine: &Machine,
    input: &MeasurementInput,
    references: &[StoredMeasurement],
    excluding: Option<&str>,
    settings: PopulationSettings,
    cache: &PopulationCache,
    progress: Progress<'_>,
) -> Result<(DiagnosisReport, Vec<String>), AssessmentError> {
    let system = machine
        .spec
        .rotor_system()
        .map_err(|e| refused(e.field, e.reason))?;
    let sensor: &Sensor = machine.spec.sensor(&input.sensor).ok_or_else(|| {
        refused(
            "sensor",
            format!("the machine has no sensor {:?}", input.sensor),
        )
    })?;
    if input.runup || input.tach.is_some() {
        return Ok((diagnose_runup(&system, input)?, Vec::new()));
    }
    let options = DiagnosisOptions::checked(
        input.n1_rpm,
        input.n2_rpm,
        DEFAULT_SPEED_WINDOW,
        DEFAULT_MAX_ORDER,
        Vec::new(),
    )?;
    // The operating point, given or read off the spectrum, decides the references.
    let speeds_rpm = match (input.n1_rpm, input.n2_rpm) {
        (Some(n1), Some(n2)) => [n1, n2],
        _ => {
            let first = diagnose(&input.samples, input.sample_rate_hz, None, &options)?;
            [first.speeds.n1_hz * 60.0, first.speeds.n2_hz * 60.0]
        }
    };
    if let Some((field, reason)) = machine.spec.operating_range.refusal(speeds_rpm) {
        return Err(refused(field, reason));
    }
    let chosen = pick_references(references, speeds_rpm, excluding);
    let diagnosis = ModelDiagnosis {
        samples: input.samples.clone(),
        sample_rate_hz: input.sample_rate_hz,
        sensor: sensor.channel(),
        n1_rpm: Some(speeds_rpm[0]),
        n2_rpm: Some(speeds_rpm[1]),
        speed_window: DEFAULT_SPEED_WINDOW,
        max_order: DEFAULT_MAX_ORDER,
        references: chosen
            .iter()
            .map(|m| Reference {
                samples: m.samples.clone().unwrap_or_default(),
                sample_rate_hz: m.sample_rate_hz,
                n1_rpm: Some(m.speeds_rpm()[0]),
                n2_rpm: Some(m.speeds_rpm()[1]),
                other_channels: Vec::new(),
            })
            .collect(),
        other_channels: Vec::new(),
    };
    let report = diagnose_against_model_cached(&system, &diagnosis, settings, progress, cache)
        .map_err(|e| match e {
            // A reference's fault is the stored reference's, named by its id.
            AssessmentError::Machine { field, reason } if field.starts_with("references[") => {
                let index: usize = field["references[".len()..]
                    .split(']')
                    .next()
                    .and_then(|i| i.parse().ok())
                    .unwrap_or(0);
                let id = chosen.get(index).map_or("?", |m| m.id.as_str());
                refused("reference", format!("the stored reference {id}: {reason}"))
            }
            other => other,
        })?;
    Ok((report, chosen.iter().map(|m| m.id.clone()).collect()))
}

/// A run-up measurement judged as a diagnosis upload's run-up is: window by window by the
/// index verdict (a model verdict per window would simulate a population at every window's
/// speeds), the machine's bearing lines labelled, no references. Its report carries `runup`
/// with the rub's speed band. The machine's operating range is not asked of a run-up, which
/// sweeps through speeds on its way to it.
fn diagnose_runup(
    system: &crate::model::RotorSystem,
    input: &MeasurementInput,
) -> Result<DiagnosisReport, AssessmentError> {
    let model = Model::new(system).map_err(|e| refused("spec.system", e.to_string()))?;
    let options = DiagnosisOptions::checked(
        input.n1_rpm,
        input.n2_rpm,
        DEFAULT_SPEED_WINDOW,
        DEFAULT_MAX_ORDER,
        bearing_geometries(&model),
    )?;
    let tach = input.tach.as_ref().map(|t| TachSignals {
        lp: (t.lp.channel.as_str(), t.lp.samples.as_slice()),
        hp: (t.hp.channel.as_str(), t.hp.samples.as_slice()),
        pulses_per_rev: t.pulses_per_rev,
    });
    let record = diagnose_record(
        &input.samples,
        input.sample_rate_hz,
        tach.as_ref(),
        true,
        &options,
    )
    .map_err(|error| match error {
        RecordError::Diagnosis(e) => AssessmentError::Diagnosis(e),
        RecordError::Tach(e) => refused(e.field(), e.to_string()),
        RecordError::TachLength { .. } => refused("tach", error.to_string()),
        other => refused("runup", other.to_string()),
    })?;
    Ok(record.report)
}
