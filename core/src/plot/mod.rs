//! Pictures of results as SVG, drawn with plotters and no system fonts (text stays `<text>`):
//! a spectrum with its labelled peaks, a spectrum cascade over speed with the order lines
//! m·N1 + n·N2 as guides, the tracked lines against speed, an orbit and a waveform.
//!
//! Displacements are drawn in µm and frequencies in Hz; a measured signal keeps its own unit.

#![warn(missing_docs)]

mod draw;

use std::str::FromStr;

use crate::diagnosis::DiagnosisReport;
use crate::model::RotorSystem;
use crate::signal::Spectrum;
use crate::simulation::{CascadeResult, Channel, Direction, SimulationResult};

pub use draw::{
    RocCurve, SpectrumView, Unit, cascade_svg, orbit_svg, roc_svg, spectrum_svg, tick, tracks_svg,
    waveform_svg,
};

/// What is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotKind {
    /// An amplitude spectrum with its labelled peaks.
    Spectrum,
    /// A cascade's spectra over speed, as a waterfall or a heatmap.
    Cascade,
    /// A cascade's labelled components' amplitudes against speed.
    Tracks,
    /// A node's y against its x (with the rub clearance, when the system is given).
    Orbit,
    /// A channel's samples against time.
    Waveform,
}

impl PlotKind {
    /// Every kind, in the order the help lists them.
    pub const ALL: [Self; 5] = [
        Self::Spectrum,
        Self::Cascade,
        Self::Tracks,
        Self::Orbit,
        Self::Waveform,
    ];

    /// Its name (`spectrum`, `orbit`), as `?kind=` and `--plot-kind` take it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Spectrum => "spectrum",
            Self::Cascade => "cascade",
            Self::Tracks => "tracks",
            Self::Orbit => "orbit",
            Self::Waveform => "waveform",
        }
    }
}

impl FromStr for PlotKind {
    type Err = PlotError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == text)
            .ok_or_else(|| PlotError::UnknownKind {
                kind: text.to_owned(),
            })
    }
}

/// Amplitude axis of a spectrum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(rename_all = "lowercase"))]
pub enum AmplitudeScale {
    /// Amplitudes as they are.
    #[default]
    Linear,
    /// Amplitudes on a logarithmic axis.
    Log,
}

impl FromStr for AmplitudeScale {
    type Err = PlotError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "linear" => Ok(Self::Linear),
            "log" => Ok(Self::Log),
            _ => Err(PlotError::BadOption {
                option: "scale",
                value: text.to_owned(),
                allowed: "linear, log",
            }),
        }
    }
}

/// How a cascade shows amplitude.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(rename_all = "lowercase"))]
pub enum CascadeStyle {
    /// One spectrum line per speed, stacked up the speed axis.
    #[default]
    Waterfall,
    /// Speed × frequency, amplitude as colour (dB below the largest line; the scale is
    /// always logarithmic).
    Heatmap,
}

impl FromStr for CascadeStyle {
    type Err = PlotError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "waterfall" => Ok(Self::Waterfall),
            "heatmap" => Ok(Self::Heatmap),
            _ => Err(PlotError::BadOption {
                option: "style",
                value: text.to_owned(),
                allowed: "waterfall, heatmap",
            }),
        }
    }
}

/// Which part of a result to draw, and how.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotOptions {
    /// The channel (spectrum, waveform, cascade, tracks); default the first recorded. For an
    /// orbit only its node counts.
    pub channel: Option<Channel>,
    /// The node of an orbit, when no channel is given.
    pub node: Option<u32>,
    /// A spectrum's amplitude axis.
    pub scale: AmplitudeScale,
    /// A cascade's drawing: waterfall or heatmap.
    pub style: CascadeStyle,
    /// The point of a cascade whose spectrum is drawn (index in the sweep).
    pub point: Option<usize>,
}

