//! Spectrum cascades: one simulation per speed, run in parallel, their spectra on a common
//! frequency grid, and every labelled combination line's amplitude against speed (the paper's
//! Figure 4 as data).
//!
//! Points run on worker threads that take the next point from a shared counter, the costliest
//! (fastest) speeds first so that the last to finish are short. The calling thread only
//! collects results, reports progress (points finished / points) and keeps the order.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::parallel::parallel_map;
use super::request::{Channel, RubResult, SimulationRequest, SolverSettings, Start};
use super::run::{Progress, SimulationError, check_nyquist, prepare, rotor_frequencies_hz, run_at};
use crate::diagnosis::Verdict;
use crate::model::RotorSystem;
use crate::signal::{LabelledPeak, LineKind};

/// The speeds of a cascade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SpeedSweep {
    /// The first rotor (LP) from `lp_rpm_start` to `lp_rpm_stop` in `steps` evenly spaced
    /// points (both ends included), the second (HP) at `speed_ratio` × LP.
    Range {
        /// The first rotor's first speed, rpm.
        lp_rpm_start: f64,
        /// The first rotor's last speed, rpm.
        lp_rpm_stop: f64,
        /// Number of speeds, both ends included.
        #[cfg_attr(feature = "openapi", schema(minimum = 1))]
        steps: usize,
        /// The second rotor's speed over the first's, κ.
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        speed_ratio: f64,
    },
    /// Explicit points: the speed of every rotor, rpm, by rotor id, at each.
    Points(Vec<BTreeMap<String, f64>>),
}

/// A spectrum cascade of one rotor system over speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct CascadeRequest {
    /// The speeds: a range of the first rotor's with the second at a ratio, or explicit points.
    pub speeds: SpeedSweep,
    /// Time simulated and discarded before each record, s (default 2).
    #[serde(default = "crate::simulation::defaults::transient_time")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub transient_time: f64,
    /// Time recorded at each speed, s (default 2).
    #[serde(default = "crate::simulation::defaults::record_time")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub record_time: f64,
    /// Sample rate of each record, Hz (default 5000).
    #[serde(default = "crate::simulation::defaults::sample_rate_hz")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub sample_rate_hz: f64,
    /// Highest frequency kept in the cascade's spectra, Hz (default 250).
    #[serde(default = "crate::simulation::defaults::max_frequency_hz")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub max_frequency_hz: f64,
    /// Channels to record; empty means x and y of every node that carries an unbalance.
    #[serde(default)]
    pub channels: Vec<Channel>,
    /// Where each speed's integration starts: at rest (default) or the static equilibrium.
    #[serde(default)]
    pub start: Start,
    /// Integrator settings (defaults: Dormand–Prince, rtol 1e-6).
    #[serde(default)]
    pub solver: SolverSettings,
}

/// Most points a cascade may have.
pub const MAX_CASCADE_POINTS: usize = 1000;

