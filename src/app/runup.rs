//! A measured run-up as a cascade ([`measured_cascade`]), in the shape of a simulated one, and
//! the model's cascade over the same speeds to put beside it ([`model_sweep`]); both as the
//! job of a run-up's upload ([`runup_job`]).

use crate::model::RotorSystem;
use crate::simulation::{
    CascadeRequest, CascadeResult, Channel, DEFAULT_SAMPLE_RATE_HZ, SpeedSweep, defaults,
};

use crate::jobs::JobRequest;

use super::AppError;
use super::diagnose::{SignalDiagnosis, diagnose_signal};
use super::limits::{Limits, SystemSource};
use super::sweep::Sweep;

/// Rotor ids of a measured cascade when no machine names them.
pub const DEFAULT_ROTORS: [&str; 2] = ["lp", "hp"];

/// A record to analyse as a run-up and draw as a cascade.
#[derive(Debug, Clone)]
pub struct MeasuredRunup {
    /// The record and how to diagnose it; analysed as a run-up whatever its `runup` says.
    pub diagnosis: SignalDiagnosis,
    /// The measured sensor, as the cascade names its one channel.
    pub channel: Channel,
    /// Highest frequency kept in the spectra, Hz (at most the windows' Nyquist frequency).
    pub max_frequency_hz: f64,
}

/// The run-up's windows as a cascade: each window's order-tracked spectrum at its mean
/// speeds, its labelled peaks and verdict, and every labelled line against speed. The shafts
/// are named by the machine's rotor ids (the first two), or [`DEFAULT_ROTORS`].
pub fn measured_cascade(request: MeasuredRunup) -> Result<CascadeResult, AppError> {
    if !(request.max_frequency_hz.is_finite() && request.max_frequency_hz > 0.0) {
        return Err(AppError::refused(
            "max_frequency_hz",
            format!(
                "must be a positive frequency, Hz; got {}",
                request.max_frequency_hz
            ),
        ));
    }
    if request.diagnosis.baseline.is_some() {
        return Err(AppError::refused(
            "baseline",
            "a run-up is drawn window by window, without a baseline",
        ));
    }
    let mut diagnosis = request.diagnosis;
    diagnosis.runup = true;
    let rotors: Vec<String> = match &diagnosis.machine {
        Some(system) => rotor_pair(system)?.to_vec(),
        None => DEFAULT_ROTORS.map(str::to_owned).to_vec(),
    };
    let diagnosed = diagnose_signal(&diagnosis)?;
    // Asked for as a run-up, a record is analysed as one or refused.
    let analysis = diagnosed.runup.ok_or_else(|| {
        AppError::refused("runup", "the record could not be analysed as a run-up")
    })?;
    Ok(crate::simulation::measured_cascade(
        &analysis,
        [rotors[0].as_str(), rotors[1].as_str()],
        request.channel,
        request.max_frequency_hz,
    ))
}

/// The job of a measured run-up: its cascade, analysed now, alone (`MeasuredCascade`); or,
/// with a machine, the model's cascade over the windows' speeds ([`model_sweep`]), checked
/// against `limits` as any sweep is, with the measured one beside it.
pub fn runup_job(request: MeasuredRunup, limits: &Limits) -> Result<JobRequest, AppError> {
    let system = request.diagnosis.machine.clone();
    let channel = request.channel;
    let measured = measured_cascade(request)?;
    let Some(system) = system else {
        return Ok(JobRequest::MeasuredCascade {
            measured: Box::new(measured),
        });
    };
    Sweep::checked(
        SystemSource::from(system),
        model_sweep(&measured, channel),
        limits,
    )?
    .into_job(Some(measured), limits)
}

/// The ids of a two-rotor system's rotors, N1's first.
fn rotor_pair(system: &RotorSystem) -> Result<[String; 2], AppError> {
    match system.rotors.as_slice() {
        [lp, hp, ..] => Ok([lp.id.clone(), hp.id.clone()]),
        _ => Err(AppError::refused(
            "system.rotors",
            format!(
                "a run-up is measured on two shafts; the system has {} rotor(s)",
                system.rotors.len()
            ),
        )),
    }
}

/// The model's cascade over a measured one's speeds: every window's speeds as a point, each
/// recorded as long as a window (so that both cascades share a frequency grid) at
/// `channel`, cut at the measured cascade's highest frequency. The sample rate is the
/// simulation's default, or more when the cascade's frequencies need it.
pub fn model_sweep(measured: &CascadeResult, channel: Channel) -> CascadeRequest {
    let grid = measured.frequencies;
    CascadeRequest {
        speeds: SpeedSweep::Points(
            measured
                .points
                .iter()
                .map(|p| p.speeds_rpm.clone())
                .collect(),
        ),
        transient_time: defaults::transient_time(),
        record_time: 1.0 / grid.resolution_hz,
        sample_rate_hz: DEFAULT_SAMPLE_RATE_HZ.max(4.0 * grid.max_frequency_hz),
        max_frequency_hz: grid.max_frequency_hz.max(grid.resolution_hz),
        channels: vec![channel],
        start: Default::default(),
        solver: Default::default(),
    }
}
