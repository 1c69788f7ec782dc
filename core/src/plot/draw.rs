//! The drawing: plotters charts on an SVG string.

use plotters::coord::CoordTranslate;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{AmplitudeScale, CascadeStyle, PlotError};
use crate::signal::{LabelledPeak, LineKind};
use crate::simulation::{CascadeResult, ComponentTrack, Direction};

const SIZE: (u32, u32) = (960, 560);
const FONT: &str = "sans-serif";
/// Most points a drawn line keeps; beyond it, the extremes of each bucket.
const MAX_LINE_POINTS: usize = 4000;
/// Most peaks that get a text label on a spectrum.
const MAX_PEAK_LABELS: usize = 16;
/// Range of a log-scaled waterfall, dB.
const WATERFALL_DB: f64 = 60.0;

fn draw_error(error: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(error.to_string())
}

/// The unit amplitudes are drawn in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Displacements in m, drawn in µm.
    Metre,
    /// A measured signal in whatever unit it was recorded.
    Signal,
}

impl Unit {
    fn factor(self) -> f64 {
        match self {
            Self::Metre => 1e6,
            Self::Signal => 1.0,
        }
    }

    fn amplitude_axis(self) -> &'static str {
        match self {
            Self::Metre => "Amplitude (µm)",
            Self::Signal => "Amplitude (signal units)",
        }
    }
}

/// A spectrum to draw.
pub struct SpectrumView<'a> {
    /// The chart's title.
    pub title: String,
    /// What the amplitudes measure.
    pub unit: Unit,
    /// The spectrum's bin width, Hz.
    pub resolution_hz: f64,
    /// The amplitude spectrum from 0 Hz; without it only the peaks are drawn, as stems.
    pub amplitudes: Option<&'a [f64]>,
    /// The labelled peaks, drawn with their labels.
    pub peaks: &'a [LabelledPeak],
    /// The frequency axis's end, Hz.
    pub max_frequency_hz: f64,
    /// The amplitude axis.
    pub scale: AmplitudeScale,
}

fn kind_colour(kind: LineKind) -> RGBColor {
    match kind {
        LineKind::Fundamental => RGBColor(31, 92, 190),
        LineKind::Harmonic => RGBColor(46, 139, 87),
        LineKind::Mixed => RGBColor(204, 30, 30),
        LineKind::HalfOrder => RGBColor(140, 60, 170),
        LineKind::Bearing => RGBColor(230, 130, 0),
        LineKind::Unmatched => RGBColor(150, 150, 150),
    }
}

fn kind_name(kind: LineKind) -> &'static str {
    match kind {
        LineKind::Fundamental => "N1, N2",
        LineKind::Harmonic => "harmonic k·N",
        LineKind::Mixed => "mixed m·N1 + n·N2 (rub evidence)",
        LineKind::HalfOrder => "half order (m·N1 + n·N2)/2",
        LineKind::Bearing => "bearing VC line",
        LineKind::Unmatched => "unmatched",
    }
}

/// At most [`MAX_LINE_POINTS`] of `points` (sorted by x): each bucket's smallest and largest y.
fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_LINE_POINTS {
        return points;
    }
    let bucket = points.len().div_ceil(MAX_LINE_POINTS / 2);
    points
        .chunks(bucket)
        .flat_map(|chunk| {
            let lo = chunk.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1));
            let hi = chunk.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
            let (lo, hi) = (lo.expect("non-empty"), hi.expect("non-empty"));
            if lo.0 <= hi.0 { [lo, hi] } else { [hi, lo] }
        })
        .collect()
}

/// A tick label: plain for ordinary numbers, `1.5e-6` for small and large ones, to at most
/// three significant digits and without trailing zeros.
pub fn tick(v: f64) -> String {
    let trim = |m: &str| m.trim_end_matches('0').trim_end_matches('.').to_owned();
    let a = v.abs();
    if a == 0.0 || (1e-2..1e4).contains(&a) {
        trim(&format!("{v:.4}"))
    } else {
        let text = format!("{v:.2e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exponent}", trim(mantissa))
    }
}

