//! Running a simulation: validate, integrate through the transient and the record, sample the
//! channels, and turn them into spectra and rub statistics.

use std::sync::atomic::AtomicBool;

use super::request::{
    Channel, ChannelResult, Direction, RequestError, RubResult, SimulationRequest,
    SimulationResult, SolverSettings, SpectrumSummary, Start,
};
use crate::diagnosis::{DiagnosisError, DiagnosisOptions, SpeedSource, diagnose_spectrum};
use crate::model::{
    BallBearing, EquilibriumError, Model, ModelError, RotorDynamics, RotorSystem,
    static_equilibrium,
};
use crate::signal::{
    BearingGeometry, BearingLine, LabelledPeak, PeakOptions, Spectrum, Window, find_peaks,
};
use crate::solver::{
    Hooks, IntegratorOptions, OdeSystem, SampleGrid, SolverError, SolverStatistics, Tolerances,
    integrate,
};

/// Why a simulation did not produce a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulationError {
    /// The rotor system does not validate.
    #[error("system.{0}")]
    Model(#[from] ModelError),
    /// The speeds do not fit the system's rotors.
    #[error("{0}")]
    Speeds(ModelError),
    /// The request (its times, rate, channels, solver) is refused.
    #[error("{0}")]
    Request(#[from] RequestError),
    /// The integration stopped before its end (or was cancelled).
    #[error("{0}")]
    Solver(#[from] SolverError),
    /// A recorded channel's spectrum could not be diagnosed.
    #[error("{0}")]
    Diagnosis(#[from] DiagnosisError),
    /// The static equilibrium start was not found.
    #[error("start: {0}")]
    Equilibrium(#[from] EquilibriumError),
}

impl SimulationError {
    /// Whether the run stopped because it was cancelled.
    pub fn is_cancelled(&self) -> bool {
        matches!(self, Self::Solver(e) if e.is_cancelled())
    }

    /// The JSON path of the value that was rejected, when the error is about one.
    pub fn field(&self) -> Option<String> {
        match self {
            Self::Model(e) => Some(format!("system.{}", e.field())),
            Self::Speeds(e) => Some(e.field()),
            Self::Request(e) => Some(e.field()),
            Self::Diagnosis(e) => Some(e.field().to_owned()),
            Self::Equilibrium(_) => Some("start".to_owned()),
            Self::Solver(_) => None,
        }
    }
}

/// How a running simulation reports progress and learns it is cancelled.
pub struct Progress<'a> {
    /// Called with the fraction of simulated time done, 0 to 1.
    pub report: &'a mut dyn FnMut(f64),
    /// Checked between steps.
    pub cancel: &'a AtomicBool,
}

/// A request checked against its rotor system, ready to run.
pub struct Prepared {
    pub(super) model: Model,
    pub(super) rotor_speeds: Vec<f64>,
    pub(super) channels: Vec<(Channel, usize)>,
    /// Where the run starts.
    pub(super) start: Start,
    /// Positions at t = 0, m: the static equilibrium once [`Prepared::settled`] has found it,
    /// else none (X = 0).
    pub(super) initial_positions: Option<Vec<f64>>,
}

impl Prepared {
    /// The prepared run with its starting positions found once: the static equilibrium when
    /// the request asks for it (a run finds it itself otherwise). This solves a nonlinear
    /// system, a dense LU per iteration, so it belongs in the job, not in a check of the
    /// request.
    pub fn settled(mut self) -> Result<Self, SimulationError> {
        if self.start == Start::StaticEquilibrium && self.initial_positions.is_none() {
            self.initial_positions = Some(static_equilibrium(&self.model)?.positions);
        }
        Ok(self)
    }
}

/// Checks `request` against `system` without running anything (the static equilibrium, if
/// asked for, is found by [`Prepared::settled`] or by the run).
pub fn prepare(
    system: &RotorSystem,
    request: &SimulationRequest,
) -> Result<Prepared, SimulationError> {
    request.check()?;
    let model = Model::new(system)?;
    let rotor_speeds = model
        .rotor_speeds(&request.speeds_rpm)
        .map_err(SimulationError::Speeds)?;
    check_nyquist(&model, &rotor_speeds, request.sample_rate_hz)?;
    let channels = if request.channels.is_empty() {
        default_channels(system)
    } else {
        request.channels.clone()
    };
    let channels = channels
        .into_iter()
        .enumerate()
        .map(|(index, channel)| {
            let body = model
                .node_body(channel.node)
                .ok_or(RequestError::UnknownChannelNode {
                    index,
                    node: channel.node,
                })?;
            let dof = 2 * body + usize::from(channel.direction == Direction::Y);
            Ok((channel, dof))
        })
        .collect::<Result<_, RequestError>>()?;
    Ok(Prepared {
        model,
        rotor_speeds,
        channels,
        start: request.start,
        initial_positions: None,
    })
}

/// Refuses a record whose sample rate cannot hold a rotor's own line.
pub(super) fn check_nyquist(
    model: &Model,
    rotor_speeds: &[f64],
    sample_rate_hz: f64,
) -> Result<(), RequestError> {
    let nyquist_hz = sample_rate_hz / 2.0;
    let frequencies = rotor_frequencies_hz(model, rotor_speeds);
    match frequencies
        .into_iter()
        .find(|(_, hz)| hz.abs() >= nyquist_hz)
    {
        Some((rotor, hz)) => Err(RequestError::SpeedAboveNyquist {
            rotor,
            hz: hz.abs(),
            nyquist_hz,
        }),
        None => Ok(()),
    }
}

/// x and y of every node that carries an unbalance, in node order.
fn default_channels(system: &RotorSystem) -> Vec<Channel> {
    system
        .nodes
        .iter()
        .filter(|n| system.unbalances.iter().any(|u| u.node == n.id))
        .flat_map(|n| {
            [Direction::X, Direction::Y].map(|direction| Channel {
                node: n.id,
                direction,
            })
        })
        .collect()
}

/// Simulates `request` on `system`.
pub fn simulate(
    system: &RotorSystem,
    request: &SimulationRequest,
    progress: Progress<'_>,
) -> Result<SimulationResult, SimulationError> {
    let prepared = prepare(system, request)?.settled()?;
    run(&prepared, request, progress)
}

/// Runs a prepared simulation.
pub fn run(
    prepared: &Prepared,
    request: &SimulationRequest,
    progress: Progress<'_>,
) -> Result<SimulationResult, SimulationError> {
    run_at(prepared, &prepared.rotor_speeds, request, progress).map(|(result, _)| result)
}

/// Runs a prepared simulation at `rotor_speeds` (rad/s, in the model's rotor order; the
/// request's `speeds_rpm` are only reported): the result and each channel's spectrum.
pub(super) fn run_at(
    prepared: &Prepared,
    rotor_speeds: &[f64],
    request: &SimulationRequest,
    progress: Progress<'_>,
) -> Result<(SimulationResult, Vec<Spectrum>), SimulationError> {
    let model = &prepared.model;
    let mut dynamics = RotorDynamics::new(model, rotor_speeds, request.transient_time);
    let (samples, solver) = record(prepared, &mut dynamics, request, progress)?;
    let (diagnosis, bearing_lines) = labelling(model, rotor_speeds);
    let mut spectra = Vec::with_capacity(samples.len());
    let channels = prepared
        .channels
        .iter()
        .zip(samples)
        .map(|((channel, _), record)| {
            let spectrum = Spectrum::new(&record, request.sample_rate_hz, Window::Hann);
            let result = channel_result(*channel, &spectrum, record, diagnosis.as_ref(), request);
            spectra.push(spectrum);
            result
        })
        .collect::<Result<_, SimulationError>>()?;
    let rub = model
        .rubs
        .iter()
        .zip(dynamics.rub_statistics())
        .map(|(rub, stats)| RubResult {
            node: rub.node,
            impacts: stats.impacts,
            contact_fraction: stats.contact_time / request.record_time,
            max_normal_force: stats.max_normal_force,
            first_contact_time: stats.first_contact,
        })
        .collect();
    let result = SimulationResult {
        rotors: model.rotor_ids.clone(),
        speeds_rpm: request.speeds_rpm.clone(),
        rotor_frequencies_hz: rotor_frequencies_hz(model, rotor_speeds),
        sample_rate_hz: request.sample_rate_hz,
        record_start: request.transient_time,
        record_time: request.record_time,
        bearing_lines,
        channels,
        rub,
        solver,
    };
    Ok((result, spectra))
}

/// The integrator's settings for a state of `n` components, the first `dof` displacements.
fn integrator_options(settings: &SolverSettings, n: usize, dof: usize) -> IntegratorOptions {
    let atol = (0..n)
        .map(|i| {
            if i < dof {
                settings.atol_displacement
            } else {
                settings.atol_velocity
            }
        })
        .collect();
    IntegratorOptions {
        method: settings.method,
        tolerances: Tolerances {
            rtol: settings.rtol,
            atol,
        },
        max_step: settings.max_step,
        fixed_step: settings.fixed_step,
        max_steps: settings.max_steps,
        // A kilometre or a kilometre per second: no rotor gets there without blowing up.
        divergence_bound: 1e3,
    }
}

/// Integrates through the transient and the record; each channel's samples, and what the
/// integrator did.
fn record(
    prepared: &Prepared,
    dynamics: &mut RotorDynamics,
    request: &SimulationRequest,
    progress: Progress<'_>,
) -> Result<(Vec<Vec<f64>>, SolverStatistics), SimulationError> {
    let n = dynamics.dimension();
    let dof = dynamics.degrees_of_freedom();
    let options = integrator_options(&request.solver, n, dof);
    let grid = SampleGrid {
        start: request.transient_time,
        rate: request.sample_rate_hz,
        count: request.sample_count(),
    };
    let channels = &prepared.channels;
    let mut samples = vec![Vec::with_capacity(grid.count); channels.len()];
    let mut on_sample = |_: usize, step: &crate::solver::DenseStep, theta: f64| {
        let point = step.at(theta);
        for (record, (_, dof)) in samples.iter_mut().zip(channels) {
            record.push(point.component(*dof));
        }
    };
    let mut state = vec![0.0; n];
    match (&prepared.initial_positions, prepared.start) {
        (Some(positions), _) => state[..dof].copy_from_slice(positions),
        (None, Start::StaticEquilibrium) => {
            state[..dof].copy_from_slice(&static_equilibrium(&prepared.model)?.positions);
        }
        (None, Start::Rest) => {}
    }
    // The last sample sits one interval before the end of the record.
    let t_end = request.transient_time + request.record_time;
    let hooks = Hooks {
        on_sample: &mut on_sample,
        on_progress: progress.report,
        cancel: progress.cancel,
    };
    let solver = integrate(dynamics, 0.0, &mut state, t_end, grid, &options, hooks)?;
    Ok((samples, solver))
}

/// How the spectra are labelled: with the exact speeds and the bearings' VC lines when two
/// rotors turn (labels need N1 and N2), not at all otherwise.
fn labelling(model: &Model, rotor_speeds: &[f64]) -> (Option<DiagnosisOptions>, Vec<BearingLine>) {
    match rotor_speeds[..] {
        [lp, hp] if lp != 0.0 && hp != 0.0 => {
            let (n1_hz, n2_hz) = (lp / std::f64::consts::TAU, hp / std::f64::consts::TAU);
            let bearings = bearing_geometries(model);
            let lines = bearings.iter().map(|b| b.line(n1_hz, n2_hz)).collect();
            let options = DiagnosisOptions {
                speeds: SpeedSource::Exact { n1_hz, n2_hz },
                bearings,
                ..DiagnosisOptions::default()
            };
            (Some(options), lines)
        }
        _ => (None, Vec::new()),
    }
}

/// One channel's result: its labelled spectrum and verdict, or its bare peaks where nothing
/// is labelled; its samples when they were asked for.
fn channel_result(
    channel: Channel,
    spectrum: &Spectrum,
    record: Vec<f64>,
    diagnosis: Option<&DiagnosisOptions>,
    request: &SimulationRequest,
) -> Result<ChannelResult, SimulationError> {
    // Speeds too close to tell apart leave the peaks unlabelled (and no verdict): every line
    // would have several labels.
    let report = match diagnosis.map(|options| diagnose_spectrum(spectrum, None, options)) {
        Some(Err(DiagnosisError::SpeedsTooClose { .. })) | None => None,
        Some(report) => Some(report?),
    };
    let summary = match report {
        Some(ref r) => SpectrumSummary {
            resolution_hz: r.resolution_hz,
            peaks: r.peaks.clone(),
            line_power_fraction: Some(r.line_power_fraction),
        },
        None => SpectrumSummary {
            resolution_hz: spectrum.resolution_hz,
            peaks: find_peaks(spectrum, &PeakOptions::default())
                .iter()
                .map(LabelledPeak::unmatched)
                .collect(),
            line_power_fraction: None,
        },
    };
    Ok(ChannelResult {
        node: channel.node,
        direction: channel.direction,
        spectrum: summary,
        verdict: report.map(|r| r.verdict),
        samples: request.include_waveforms.then_some(record),
    })
}

/// Rotation frequency of each rotor, Hz, by rotor id, at `rotor_speeds` (rad/s, in the
/// model's rotor order).
pub(super) fn rotor_frequencies_hz(
    model: &Model,
    rotor_speeds: &[f64],
) -> std::collections::BTreeMap<String, f64> {
    model
        .rotor_ids
        .iter()
        .zip(rotor_speeds)
        .map(|(id, w)| (id.clone(), w / std::f64::consts::TAU))
        .collect()
}

impl Prepared {
    /// Number of channels to record (the defaults when the request named none).
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }
}

/// The ball bearings' geometry for the labeller, rotor 0 as shaft 1 (N1) and rotor 1 as
/// shaft 2 (N2).
pub fn bearing_geometries(model: &Model) -> Vec<BearingGeometry> {
    model.ball_bearings.iter().map(geometry).collect()
}

fn geometry(bearing: &BallBearing) -> BearingGeometry {
    let shaft = |rotor: usize| if rotor == 0 { 1 } else { 2 };
    BearingGeometry {
        bearing: bearing.id.clone(),
        balls: bearing.balls,
        inner_race_radius: bearing.inner_race_radius,
        outer_race_radius: bearing.outer_race_radius,
        inner_shaft: shaft(bearing.inner_rotor),
        outer_shaft: bearing.outer_rotor.map(shaft),
    }
}
