//! What a simulation is asked for, what it answers, and the checks on the question.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::diagnosis::Verdict;
use crate::signal::{BearingLine, LabelledPeak};
use crate::solver::{Method, SolverStatistics};

/// A displacement direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Horizontal.
    X,
    /// Vertical, up.
    Y,
}

/// One recorded displacement: a node and a direction, written `7y` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// The node's id.
    pub node: u32,
    /// x horizontal, y vertical (up).
    pub direction: Direction,
}

impl std::fmt::Display for Channel {
    /// As the command line writes it: `7y`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let direction = match self.direction {
            Direction::X => 'x',
            Direction::Y => 'y',
        };
        write!(f, "{}{direction}", self.node)
    }
}

impl std::str::FromStr for Channel {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (node, direction) = match text.char_indices().last() {
            Some((i, 'x' | 'X')) => (&text[..i], Direction::X),
            Some((i, 'y' | 'Y')) => (&text[..i], Direction::Y),
            _ => {
                return Err(format!(
                    "channel {text:?}: write a node id and x or y, as 7y"
                ));
            }
        };
        let node = node
            .parse()
            .map_err(|_| format!("channel {text:?}: {node:?} is not a node id"))?;
        Ok(Self { node, direction })
    }
}

/// Integrator settings of a request. Defaults: Dormand–Prince, rtol 1e-6, absolute tolerances
/// 1e-11 m and 1e-8 m/s, largest step 1 ms, RK4 step 5 µs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct SolverSettings {
    /// The integrator: `dormand_prince` (adaptive 5(4), the default: the cheapest for the
    /// accuracy on this model), `tsitouras` 5(4), `verner` 6(5), `dop853` 8(5,3), or `rk4`
    /// (fixed step, the reference).
    pub method: Method,
    /// Relative tolerance (Dormand–Prince).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub rtol: f64,
    /// Absolute tolerance on displacements, m.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub atol_displacement: f64,
    /// Absolute tolerance on velocities, m/s.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub atol_velocity: f64,
    /// Largest step, s (Dormand–Prince).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub max_step: f64,
    /// Step of the fixed-step RK4 reference, s.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub fixed_step: f64,
    /// Largest number of steps before the run is given up.
    #[cfg_attr(feature = "openapi", schema(minimum = 1))]
    pub max_steps: u64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            method: Method::DormandPrince,
            rtol: 1e-6,
            atol_displacement: 1e-11,
            atol_velocity: 1e-8,
            max_step: 1e-3,
            fixed_step: 5e-6,
            max_steps: 200_000_000,
        }
    }
}

/// Where the integration starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// At rest at X = 0, the rotors on the axis (docs/model.md §2).
    #[default]
    Rest,
    /// At rest at the static equilibrium under gravity, found by Newton's method through the
    /// nonlinear bearings.
    StaticEquilibrium,
}

/// A simulation of one rotor system at fixed speeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SimulationRequest {
    /// Speed of every rotor, rpm, by rotor id: `{"lp": 2000, "hp": 3160}`.
    pub speeds_rpm: BTreeMap<String, f64>,
    /// Time simulated and discarded before the record, s (default 2).
    #[serde(default = "crate::simulation::defaults::transient_time")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub transient_time: f64,
    /// Time recorded, s (default 2).
    #[serde(default = "crate::simulation::defaults::record_time")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub record_time: f64,
    /// Sample rate of the record, Hz (default 5000).
    #[serde(default = "crate::simulation::defaults::sample_rate_hz")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub sample_rate_hz: f64,
    /// Channels to record; empty means x and y of every node that carries an unbalance.
    #[serde(default)]
    pub channels: Vec<Channel>,
    /// Where the integration starts (default `rest`).
    #[serde(default)]
    pub start: Start,
    /// Integrator settings (defaults: Dormand–Prince, rtol 1e-6).
    #[serde(default)]
    pub solver: SolverSettings,
    /// Whether each channel's samples are returned.
    #[serde(default)]
    pub include_waveforms: bool,
}

/// Default time simulated and discarded, s.
pub const DEFAULT_TRANSIENT_TIME: f64 = 2.0;
/// Default time recorded, s.
pub const DEFAULT_RECORD_TIME: f64 = 2.0;
/// Default highest frequency of a cascade, Hz.
pub const DEFAULT_MAX_FREQUENCY_HZ: f64 = 250.0;
/// Default sample rate, Hz.
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 5000.0;