/// A labelled spectrum: the amplitude line, a stem at every peak coloured by its kind, the
/// strongest labelled peaks named.
pub fn spectrum_svg(view: &SpectrumView<'_>) -> Result<String, PlotError> {
    let k = view.unit.factor();
    let f_max = view.max_frequency_hz.max(view.resolution_hz);
    let line: Vec<(f64, f64)> = view
        .amplitudes
        .map(|a| {
            a.iter()
                .enumerate()
                .map(|(i, v)| (i as f64 * view.resolution_hz, v * k))
                .take_while(|(f, _)| *f <= f_max)
                .collect()
        })
        .unwrap_or_default();
    let line = thin(line);
    let peaks: Vec<&LabelledPeak> = view
        .peaks
        .iter()
        .filter(|p| p.frequency_hz <= f_max && p.amplitude > 0.0)
        .collect();
    let top = line
        .iter()
        .map(|p| p.1)
        .chain(peaks.iter().map(|p| p.amplitude * k))
        .fold(0.0f64, f64::max);
    let top = if top > 0.0 { top } else { 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&view.title, (FONT, 22))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(80);
        let x_axis = format!(
            "Frequency (Hz); resolution {:.3} Hz, Hann window",
            view.resolution_hz
        );
        match view.scale {
            AmplitudeScale::Linear => {
                let mut chart = builder
                    .build_cartesian_2d(0.0..f_max, 0.0..top * 1.18)
                    .map_err(draw_error)?;
                spectrum_on(&mut chart, view, &line, &peaks, 0.0, &x_axis)?;
            }
            AmplitudeScale::Log => {
                let positive = line
                    .iter()
                    .map(|p| p.1)
                    .chain(peaks.iter().map(|p| p.amplitude * k))
                    .filter(|v| *v > 0.0)
                    .fold(f64::INFINITY, f64::min);
                let bottom = positive.max(top * 1e-6).min(top * 1e-2);
                let mut chart = builder
                    .build_cartesian_2d(0.0..f_max, (bottom..top * 40.0).log_scale())
                    .map_err(draw_error)?;
                let line: Vec<(f64, f64)> =
                    line.into_iter().map(|(f, a)| (f, a.max(bottom))).collect();
                spectrum_on(&mut chart, view, &line, &peaks, bottom, &x_axis)?;
            }
        }
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}