/// Why a cascade was rejected before it ran. `field` is the JSON path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CascadeError {
    /// A range's number of speeds outside 1 to `max`.
    #[error("speeds.range.steps: must be between 1 and {max}, got {steps}")]
    Steps {
        /// The number given.
        steps: usize,
        /// The most a cascade takes.
        max: usize,
    },
    /// A list of points outside 1 to `max` long.
    #[error("speeds.points: must hold between 1 and {max} points, got {points}")]
    Points {
        /// The number given.
        points: usize,
        /// The most a cascade takes.
        max: usize,
    },
    /// A speed that is NaN or infinite.
    #[error("{field}: must be a finite number, got {value}")]
    NotFinite {
        /// The value's JSON path.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A speed ratio that is not positive.
    #[error("speeds.range.speed_ratio: must be positive, got {value}")]
    Ratio {
        /// The ratio given.
        value: f64,
    },
    /// A highest frequency that is not positive or above the Nyquist frequency.
    #[error(
        "max_frequency_hz: must be positive and at most the Nyquist frequency {nyquist_hz} Hz, got {value}"
    )]
    MaxFrequency {
        /// The frequency given, Hz.
        value: f64,
        /// Half the sample rate, Hz.
        nyquist_hz: f64,
    },
    /// A range of speeds for a system that has not two rotors.
    #[error("speeds: a range needs a system of two rotors; this one has {rotors}")]
    RangeNeedsTwoRotors {
        /// The system's rotors.
        rotors: usize,
    },
    /// A point's speeds do not fit the system; `index` is the point.
    #[error("speeds.points[{index}]: {error}")]
    Point {
        /// The point, from 0.
        index: usize,
        /// Why its simulation was refused.
        error: Box<SimulationError>,
    },
    /// A simulation refused the request (the system, the record) or stopped (cancelled).
    #[error("{0}")]
    Simulation(#[from] SimulationError),
    /// Every speed failed: there is no cascade to show.
    #[error("every one of the {points} speeds failed; the first: {first}")]
    NoSpeedSucceeded {
        /// The number of speeds.
        points: usize,
        /// The first one's error.
        first: String,
    },
}

impl CascadeError {
    /// The JSON path of the value that was rejected.
    pub fn field(&self) -> Option<String> {
        Some(match self {
            Self::Steps { .. } => "speeds.range.steps".to_owned(),
            Self::Points { .. } => "speeds.points".to_owned(),
            Self::NotFinite { field, .. } => (*field).to_owned(),
            Self::Ratio { .. } => "speeds.range.speed_ratio".to_owned(),
            Self::MaxFrequency { .. } => "max_frequency_hz".to_owned(),
            Self::RangeNeedsTwoRotors { .. } => "speeds".to_owned(),
            Self::Point { index, .. } => format!("speeds.points[{index}]"),
            Self::Simulation(e) => return e.field(),
            Self::NoSpeedSucceeded { .. } => return None,
        })
    }
}

impl CascadeRequest {
    /// The speeds of every point, rpm by rotor id, in the sweep's order.
    pub fn points(&self, system: &RotorSystem) -> Result<Vec<BTreeMap<String, f64>>, CascadeError> {
        match &self.speeds {
            SpeedSweep::Range {
                lp_rpm_start,
                lp_rpm_stop,
                steps,
                speed_ratio,
            } => {
                if !(1..=MAX_CASCADE_POINTS).contains(steps) {
                    return Err(CascadeError::Steps {
                        steps: *steps,
                        max: MAX_CASCADE_POINTS,
                    });
                }
                for (field, value) in [
                    ("speeds.range.lp_rpm_start", *lp_rpm_start),
                    ("speeds.range.lp_rpm_stop", *lp_rpm_stop),
                    ("speeds.range.speed_ratio", *speed_ratio),
                ] {
                    if !value.is_finite() {
                        return Err(CascadeError::NotFinite { field, value });
                    }
                }
                if *speed_ratio <= 0.0 {
                    return Err(CascadeError::Ratio {
                        value: *speed_ratio,
                    });
                }
                let [lp, hp] = match &system.rotors[..] {
                    [lp, hp] => [lp.id.clone(), hp.id.clone()],
                    rotors => {
                        return Err(CascadeError::RangeNeedsTwoRotors {
                            rotors: rotors.len(),
                        });
                    }
                };
                let spacing = if *steps > 1 {
                    (lp_rpm_stop - lp_rpm_start) / (*steps - 1) as f64
                } else {
                    0.0
                };
                Ok((0..*steps)
                    .map(|k| {
                        let rpm = lp_rpm_start + k as f64 * spacing;
                        BTreeMap::from([(lp.clone(), rpm), (hp.clone(), rpm * speed_ratio)])
                    })
                    .collect())
            }
            SpeedSweep::Points(points) => {
                if !(1..=MAX_CASCADE_POINTS).contains(&points.len()) {
                    return Err(CascadeError::Points {
                        points: points.len(),
                        max: MAX_CASCADE_POINTS,
                    });
                }
                Ok(points.clone())
            }
        }
    }

