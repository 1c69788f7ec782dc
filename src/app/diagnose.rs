//! Diagnosing a measured signal: at once by the index verdict ([`diagnose_signal`]), or
//! against the machine's simulated family ([`model_diagnosis`] checks the request, which the
//! service queues as a job with [`model_job`] and the command line runs with
//! [`diagnose_against_machine_model`]).

use crate::assessment::{
    MAX_REFERENCES, ModelDiagnosis, PopulationSettings, Reference, SensorRecord,
    diagnose_against_model,
};
use crate::diagnosis::runup::{RecordDiagnosis, RunupAnalysis, TachSignals, diagnose_record};
use crate::diagnosis::{DiagnosisOptions, DiagnosisReport, diagnose_keeping_spectrum};
use crate::jobs::JobRequest;
use crate::model::{Model, RotorSystem};
use crate::signal::readers::Signal;
use crate::signal::{Spectrum, Window};
use crate::simulation::{Channel, Progress, bearing_geometries};

use super::AppError;
use super::limits::{Limits, SystemSource, check_cost};

/// A signal to diagnose by the index verdict.
#[derive(Debug, Clone)]
pub struct SignalDiagnosis {
    pub signal: Signal,
    /// A healthy signal at the same speeds to judge against (the D index).
    pub baseline: Option<Signal>,
    /// Nominal speeds, rpm: both, or neither (then estimated from the spectrum).
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    /// How far a nominal speed may be refined, as a fraction of it.
    pub speed_window: f64,
    /// Highest |m| and |n| of a combination line m·N1 + n·N2.
    pub max_order: u32,
    /// The machine, when known: its ball bearings' VC lines are labelled.
    pub machine: Option<RotorSystem>,
    /// The record's tach channels, when it has them (without a baseline): the speeds come
    /// from their pulses.
    pub tach: Option<Tach>,
    /// The record is a run-up whether its speeds vary or not (without a baseline).
    pub runup: bool,
}

/// A record's tachometer channels: a pulse train for each shaft.
#[derive(Debug, Clone)]
pub struct Tach {
    pub lp: Signal,
    pub hp: Signal,
    /// Pulses per revolution of both.
    pub pulses_per_rev: u32,
}

/// A diagnosis's report and the spectrum it read, for drawing; a run-up's analysis window by
/// window (its measured cascade).
pub struct Diagnosed {
    pub report: DiagnosisReport,
    pub spectrum: Spectrum,
    pub runup: Option<RunupAnalysis>,
}

/// Diagnoses a signal at once: its spectrum, shaft speeds, labelled peaks and index verdict.
pub fn diagnose_signal(request: &SignalDiagnosis) -> Result<Diagnosed, AppError> {
    let bearings = match &request.machine {
        Some(system) => bearing_geometries(&Model::new(system).map_err(|e| AppError::system(&e))?),
        None => Vec::new(),
    };
    let options = DiagnosisOptions::checked(
        request.n1_rpm,
        request.n2_rpm,
        request.speed_window,
        request.max_order,
        bearings,
    )?;
    let signal = &request.signal;
    let diagnosed = match &request.baseline {
        // A record alone: its tach channels read, and a run-up judged window by window.
        None => {
            let tach = request.tach.as_ref().map(|t| TachSignals {
                lp: (t.lp.channel.as_str(), t.lp.samples.as_slice()),
                hp: (t.hp.channel.as_str(), t.hp.samples.as_slice()),
                pulses_per_rev: t.pulses_per_rev,
            });
            let RecordDiagnosis {
                report,
                spectrum,
                runup,
            } = diagnose_record(
                &signal.samples,
                signal.sample_rate_hz,
                tach.as_ref(),
                request.runup,
                &options,
            )?;
            Diagnosed {
                report,
                spectrum,
                runup,
            }
        }
        Some(b) => {
            let (report, spectrum) = diagnose_keeping_spectrum(
                &signal.samples,
                signal.sample_rate_hz,
                Some((b.samples.as_slice(), b.sample_rate_hz)),
                &options,
            )?;
            Diagnosed {
                report,
                spectrum,
                runup: None,
            }
        }
    };
    Ok(diagnosed)
}

/// A signal to diagnose against its machine's physics.
#[derive(Debug, Clone)]
pub struct MachineDiagnosis {
    pub signal: Signal,
    /// The sensor the signal was measured by.
    pub sensor: Channel,
    /// Nominal speeds, rpm: both, or neither (then estimated from the spectrum).
    pub n1_rpm: Option<f64>,
    pub n2_rpm: Option<f64>,
    pub speed_window: f64,
    pub max_order: u32,
    /// Healthy references of the machine at their own speeds.
    pub references: Vec<Reference>,
    /// The record's other sensors.
    pub other_channels: Vec<SensorRecord>,
}

/// Refuses more than [`MAX_REFERENCES`] references.
pub fn check_reference_count(count: usize) -> Result<(), AppError> {
    if count > MAX_REFERENCES {
        return Err(AppError::refused(
            "references",
            format!("{count} references; a diagnosis takes at most {MAX_REFERENCES}"),
        ));
    }
    Ok(())
}

/// The model-based diagnosis of `request` on `system`, checked: at most [`MAX_REFERENCES`]
/// references, a system with two rotors and a rub limiter, the sensor's node in it, a record
/// long enough for its beat.
pub fn model_diagnosis(
    system: &RotorSystem,
    request: MachineDiagnosis,
) -> Result<ModelDiagnosis, AppError> {
    check_reference_count(request.references.len())?;
    let diagnosis = ModelDiagnosis {
        samples: request.signal.samples,
        sample_rate_hz: request.signal.sample_rate_hz,
        sensor: request.sensor,
        n1_rpm: request.n1_rpm,
        n2_rpm: request.n2_rpm,
        speed_window: request.speed_window,
        max_order: request.max_order,
        references: request.references,
        other_channels: request.other_channels,
    };
    diagnosis.check(system)?;
    diagnosis.options(Vec::new())?;
    Ok(diagnosis)
}

/// The model-based diagnosis of `request` on the system named or given, as a job: the
/// system's size within `limits`, the diagnosis checked as [`model_diagnosis`] does, and the
/// job's estimated cost within `limits`.
pub fn model_job(
    source: SystemSource,
    request: MachineDiagnosis,
    limits: &Limits,
) -> Result<JobRequest, AppError> {
    let system = source.checked(limits)?;
    let diagnosis = model_diagnosis(&system, request)?;
    let job = JobRequest::Diagnosis {
        system,
        diagnosis,
        rigs: limits.population_rigs,
    };
    check_cost(limits, &job)?;
    Ok(job)
}

/// Diagnoses a checked model-based diagnosis now, on the calling thread's budget of
/// `settings`: the report, and the measurement's spectrum for drawing.
pub fn diagnose_against_machine_model(
    system: &RotorSystem,
    diagnosis: &ModelDiagnosis,
    settings: PopulationSettings,
    progress: Progress<'_>,
) -> Result<Diagnosed, AppError> {
    let report = diagnose_against_model(system, diagnosis, settings, progress)?;
    let spectrum = Spectrum::new(&diagnosis.samples, diagnosis.sample_rate_hz, Window::Hann);
    Ok(Diagnosed {
        report,
        spectrum,
        runup: None,
    })
}