fn spectrum_on<'a, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, Y>>,
    view: &SpectrumView<'_>,
    line: &[(f64, f64)],
    peaks: &[&LabelledPeak],
    floor: f64,
    x_axis: &str,
) -> Result<(), PlotError>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let k = view.unit.factor();
    axes(chart, x_axis, view.unit.amplitude_axis())?;
    if !line.is_empty() {
        chart
            .draw_series(LineSeries::new(line.iter().copied(), BLACK.mix(0.75)))
            .map_err(draw_error)?;
    }
    let kinds = [
        LineKind::Fundamental,
        LineKind::Mixed,
        LineKind::Harmonic,
        LineKind::HalfOrder,
        LineKind::Bearing,
        LineKind::Unmatched,
    ];
    for kind in kinds {
        let colour = kind_colour(kind);
        let stems: Vec<_> = peaks.iter().filter(|p| p.kind == kind).collect();
        if stems.is_empty() {
            continue;
        }
        chart
            .draw_series(stems.iter().map(|p| {
                let f = p.frequency_hz;
                PathElement::new(
                    vec![(f, floor), (f, p.amplitude * k)],
                    colour.stroke_width(2),
                )
            }))
            .map_err(draw_error)?
            .label(kind_name(kind))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
    }
    // Name the labelled peaks. A label goes just above its peak, or a row higher
    // while it would overlap one already placed; past the last row it is left out.
    let mut named: Vec<&LabelledPeak> = peaks
        .iter()
        .copied()
        .filter(|p| p.kind != LineKind::Unmatched && !p.label.is_empty())
        .collect();
    // N1 and N2 first, then the mixed lines (the rub evidence an operator looks for), then
    // the rest; the strongest first within each.
    let rank = |kind: LineKind| match kind {
        LineKind::Fundamental => 0,
        LineKind::Mixed => 1,
        _ => 2,
    };
    named.sort_by(|a, b| {
        rank(a.kind)
            .cmp(&rank(b.kind))
            .then(b.amplitude.total_cmp(&a.amplitude))
    });
    const ROWS: i32 = 5;
    const ROW_PX: i32 = 15;
    const CHAR_PX: i32 = 7;
    // Placed label boxes in pixels: left, top, right, bottom.
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    for p in named {
        if placed.len() >= MAX_PEAK_LABELS {
            break;
        }
        let (x, y) = chart.backend_coord(&(p.frequency_hz, p.amplitude * k));
        let half = CHAR_PX * p.label.chars().count() as i32 / 2 + 2;
        let fits = |row: i32| {
            let bottom = y - 2 - ROW_PX * row;
            let the_box = (x - half, bottom - ROW_PX, x + half, bottom);
            let clear = placed
                .iter()
                .all(|b| the_box.2 < b.0 || b.2 < the_box.0 || the_box.3 < b.1 || b.3 < the_box.1);
            clear.then_some(the_box)
        };
        let Some((row, the_box)) = (0..ROWS).find_map(|row| fits(row).map(|b| (row, b))) else {
            continue;
        };
        placed.push(the_box);
        let colour = kind_colour(p.kind);
        let style = TextStyle::from((FONT, 13).into_font()).color(&colour).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Bottom,
            ),
        );
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((p.frequency_hz, p.amplitude * k))
                    + Text::new(p.label.clone(), (0, -2 - ROW_PX * row), style),
            ))
            .map_err(draw_error)?;
    }
    legend(chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

/// The first rotor's speed at each point, rpm, and N1 and N2 there, Hz.
fn sweep_axis(result: &CascadeResult) -> Vec<(f64, f64, f64)> {
    let first = result.rotors.first();
    let second = result.rotors.get(1);
    result
        .points
        .iter()
        .map(|p| {
            let get = |id: Option<&String>, map: &std::collections::BTreeMap<String, f64>| {
                id.and_then(|id| map.get(id)).copied().unwrap_or(0.0)
            };
            (
                get(first, &p.speeds_rpm),
                get(first, &p.rotor_frequencies_hz),
                get(second, &p.rotor_frequencies_hz),
            )
        })
        .collect()
}

fn speed_axis_title(result: &CascadeResult) -> String {
    match result.rotors.first() {
        Some(id) => format!("Speed of rotor {id}, N1 (rpm)"),
        None => "Speed (rpm)".to_owned(),
    }
}

/// The tracks of one channel that make good guides: labelled at a fifth of the points or more,
/// lowest order first, at most `limit`.
fn guide_tracks(
    result: &CascadeResult,
    node: u32,
    direction: Direction,
    limit: usize,
) -> Vec<&ComponentTrack> {
    let points = result.points.len().max(1);
    let mut tracks: Vec<&ComponentTrack> = result
        .components
        .iter()
        .filter(|t| t.node == node && t.direction == direction)
        .filter(|t| t.amplitudes.iter().flatten().count() * 5 >= points)
        .collect();
    tracks.sort_by_key(|t| (t.m.unsigned_abs() + t.n.unsigned_abs(), -t.m, -t.n));
    tracks.truncate(limit);
    tracks
}

fn channel_title(node: u32, direction: Direction) -> String {
    let d = match direction {
        Direction::X => "x",
        Direction::Y => "y",
    };
    format!("node {node} {d}")
}

/// A spectrum cascade of one channel, with the order lines of the common components as guides.
pub fn cascade_svg(
    result: &CascadeResult,
    node: u32,
    direction: Direction,
    style: CascadeStyle,
    scale: AmplitudeScale,
) -> Result<String, PlotError> {
    let frame = CascadeFrame::new(result, node, direction);
    let title = format!(
        "Spectrum cascade, {}{}",
        channel_title(node, direction),
        match style {
            CascadeStyle::Waterfall => "",
            CascadeStyle::Heatmap => " (dB below the largest line)",
        }
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 680)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&title, (FONT, 22))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(80);
        match style {
            CascadeStyle::Waterfall => waterfall(&mut builder, &frame, scale, result)?,
            CascadeStyle::Heatmap => heatmap(&mut builder, &frame, result)?,
        }
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}

/// What both styles of cascade draw from: the speed axis (rpm, N1, N2 per point), the
/// frequency grid, each point's spectrum of the channel, the largest line, the speed range and
/// spacing, and the order lines to guide the eye.
struct CascadeFrame<'r> {
    axis: Vec<(f64, f64, f64)>,
    grid: crate::simulation::FrequencyGrid,
    f_max: f64,
    spectra: Vec<Option<&'r Vec<f64>>>,
    largest: f64,
    lo: f64,
    hi: f64,
    spacing: f64,
    guides: Vec<&'r ComponentTrack>,
}