    /// The simulation run at one point.
    pub fn simulation(&self, speeds_rpm: BTreeMap<String, f64>) -> SimulationRequest {
        SimulationRequest {
            speeds_rpm,
            transient_time: self.transient_time,
            record_time: self.record_time,
            sample_rate_hz: self.sample_rate_hz,
            channels: self.channels.clone(),
            start: self.start,
            solver: self.solver.clone(),
            include_waveforms: false,
        }
    }
}

/// The common frequency grid: bin k is at k × `resolution_hz`, k = 0 … `bins` − 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FrequencyGrid {
    /// Bin spacing, Hz (1 / record_time).
    pub resolution_hz: f64,
    /// Number of bins, from 0 Hz.
    pub bins: usize,
    /// Frequency of the last bin, Hz.
    pub max_frequency_hz: f64,
}

/// One channel at one speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CascadeChannel {
    /// The node's id.
    pub node: u32,
    /// x horizontal, y vertical (up).
    pub direction: crate::simulation::Direction,
    /// Amplitude spectrum on the cascade's grid, m.
    pub amplitudes: Vec<f64>,
    /// Labelled peaks up to the grid's last bin, by frequency; amplitudes in m.
    pub peaks: Vec<LabelledPeak>,
    /// Fraction of the variance carried by all the peaks, 0 to 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_power_fraction: Option<f64>,
    /// The rub-impact verdict on this channel at this speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
}

/// One speed of a cascade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CascadePoint {
    /// Speed of every rotor, rpm, by rotor id.
    pub speeds_rpm: BTreeMap<String, f64>,
    /// Rotation frequency of each rotor, Hz, by rotor id.
    pub rotor_frequencies_hz: BTreeMap<String, f64>,
    /// Empty when the point failed.
    pub channels: Vec<CascadeChannel>,
    /// What each rub limiter saw at this speed.
    pub rub: Vec<RubResult>,
    /// Why the point failed (the integrator diverged, say); the other points still count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// One combination line m·N1 + n·N2 at one channel, against speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ComponentTrack {
    /// As the paper's tables write it: `N2-N1`.
    pub label: String,
    /// Multiple of N1.
    pub m: i32,
    /// Multiple of N2.
    pub n: i32,
    /// The node's id.
    pub node: u32,
    /// x horizontal, y vertical (up).
    pub direction: crate::simulation::Direction,
    /// Amplitude of the labelled peak at each point, m; null where the line was not found.
    pub amplitudes: Vec<Option<f64>>,
}

/// The result of a cascade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CascadeResult {
    /// Rotor ids in the system's order: the first turns at N1, the second at N2.
    pub rotors: Vec<String>,
    /// The frequency grid every spectrum of the cascade is on.
    pub frequencies: FrequencyGrid,
    /// Points in the sweep's order.
    pub points: Vec<CascadePoint>,
    /// Every combination line labelled at any point, by channel, then order |m| + |n|.
    pub components: Vec<ComponentTrack>,
    /// Worker threads used.
    pub threads: usize,
    /// Right-hand-side evaluations over all points.
    pub rhs_evaluations: u64,
}

/// A cascade checked against its system, ready to run.
pub struct PreparedCascade {
    points: Vec<BTreeMap<String, f64>>,
    grid: FrequencyGrid,
    prepared: super::run::Prepared,
    /// Rotor speeds of each point, rad/s.
    rotor_speeds: Vec<Vec<f64>>,
}

impl PreparedCascade {
    /// How many speeds it simulates.
    pub fn point_count(&self) -> usize {
        self.points.len()
    }
    /// How many channels each speed records.
    pub fn channel_count(&self) -> usize {
        self.prepared.channel_count()
    }
    /// The frequencies every point's spectra are kept at.
    pub fn frequency_grid(&self) -> FrequencyGrid {
        self.grid
    }
    /// The speeds of the first point, rpm by rotor id.
    pub fn first_point(&self) -> &BTreeMap<String, f64> {
        &self.points[0]
    }
}