/// Why a plot could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A plot kind that does not exist.
    #[error(
        "kind: there is no plot kind {kind:?}; the kinds are spectrum, cascade, tracks, orbit, waveform"
    )]
    UnknownKind {
        /// The kind asked for.
        kind: String,
    },
    /// An option's value that is not one it takes.
    #[error("{option}: {value:?} is not one of {allowed}")]
    BadOption {
        /// The option (`scale`, `style`).
        option: &'static str,
        /// The value given.
        value: String,
        /// The values it takes.
        allowed: &'static str,
    },
    /// A kind this result cannot be drawn as (tracks of a simulation, say).
    #[error("kind: {kind} plots are drawn from {needs}, not from {from}")]
    WrongResult {
        /// The kind asked for.
        kind: &'static str,
        /// What it is drawn from.
        needs: &'static str,
        /// What was given.
        from: &'static str,
    },
    /// A channel the result did not record.
    #[error("channel: {channel} was not recorded; the channels are {available}")]
    UnknownChannel {
        /// The channel asked for (`7y`).
        channel: String,
        /// The channels recorded.
        available: String,
    },
    /// An orbit of a node without both of its directions recorded.
    #[error("channel: an orbit needs x and y of node {node}; the channels are {available}")]
    NoOrbit {
        /// The node asked for.
        node: u32,
        /// The channels recorded.
        available: String,
    },
    /// A plot of samples from a simulation that kept none.
    #[error(
        "kind: a {kind} plot needs the samples, and this simulation kept none; run it with include_waveforms (--waveform)"
    )]
    NoWaveforms {
        /// The kind asked for.
        kind: &'static str,
    },
    /// A cascade point that does not exist.
    #[error("point: the cascade has {points} points, numbered from 0; got {point}")]
    NoSuchPoint {
        /// The point asked for.
        point: usize,
        /// The cascade's number of points.
        points: usize,
    },
    /// A cascade point whose simulation failed.
    #[error("point: point {point} failed ({error}) and has no spectrum")]
    FailedPoint {
        /// The point asked for.
        point: usize,
        /// Its simulation's error.
        error: String,
    },
    /// The drawing itself failed.
    #[error("the plot could not be drawn: {0}")]
    Draw(String),
}

impl PlotError {
    /// The request field the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::UnknownKind { .. } | Self::WrongResult { .. } | Self::NoWaveforms { .. } => {
                "kind"
            }
            Self::BadOption { option, .. } => option,
            Self::UnknownChannel { .. } | Self::NoOrbit { .. } => "channel",
            Self::NoSuchPoint { .. } | Self::FailedPoint { .. } => "point",
            Self::Draw(_) => "kind",
        }
    }
}

fn channel_name(node: u32, direction: Direction) -> String {
    let d = match direction {
        Direction::X => "x",
        Direction::Y => "y",
    };
    format!("{node}{d}")
}