impl<'r> CascadeFrame<'r> {
    fn new(result: &'r CascadeResult, node: u32, direction: Direction) -> Self {
        let axis = sweep_axis(result);
        let grid = result.frequencies;
        let spectra: Vec<Option<&Vec<f64>>> = result
            .points
            .iter()
            .map(|p| {
                p.channels
                    .iter()
                    .find(|c| c.node == node && c.direction == direction)
                    .map(|c| &c.amplitudes)
            })
            .collect();
        let largest = spectra
            .iter()
            .flatten()
            .flat_map(|a| a.iter().skip(1))
            .fold(0.0f64, |m, v| m.max(*v));
        let (lo, hi) = axis
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 50.0, lo + 50.0)
        };
        Self {
            spacing: (hi - lo) / (axis.len().max(2) - 1) as f64,
            guides: guide_tracks(result, node, direction, 10),
            f_max: grid.max_frequency_hz.max(grid.resolution_hz),
            largest: if largest > 0.0 { largest } else { 1.0 },
            axis,
            grid,
            spectra,
            lo,
            hi,
        }
    }
}

/// A waterfall: each spectrum stands on its speed.
fn waterfall(
    builder: &mut ChartBuilder<'_, '_, SVGBackend<'_>>,
    frame: &CascadeFrame<'_>,
    scale: AmplitudeScale,
    result: &CascadeResult,
) -> Result<(), PlotError> {
    // Each spectrum stands on its speed; the largest line rises three spacings, and
    // on the log scale 60 dB below it is the baseline.
    let rise = 3.0 * frame.spacing;
    let height = |a: f64| match scale {
        AmplitudeScale::Linear => a / frame.largest,
        AmplitudeScale::Log => {
            ((20.0 * (a / frame.largest).max(1e-12).log10() + WATERFALL_DB) / WATERFALL_DB).max(0.0)
        }
    };
    let heights = match scale {
        AmplitudeScale::Linear => format!(
            "line heights: the frame.largest, {:.2} µm, rises {rise:.0} rpm",
            frame.largest * 1e6
        ),
        AmplitudeScale::Log => format!(
            "line heights in dB: the frame.largest, {:.2} µm, rises {rise:.0} rpm, {WATERFALL_DB:.0} dB below it 0",
            frame.largest * 1e6
        ),
    };
    let mut chart = builder
        .build_cartesian_2d(
            0.0..frame.f_max,
            frame.lo - frame.spacing..frame.hi + rise + frame.spacing,
        )
        .map_err(draw_error)?;
    axes(
        &mut chart,
        format!("Frequency (Hz); {heights}"),
        speed_axis_title(result),
    )?;
    for guide in frame.guides.iter() {
        let path: Vec<(f64, f64)> = frame
            .axis
            .iter()
            .map(|&(rpm, n1, n2)| (f64::from(guide.m) * n1 + f64::from(guide.n) * n2, rpm))
            .filter(|(f, _)| (0.0..=frame.f_max).contains(f))
            .collect();
        draw_guide(&mut chart, &path, &guide.label)?;
    }
    let count = frame.spectra.len().max(1);
    for (k, (spectrum, &(rpm, _, _))) in frame
        .spectra
        .iter()
        .zip(frame.axis.iter())
        .enumerate()
        .rev()
    {
        let Some(amplitudes) = spectrum else { continue };
        let colour = ViridisRGB.get_color_normalized(k as f32, 0.0, count as f32);
        let line: Vec<(f64, f64)> = amplitudes
            .iter()
            .enumerate()
            .map(|(i, a)| (i as f64 * frame.grid.resolution_hz, rpm + rise * height(*a)))
            .collect();
        chart
            .draw_series(LineSeries::new(line, colour.stroke_width(1)))
            .map_err(draw_error)?;
    }
    Ok(())
}