/// Checks `request` against `system`: every point's speeds, the times and the grid.
pub fn prepare_cascade(
    system: &RotorSystem,
    request: &CascadeRequest,
) -> Result<PreparedCascade, CascadeError> {
    let points = request.points(system)?;
    let first = request.simulation(points[0].clone());
    let prepared = prepare(system, &first)?;
    let rotor_speeds = points
        .iter()
        .enumerate()
        .map(|(index, speeds)| {
            let point = |error| CascadeError::Point {
                index,
                error: Box::new(error),
            };
            let rotor_speeds = prepared
                .model
                .rotor_speeds(speeds)
                .map_err(|e| point(SimulationError::Speeds(e)))?;
            check_nyquist(&prepared.model, &rotor_speeds, request.sample_rate_hz)
                .map_err(|e| point(SimulationError::Request(e)))?;
            Ok::<_, CascadeError>(rotor_speeds)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let nyquist_hz = request.sample_rate_hz / 2.0;
    let f_max = request.max_frequency_hz;
    if !f_max.is_finite() || f_max <= 0.0 || f_max > nyquist_hz {
        return Err(CascadeError::MaxFrequency {
            value: f_max,
            nyquist_hz,
        });
    }
    let samples = first.sample_count();
    let resolution_hz = request.sample_rate_hz / samples as f64;
    let bins = ((f_max / resolution_hz).floor() as usize + 1).min(samples / 2 + 1);
    Ok(PreparedCascade {
        points,
        grid: FrequencyGrid {
            resolution_hz,
            bins,
            max_frequency_hz: (bins - 1) as f64 * resolution_hz,
        },
        prepared,
        rotor_speeds,
    })
}

/// Simulates every point of `request` on `system` on `threads` worker threads.
pub fn cascade(
    system: &RotorSystem,
    request: &CascadeRequest,
    threads: usize,
    progress: Progress<'_>,
) -> Result<CascadeResult, CascadeError> {
    let mut prepared = prepare_cascade(system, request)?;
    // One equilibrium for every speed: it does not depend on speed.
    prepared.prepared = prepared.prepared.settled()?;
    run_cascade(&prepared, request, threads, progress)
}

/// Runs a prepared cascade. A point whose simulation fails keeps its error; cancelling stops
/// every point and fails the whole.
pub fn run_cascade(
    prepared: &PreparedCascade,
    request: &CascadeRequest,
    threads: usize,
    progress: Progress<'_>,
) -> Result<CascadeResult, CascadeError> {
    let total = prepared.points.len();
    let threads = threads.clamp(1, total);
    // The fastest points take the most steps: they go first.
    let mut order: Vec<usize> = (0..total).collect();
    order.sort_by(|&a, &b| {
        let cost = |k: usize| {
            prepared.rotor_speeds[k]
                .iter()
                .map(|w| w.abs())
                .sum::<f64>()
        };
        cost(b).total_cmp(&cost(a))
    });
    let cancel = progress.cancel;
    let outcomes = parallel_map(
        &order,
        threads,
        |&k| run_point(prepared, request, k, cancel),
        |finished, outcome| {
            (progress.report)(finished as f64 / total as f64);
            !matches!(outcome, Err(e) if e.is_cancelled())
        },
    );
    let mut points: Vec<Option<CascadePoint>> = vec![None; total];
    let mut rhs_evaluations = 0;
    let mut cancelled = None;
    for (&k, outcome) in order.iter().zip(outcomes) {
        match outcome {
            Some(Ok((point, evaluations))) => {
                rhs_evaluations += evaluations;
                points[k] = Some(point);
            }
            Some(Err(error)) if error.is_cancelled() => cancelled = Some(error),
            Some(Err(error)) => points[k] = Some(failed_point(prepared, k, &error)),
            None => {}
        }
    }
    if let Some(error) = cancelled {
        return Err(error.into());
    }
    let points: Vec<CascadePoint> = points
        .into_iter()
        .map(|p| p.expect("every point ran"))
        .collect();
    if let Some(first) = points.iter().find_map(|p| p.error.clone())
        && points.iter().all(|p| p.error.is_some())
    {
        return Err(CascadeError::NoSpeedSucceeded {
            points: points.len(),
            first,
        });
    }
    Ok(CascadeResult {
        rotors: prepared.prepared.model.rotor_ids.clone(),
        frequencies: prepared.grid,
        components: tracks(&points),
        points,
        threads,
        rhs_evaluations,
    })
}

/// Simulates point `k`; the point and its right-hand-side evaluations.
fn run_point(
    prepared: &PreparedCascade,
    request: &CascadeRequest,
    k: usize,
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<(CascadePoint, u64), SimulationError> {
    let simulation = request.simulation(prepared.points[k].clone());
    let (result, spectra) = run_at(
        &prepared.prepared,
        &prepared.rotor_speeds[k],
        &simulation,
        Progress {
            report: &mut |_| {},
            cancel,
        },
    )?;
    let f_max = prepared.grid.max_frequency_hz;
    let channels = result
        .channels
        .into_iter()
        .zip(spectra)
        .map(|(channel, spectrum)| CascadeChannel {
            node: channel.node,
            direction: channel.direction,
            amplitudes: spectrum.amplitudes[..prepared.grid.bins].to_vec(),
            peaks: channel
                .spectrum
                .peaks
                .into_iter()
                .filter(|p| p.frequency_hz <= f_max)
                .collect(),
            line_power_fraction: channel.spectrum.line_power_fraction,
            verdict: channel.verdict,
        })
        .collect();
    let point = CascadePoint {
        speeds_rpm: result.speeds_rpm,
        rotor_frequencies_hz: result.rotor_frequencies_hz,
        channels,
        rub: result.rub,
        error: None,
    };
    Ok((point, result.solver.rhs_evaluations))
}

fn failed_point(prepared: &PreparedCascade, k: usize, error: &SimulationError) -> CascadePoint {
    CascadePoint {
        speeds_rpm: prepared.points[k].clone(),
        rotor_frequencies_hz: rotor_frequencies_hz(
            &prepared.prepared.model,
            &prepared.rotor_speeds[k],
        ),
        channels: Vec::new(),
        rub: Vec::new(),
        error: Some(error.to_string()),
    }
}

/// Every combination line labelled at some point, per channel, with its amplitude at each.
pub(super) fn tracks(points: &[CascadePoint]) -> Vec<ComponentTrack> {
    // Keyed by channel (as first seen), then order, then (m, n).
    let mut found: BTreeMap<(usize, u32, i32, i32), ComponentTrack> = BTreeMap::new();
    let mut channel_order: Vec<(u32, crate::simulation::Direction)> = Vec::new();
    for (k, point) in points.iter().enumerate() {
        for channel in &point.channels {
            let key = (channel.node, channel.direction);
            let c = channel_order
                .iter()
                .position(|&x| x == key)
                .unwrap_or_else(|| {
                    channel_order.push(key);
                    channel_order.len() - 1
                });
            for peak in &channel.peaks {
                let (
                    LineKind::Fundamental | LineKind::Harmonic | LineKind::Mixed,
                    Some(m),
                    Some(n),
                ) = (peak.kind, peak.m, peak.n)
                else {
                    continue;
                };
                let label = &peak.label;
                let order = m.unsigned_abs() + n.unsigned_abs();
                let track = found
                    .entry((c, order, m, n))
                    .or_insert_with(|| ComponentTrack {
                        label: label.clone(),
                        m,
                        n,
                        node: channel.node,
                        direction: channel.direction,
                        amplitudes: vec![None; points.len()],
                    });
                // Two peaks with one label: the stronger counts.
                let slot = &mut track.amplitudes[k];
                *slot = Some(slot.map_or(peak.amplitude, |a: f64| a.max(peak.amplitude)));
            }
        }
    }
    found.into_values().collect()
}