fn list(channels: impl Iterator<Item = (u32, Direction)>) -> String {
    channels
        .map(|(n, d)| channel_name(n, d))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Index of the chosen channel (the first when none is chosen).
fn pick(channels: &[(u32, Direction)], wanted: Option<Channel>) -> Result<usize, PlotError> {
    match wanted {
        None if !channels.is_empty() => Ok(0),
        None => Err(PlotError::UnknownChannel {
            channel: "(any)".to_owned(),
            available: "none".to_owned(),
        }),
        Some(c) => channels
            .iter()
            .position(|&(n, d)| n == c.node && d == c.direction)
            .ok_or_else(|| PlotError::UnknownChannel {
                channel: channel_name(c.node, c.direction),
                available: list(channels.iter().copied()),
            }),
    }
}

/// Draws `kind` from a simulation's result; `system` supplies the rub clearance drawn on an
/// orbit.
pub fn plot_simulation(
    result: &SimulationResult,
    system: Option<&RotorSystem>,
    kind: PlotKind,
    options: &PlotOptions,
) -> Result<String, PlotError> {
    let channels: Vec<(u32, Direction)> = result
        .channels
        .iter()
        .map(|c| (c.node, c.direction))
        .collect();
    let speeds = speeds_caption(&result.rotors, &result.speeds_rpm);
    match kind {
        PlotKind::Spectrum => {
            let index = pick(&channels, options.channel)?;
            let channel = &result.channels[index];
            let spectrum = channel
                .samples
                .as_ref()
                .map(|s| Spectrum::new(s, result.sample_rate_hz, crate::signal::Window::Hann));
            let view = SpectrumView {
                title: format!(
                    "Spectrum, node {} {}, {speeds}",
                    channel.node,
                    direction_name(channel.direction)
                ),
                unit: Unit::Metre,
                resolution_hz: channel.spectrum.resolution_hz,
                amplitudes: spectrum.as_ref().map(|s| s.amplitudes.as_slice()),
                peaks: &channel.spectrum.peaks,
                max_frequency_hz: default_max_frequency(&result.rotor_frequencies_hz),
                scale: options.scale,
            };
            spectrum_svg(&view)
        }
        PlotKind::Waveform => {
            let index = pick(&channels, options.channel)?;
            let channel = &result.channels[index];
            let samples = channel
                .samples
                .as_ref()
                .ok_or(PlotError::NoWaveforms { kind: "waveform" })?;
            waveform_svg(
                &format!(
                    "Waveform, node {} {}, {speeds}",
                    channel.node,
                    direction_name(channel.direction)
                ),
                samples,
                result.sample_rate_hz,
                result.record_start,
            )
        }
        PlotKind::Orbit => {
            let node = options
                .channel
                .map(|c| c.node)
                .or(options.node)
                .or_else(|| result.rub.first().map(|r| r.node))
                .or_else(|| channels.first().map(|c| c.0))
                .ok_or(PlotError::NoOrbit {
                    node: 0,
                    available: "none".to_owned(),
                })?;
            let find = |d: Direction| {
                result
                    .channels
                    .iter()
                    .find(|c| c.node == node && c.direction == d)
            };
            let (Some(x), Some(y)) = (find(Direction::X), find(Direction::Y)) else {
                return Err(PlotError::NoOrbit {
                    node,
                    available: list(channels.iter().copied()),
                });
            };
            let (Some(xs), Some(ys)) = (&x.samples, &y.samples) else {
                return Err(PlotError::NoWaveforms { kind: "orbit" });
            };
            let clearance =
                system.and_then(|s| s.rubs.iter().find(|r| r.node == node).map(|r| r.clearance));
            orbit_svg(&format!("Orbit, node {node}, {speeds}"), xs, ys, clearance)
        }
        PlotKind::Cascade | PlotKind::Tracks => Err(PlotError::WrongResult {
            kind: kind.as_str(),
            needs: "a cascade",
            from: "a simulation",
        }),
    }
}

/// Draws `kind` from a cascade's result.
pub fn plot_cascade(
    result: &CascadeResult,
    kind: PlotKind,
    options: &PlotOptions,
) -> Result<String, PlotError> {
    let channels: Vec<(u32, Direction)> = result
        .points
        .iter()
        .find(|p| !p.channels.is_empty())
        .map(|p| p.channels.iter().map(|c| (c.node, c.direction)).collect())
        .unwrap_or_default();
    let index = pick(&channels, options.channel)?;
    let (node, direction) = channels[index];
    match kind {
        PlotKind::Cascade => cascade_svg(result, node, direction, options.style, options.scale),
        PlotKind::Tracks => tracks_svg(result, node, direction),
        PlotKind::Spectrum => {
            let points = result.points.len();
            let point = options.point.unwrap_or(points / 2);
            let p = result
                .points
                .get(point)
                .ok_or(PlotError::NoSuchPoint { point, points })?;
            let Some(channel) = p
                .channels
                .iter()
                .find(|c| c.node == node && c.direction == direction)
            else {
                return Err(PlotError::FailedPoint {
                    point,
                    error: p.error.clone().unwrap_or_default(),
                });
            };
            spectrum_svg(&SpectrumView {
                title: format!(
                    "Spectrum, node {node} {}, {}",
                    direction_name(direction),
                    speeds_caption(&result.rotors, &p.speeds_rpm)
                ),
                unit: Unit::Metre,
                resolution_hz: result.frequencies.resolution_hz,
                amplitudes: Some(&channel.amplitudes),
                peaks: &channel.peaks,
                max_frequency_hz: result.frequencies.max_frequency_hz,
                scale: options.scale,
            })
        }
        PlotKind::Orbit | PlotKind::Waveform => Err(PlotError::WrongResult {
            kind: kind.as_str(),
            needs: "a simulation with waveforms",
            from: "a cascade",
        }),
    }
}

/// The labelled spectrum of a diagnosed signal, in the signal's own unit.
pub fn plot_diagnosis(
    report: &DiagnosisReport,
    spectrum: &Spectrum,
    scale: AmplitudeScale,
) -> Result<String, PlotError> {
    let verdict = match (report.verdict.rub_impact, report.verdict.marginal) {
        (true, _) => "rub-impact",
        (false, true) => "marginal",
        (false, false) => "no rub-impact",
    };
    let n1 = report.speeds.n1_hz;
    let n2 = report.speeds.n2_hz;
    spectrum_svg(&SpectrumView {
        title: format!("Spectrum, N1 {n1:.2} Hz, N2 {n2:.2} Hz: {verdict}"),
        unit: Unit::Signal,
        resolution_hz: spectrum.resolution_hz,
        amplitudes: Some(&spectrum.amplitudes),
        peaks: &report.peaks,
        max_frequency_hz: (4.5 * n1.abs().max(n2.abs()))
            .min(spectrum.frequency(spectrum.amplitudes.len() - 1)),
        scale,
    })
}

fn direction_name(direction: Direction) -> &'static str {
    match direction {
        Direction::X => "x",
        Direction::Y => "y",
    }
}

/// The speeds in the system's rotor order: `lp 2000 rpm, hp 3160 rpm`.
fn speeds_caption(rotors: &[String], speeds: &std::collections::BTreeMap<String, f64>) -> String {
    rotors
        .iter()
        .filter_map(|id| speeds.get(id).map(|rpm| format!("{id} {rpm:.0} rpm")))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Up to a little beyond 2(N1 + N2): the lines the labeller names at low order.
fn default_max_frequency(rotor_frequencies: &std::collections::BTreeMap<String, f64>) -> f64 {
    let top = rotor_frequencies
        .values()
        .fold(0.0f64, |m, f| m.max(f.abs()));
    (4.5 * top).max(10.0)
}