/// A heatmap: speed across, frequency up, dB below the largest line as colour.
fn heatmap(
    builder: &mut ChartBuilder<'_, '_, SVGBackend<'_>>,
    frame: &CascadeFrame<'_>,
    result: &CascadeResult,
) -> Result<(), PlotError> {
    let mut chart = builder
        .build_cartesian_2d(
            frame.lo - frame.spacing / 2.0..frame.hi + frame.spacing / 2.0,
            0.0..frame.f_max,
        )
        .map_err(draw_error)?;
    axes(&mut chart, speed_axis_title(result), "Frequency (Hz)")?;
    const FLOOR_DB: f64 = -60.0;
    for (spectrum, &(rpm, _, _)) in frame.spectra.iter().zip(frame.axis.iter()) {
        let Some(amplitudes) = spectrum else { continue };
        chart
            .draw_series(amplitudes.iter().enumerate().map(|(i, a)| {
                let db = (20.0 * (a / frame.largest).max(1e-12).log10()).max(FLOOR_DB);
                let colour =
                    ViridisRGB.get_color_normalized((db - FLOOR_DB) as f32, 0.0, -FLOOR_DB as f32);
                let f = i as f64 * frame.grid.resolution_hz;
                Rectangle::new(
                    [
                        (
                            rpm - frame.spacing / 2.0,
                            f - frame.grid.resolution_hz / 2.0,
                        ),
                        (
                            rpm + frame.spacing / 2.0,
                            f + frame.grid.resolution_hz / 2.0,
                        ),
                    ],
                    colour.filled(),
                )
            }))
            .map_err(draw_error)?;
    }
    for guide in frame.guides.iter() {
        let path: Vec<(f64, f64)> = frame
            .axis
            .iter()
            .map(|&(rpm, n1, n2)| (rpm, f64::from(guide.m) * n1 + f64::from(guide.n) * n2))
            .filter(|(_, f)| (0.0..=frame.f_max).contains(f))
            .collect();
        if let Some(&end) = path.last() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    path.clone(),
                    WHITE.mix(0.6).stroke_width(1),
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    guide.label.clone(),
                    end,
                    TextStyle::from((FONT, 12).into_font()).color(&WHITE).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Right,
                            plotters::style::text_anchor::VPos::Bottom,
                        ),
                    ),
                )))
                .map_err(draw_error)?;
        }
    }
    Ok(())
}

/// Axis titles, tick labels as [`tick`] writes them, and the major grid only.
fn axes<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    x_title: impl Into<String>,
    y_title: impl Into<String>,
) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .x_desc(x_title)
        .y_desc(y_title)
        .axis_desc_style((FONT, 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(draw_error)
}

/// The series' legend, at `position`.
fn legend<'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, CT>,
    position: SeriesLabelPosition,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 13))
        .draw()
        .map_err(draw_error)
}

fn draw_guide<'a>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    path: &[(f64, f64)],
    label: &str,
) -> Result<(), PlotError> {
    let Some(&end) = path.last() else {
        return Ok(());
    };
    let grey = RGBColor(120, 120, 120);
    chart
        .draw_series(std::iter::once(PathElement::new(
            path.to_vec(),
            grey.mix(0.6).stroke_width(1),
        )))
        .map_err(draw_error)?;
    let style = TextStyle::from((FONT, 12).into_font()).color(&grey).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Bottom,
        ),
    );
    chart
        .draw_series(std::iter::once(Text::new(label.to_owned(), end, style)))
        .map_err(draw_error)?;
    Ok(())
}

/// N1, N2 and the strongest mixed lines of one channel against speed, log amplitude.
pub fn tracks_svg(
    result: &CascadeResult,
    node: u32,
    direction: Direction,
) -> Result<String, PlotError> {
    let axis = sweep_axis(result);
    let peak = |t: &ComponentTrack| t.amplitudes.iter().flatten().fold(0.0f64, |m, a| m.max(*a));
    let channel: Vec<&ComponentTrack> = result
        .components
        .iter()
        .filter(|t| t.node == node && t.direction == direction)
        .collect();
    let mut shown: Vec<&ComponentTrack> = channel
        .iter()
        .copied()
        .filter(|t| (t.m == 0) != (t.n == 0) && t.m.abs() + t.n.abs() == 1)
        .collect();
    let mut mixed: Vec<&ComponentTrack> = channel
        .iter()
        .copied()
        .filter(|t| t.m != 0 && t.n != 0)
        .collect();
    mixed.sort_by(|a, b| peak(b).total_cmp(&peak(a)));
    shown.extend(mixed.into_iter().take(8));
    let values = shown
        .iter()
        .flat_map(|t| t.amplitudes.iter().flatten())
        .map(|a| a * 1e6);
    let (bottom, top) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (bottom, top) = if top > 0.0 {
        (bottom.max(top * 1e-5) * 0.7, top * 1.6)
    } else {
        (1e-3, 1.0)
    };
    let (lo, hi) = axis
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 50.0, lo + 50.0)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Tracked lines against speed, {}",
                    channel_title(node, direction)
                ),
                (FONT, 22),
            )
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(lo..hi + (hi - lo) * 0.22, (bottom..top).log_scale())
            .map_err(draw_error)?;
        axes(
            &mut chart,
            speed_axis_title(result),
            "Amplitude of the labelled peak (µm)",
        )?;
        for (i, track) in shown.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            // Segments between gaps (speeds where the line was not found).
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for (a, &(rpm, _, _)) in track.amplitudes.iter().zip(&axis) {
                match a {
                    Some(a) => segments.last_mut().expect("one").push((rpm, a * 1e6)),
                    None if !segments.last().expect("one").is_empty() => segments.push(Vec::new()),
                    None => {}
                }
            }
            let width = if track.m == 0 || track.n == 0 { 3 } else { 2 };
            let mut first = true;
            for segment in segments.into_iter().filter(|s| !s.is_empty()) {
                let series = chart
                    .draw_series(LineSeries::new(segment.clone(), colour.stroke_width(width)))
                    .map_err(draw_error)?;
                if first {
                    series.label(track.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
                    });
                    first = false;
                }
                chart
                    .draw_series(
                        segment
                            .into_iter()
                            .map(|p| Circle::new(p, 2, colour.filled())),
                    )
                    .map_err(draw_error)?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}