/// The defaults as serde wants them (`#[serde(default = "…")]`), for every request type that
/// takes them, here and in the service.
pub mod defaults {
    /// [`DEFAULT_TRANSIENT_TIME`](super::DEFAULT_TRANSIENT_TIME), s.
    pub fn transient_time() -> f64 {
        super::DEFAULT_TRANSIENT_TIME
    }
    /// [`DEFAULT_RECORD_TIME`](super::DEFAULT_RECORD_TIME), s.
    pub fn record_time() -> f64 {
        super::DEFAULT_RECORD_TIME
    }
    /// [`DEFAULT_SAMPLE_RATE_HZ`](super::DEFAULT_SAMPLE_RATE_HZ), Hz.
    pub fn sample_rate_hz() -> f64 {
        super::DEFAULT_SAMPLE_RATE_HZ
    }
    /// [`DEFAULT_MAX_FREQUENCY_HZ`](super::DEFAULT_MAX_FREQUENCY_HZ), Hz.
    pub fn max_frequency_hz() -> f64 {
        super::DEFAULT_MAX_FREQUENCY_HZ
    }
}

impl SimulationRequest {
    /// The defaults at the given speeds.
    pub fn at_speeds(speeds_rpm: BTreeMap<String, f64>) -> Self {
        Self {
            speeds_rpm,
            transient_time: DEFAULT_TRANSIENT_TIME,
            record_time: DEFAULT_RECORD_TIME,
            sample_rate_hz: DEFAULT_SAMPLE_RATE_HZ,
            channels: Vec::new(),
            start: Start::Rest,
            solver: SolverSettings::default(),
            include_waveforms: false,
        }
    }
}

/// Largest number of samples per channel a request may ask for.
pub const MAX_SAMPLES_PER_CHANNEL: f64 = 5e7;
/// Fewest samples per channel that make a spectrum worth its name.
pub const MIN_SAMPLES_PER_CHANNEL: f64 = 16.0;

/// Why a request (not its rotor system) was rejected. `field` is the JSON path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RequestError {
    /// A number that is NaN or infinite.
    #[error("{field}: must be a finite number, got {value}")]
    NotFinite {
        /// The value's JSON path.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number that must be above zero.
    #[error("{field}: must be positive, got {value}")]
    NotPositive {
        /// The value's JSON path.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number that must be zero or above.
    #[error("{field}: must not be negative, got {value}")]
    Negative {
        /// The value's JSON path.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A record of too few or too many samples.
    #[error(
        "record_time × sample_rate_hz gives {samples} samples; between {min} and {max} are allowed"
    )]
    SampleCount {
        /// record_time × sample_rate_hz.
        samples: f64,
        /// The fewest allowed.
        min: f64,
        /// The most allowed.
        max: f64,
    },
    /// A step budget of zero.
    #[error("solver.max_steps: must be at least 1")]
    NoSteps,
    /// A channel at a node the system does not have.
    #[error("channels[{index}].node: there is no node with id {node}")]
    UnknownChannelNode {
        /// The channel, from 0.
        index: usize,
        /// The node given.
        node: u32,
    },
    /// A rotor turning at or above the record's Nyquist frequency.
    #[error(
        "sample_rate_hz: rotor {rotor} turns at {hz:.3} Hz, at or above the record's Nyquist frequency {nyquist_hz:.3} Hz; sample at more than twice its frequency"
    )]
    SpeedAboveNyquist {
        /// The rotor's id.
        rotor: String,
        /// Its frequency, Hz.
        hz: f64,
        /// Half the sample rate, Hz.
        nyquist_hz: f64,
    },
}

impl RequestError {
    /// The JSON path of the value that was rejected.
    pub fn field(&self) -> String {
        match self {
            Self::NotFinite { field, .. }
            | Self::NotPositive { field, .. }
            | Self::Negative { field, .. } => (*field).to_owned(),
            Self::SampleCount { .. } => "record_time".to_owned(),
            Self::NoSteps => "solver.max_steps".to_owned(),
            Self::UnknownChannelNode { index, .. } => format!("channels[{index}].node"),
            Self::SpeedAboveNyquist { .. } => "sample_rate_hz".to_owned(),
        }
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), RequestError> {
    if !value.is_finite() {
        Err(RequestError::NotFinite { field, value })
    } else if value <= 0.0 {
        Err(RequestError::NotPositive { field, value })
    } else {
        Ok(())
    }
}

impl SimulationRequest {
    /// Checks the request's own numbers (speeds and channels are checked against the model).
    pub fn check(&self) -> Result<(), RequestError> {
        if !self.transient_time.is_finite() {
            return Err(RequestError::NotFinite {
                field: "transient_time",
                value: self.transient_time,
            });
        }
        if self.transient_time < 0.0 {
            return Err(RequestError::Negative {
                field: "transient_time",
                value: self.transient_time,
            });
        }
        positive("record_time", self.record_time)?;
        positive("sample_rate_hz", self.sample_rate_hz)?;
        let samples = (self.record_time * self.sample_rate_hz).round();
        if !(MIN_SAMPLES_PER_CHANNEL..=MAX_SAMPLES_PER_CHANNEL).contains(&samples) {
            return Err(RequestError::SampleCount {
                samples,
                min: MIN_SAMPLES_PER_CHANNEL,
                max: MAX_SAMPLES_PER_CHANNEL,
            });
        }
        let s = &self.solver;
        positive("solver.rtol", s.rtol)?;
        positive("solver.atol_displacement", s.atol_displacement)?;
        positive("solver.atol_velocity", s.atol_velocity)?;
        positive("solver.max_step", s.max_step)?;
        positive("solver.fixed_step", s.fixed_step)?;
        if s.max_steps == 0 {
            return Err(RequestError::NoSteps);
        }
        Ok(())
    }

    /// Number of samples per channel.
    pub fn sample_count(&self) -> usize {
        (self.record_time * self.sample_rate_hz).round() as usize
    }
}

/// The spectrum of one channel, as docs/model.md §5 describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SpectrumSummary {
    /// Frequency resolution, Hz.
    pub resolution_hz: f64,
    /// Labelled peaks sorted by frequency; amplitudes in m.
    pub peaks: Vec<LabelledPeak>,
    /// Fraction of the channel's variance carried by the peaks, 0 to 1, as in a diagnosis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_power_fraction: Option<f64>,
}

/// One recorded channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelResult {
    /// The node's id.
    pub node: u32,
    /// x horizontal, y vertical (up).
    pub direction: Direction,
    /// Displacement samples, m, when waveforms were asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples: Option<Vec<f64>>,
    /// The channel's amplitude spectrum, labelled.
    pub spectrum: SpectrumSummary,
    /// The rub-impact verdict on this channel without a baseline (for systems of two rotors).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
}

/// What one rub limiter saw in the recorded window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RubResult {
    /// The node the limiter is at.
    pub node: u32,
    /// Contacts begun.
    pub impacts: u64,
    /// Fraction of the record in contact, 0 to 1.
    pub contact_fraction: f64,
    /// Largest normal force, N.
    pub max_normal_force: f64,
    /// When the node first touched the limiter, s from the start of the run (the transient
    /// included); null when it never did, so that the run was the same as without the limiter.
    #[serde(default)]
    pub first_contact_time: Option<f64>,
}

/// The result of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SimulationResult {
    /// Rotor ids in the system's order: the first turns at N1, the second at N2.
    pub rotors: Vec<String>,
    /// The speeds simulated, rpm, by rotor id.
    pub speeds_rpm: BTreeMap<String, f64>,
    /// Rotation frequency of each rotor, Hz, by rotor id.
    pub rotor_frequencies_hz: BTreeMap<String, f64>,
    /// Sample rate of the record, Hz.
    pub sample_rate_hz: f64,
    /// Start and length of the recorded window, s.
    pub record_start: f64,
    /// Length of the record, s.
    pub record_time: f64,
    /// Varying-compliance frequency of each ball bearing, Hz.
    pub bearing_lines: Vec<BearingLine>,
    /// The recorded channels, in the request's order.
    pub channels: Vec<ChannelResult>,
    /// What each rub limiter saw in the record.
    pub rub: Vec<RubResult>,
    /// What the integrator did.
    pub solver: SolverStatistics,
}