/// An orbit, y against x in µm on equal axes, with the rub clearance circle if there is one.
pub fn orbit_svg(
    title: &str,
    x: &[f64],
    y: &[f64],
    clearance: Option<f64>,
) -> Result<String, PlotError> {
    let stride = x.len().div_ceil(MAX_LINE_POINTS).max(1);
    let path: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .step_by(stride)
        .map(|(a, b)| (a * 1e6, b * 1e6))
        .collect();
    let reach = path
        .iter()
        .map(|(a, b)| a.abs().max(b.abs()))
        .chain(clearance.map(|c| c * 1e6))
        .fold(0.0f64, f64::max);
    let reach = if reach > 0.0 { reach * 1.12 } else { 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 20))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(-reach..reach, -reach..reach)
            .map_err(draw_error)?;
        axes(&mut chart, "x, horizontal (µm)", "y, vertical (µm)")?;
        chart
            .draw_series(LineSeries::new(path, RGBColor(31, 92, 190).stroke_width(1)))
            .map_err(draw_error)?
            .label("orbit")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    RGBColor(31, 92, 190).stroke_width(3),
                )
            });
        if let Some(c) = clearance {
            let r = c * 1e6;
            let circle: Vec<(f64, f64)> = (0..=360)
                .map(|d| {
                    let a = f64::from(d).to_radians();
                    (r * a.cos(), r * a.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(
                    circle,
                    RGBColor(204, 30, 30).stroke_width(2),
                ))
                .map_err(draw_error)?
                .label(format!("rub clearance δ = {r:.0} µm"))
                .legend(|(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 18, y)],
                        RGBColor(204, 30, 30).stroke_width(3),
                    )
                });
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}

/// A waveform: displacement (µm) against time (s).
pub fn waveform_svg(
    title: &str,
    samples: &[f64],
    sample_rate_hz: f64,
    start: f64,
) -> Result<String, PlotError> {
    let line = thin(
        samples
            .iter()
            .enumerate()
            .map(|(i, v)| (start + i as f64 / sample_rate_hz, v * 1e6))
            .collect(),
    );
    let (lo, hi) = line
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let (lo, hi) = if hi > lo {
        let pad = 0.08 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let end = start + samples.len().max(2) as f64 / sample_rate_hz;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 22))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(start..end, lo..hi)
            .map_err(draw_error)?;
        axes(&mut chart, "Time (s)", "Displacement (µm)")?;
        chart
            .draw_series(LineSeries::new(line, RGBColor(31, 92, 190).stroke_width(1)))
            .map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}

/// A receiver operating characteristic: (false-alarm rate, detection rate) pairs from 0 to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct RocCurve {
    /// Its name in the legend.
    pub name: String,
    /// (false-alarm rate, detection rate), each 0 to 1.
    pub points: Vec<(f64, f64)>,
}

/// ROC curves on one chart, with the chance diagonal.
pub fn roc_svg(curves: &[RocCurve]) -> Result<String, PlotError> {
    let colours = [
        RGBColor(31, 92, 190),
        RGBColor(200, 70, 40),
        RGBColor(40, 150, 70),
        RGBColor(130, 60, 170),
        RGBColor(210, 150, 20),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (640, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Model-based verdict: ROC on the validation fleet",
                (FONT, 20),
            )
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..1.02)
            .map_err(draw_error)?;
        axes(&mut chart, "False-alarm rate", "Detection rate")?;
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.3)))
            .map_err(draw_error)?;
        for (curve, colour) in curves.iter().zip(colours.iter().cycle()) {
            let colour = *colour;
            chart
                .draw_series(LineSeries::new(
                    curve.points.clone(),
                    colour.stroke_width(2),
                ))
                .map_err(draw_error)?
                .label(curve.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(draw_error)?;
    }
    Ok(svg)
}
