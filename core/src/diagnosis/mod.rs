//! Rub-impact diagnosis: from a signal (or its spectrum) to shaft speeds, labelled peaks and a
//! verdict, optionally against a baseline at the same speeds.

#![warn(missing_docs)]

pub mod runup;
mod verdict;

pub use verdict::{
    BASELINE_THRESHOLD, Basis, CalibratedParameter, Calibration, EVIDENCE_LINES, Evidence,
    Interval, MARGINAL_FACTOR, PopulationSummary, RUB_INDEX_THRESHOLD, Reading, RubEstimate,
    RubLocation, Verdict, Z_HEALTHY, Z_RUB, standard_score, verdict,
};

use serde::{Deserialize, Serialize};

use crate::signal::{
    BearingGeometry, LabelledPeak, PeakOptions, ShaftSpeeds, Spectrum, Window, estimate_speeds,
    explained_energy, find_peaks, label_peaks, noise_floor, refine_speeds,
};

/// Where the shaft speeds come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedSource {
    /// Known exactly (a simulation): used as they are.
    Exact {
        /// The LP shaft's speed N1, Hz.
        n1_hz: f64,
        /// The HP shaft's speed N2, Hz.
        n2_hz: f64,
    },
    /// Nominal (a rig's set points): refined within `window`, a fraction of each speed.
    Nominal {
        /// The LP shaft's nominal speed N1, Hz.
        n1_hz: f64,
        /// The HP shaft's nominal speed N2, Hz.
        n2_hz: f64,
        /// Half-width of the search around each speed, as a fraction of it (0.02 is ±2%).
        window: f64,
    },
    /// Unknown: estimated from the spectrum.
    Estimate,
}

impl SpeedSource {
    /// Nominal speeds from rpm when both are given, estimation when neither is.
    pub fn from_nominal_rpm(
        n1_rpm: Option<f64>,
        n2_rpm: Option<f64>,
        window: f64,
    ) -> Result<Self, DiagnosisError> {
        match (n1_rpm, n2_rpm) {
            (Some(n1), Some(n2)) => Ok(Self::Nominal {
                n1_hz: n1 / 60.0,
                n2_hz: n2 / 60.0,
                window,
            }),
            (None, None) => Ok(Self::Estimate),
            (Some(_), None) => Err(DiagnosisError::LoneSpeed {
                field: "n2_rpm",
                with: "n1_rpm",
            }),
            (None, Some(_)) => Err(DiagnosisError::LoneSpeed {
                field: "n1_rpm",
                with: "n2_rpm",
            }),
        }
    }
}

/// Default refinement window for nominal speeds: ±2% of each.
pub const DEFAULT_SPEED_WINDOW: f64 = 0.02;
/// Default highest |m| and |n| of a combination line.
pub const DEFAULT_MAX_ORDER: u32 = 4;

/// How a diagnosis is made.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisOptions {
    /// Where the shaft speeds come from.
    pub speeds: SpeedSource,
    /// Highest |m| and |n| of a combination line (default 4).
    pub max_order: u32,
    /// Ball bearings whose VC lines are labelled, when their geometry is known.
    pub bearings: Vec<BearingGeometry>,
    /// How peaks are picked from the spectrum.
    pub peaks: PeakOptions,
}

impl DiagnosisOptions {
    /// The options of a diagnosis from what a user gives, checked: nominal speeds (both or
    /// neither, rpm, positive), the refinement window (0 to 0.5 of each speed), the highest
    /// order (1 to [`MAX_ORDER_LIMIT`]) and the bearings whose VC lines are labelled. The
    /// command line and the service both build their options here.
    pub fn checked(
        n1_rpm: Option<f64>,
        n2_rpm: Option<f64>,
        speed_window: f64,
        max_order: u32,
        bearings: Vec<BearingGeometry>,
    ) -> Result<Self, DiagnosisError> {
        if !(speed_window.is_finite() && (0.0..=MAX_SPEED_WINDOW).contains(&speed_window)) {
            return Err(DiagnosisError::BadSpeedWindow {
                value: speed_window,
                max: MAX_SPEED_WINDOW,
            });
        }
        if !(1..=MAX_ORDER_LIMIT).contains(&max_order) {
            return Err(DiagnosisError::BadMaxOrder {
                value: max_order,
                max: MAX_ORDER_LIMIT,
            });
        }
        for (field, rpm) in [("n1_rpm", n1_rpm), ("n2_rpm", n2_rpm)] {
            if let Some(value) = rpm
                && !(value.is_finite() && value > 0.0)
            {
                return Err(DiagnosisError::NotPositiveSpeed { field, value });
            }
        }
        Ok(Self {
            speeds: SpeedSource::from_nominal_rpm(n1_rpm, n2_rpm, speed_window)?,
            max_order,
            bearings,
            ..Self::default()
        })
    }
}

/// Largest refinement window of a nominal speed, as a fraction of it.
pub const MAX_SPEED_WINDOW: f64 = 0.5;

impl Default for DiagnosisOptions {
    fn default() -> Self {
        Self {
            speeds: SpeedSource::Estimate,
            max_order: DEFAULT_MAX_ORDER,
            bearings: Vec::new(),
            peaks: PeakOptions::default(),
        }
    }
}

/// How the speeds of a report were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SpeedOrigin {
    /// Given exactly.
    Given,
    /// Given as nominal and refined on the spectrum.
    Refined,
    /// Estimated from the spectrum alone.
    Estimated,
}

/// The speeds a diagnosis used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SpeedReport {
    /// LP speed N1, Hz.
    pub n1_hz: f64,
    /// HP speed N2, Hz.
    pub n2_hz: f64,
    /// Whether they were estimated from the spectrum (true) or given (false).
    pub estimated: bool,
    /// How the speeds were found.
    pub origin: SpeedOrigin,
    /// Uncertainty of N1 and N2, Hz.
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 2))]
    pub uncertainty_hz: [f64; 2],
    /// Fraction of the peaks' energy on the combination grid of these speeds, 0 to 1.
    pub explained_energy: f64,
    /// For estimated speeds: 1 − runner-up score / winner score; 1 otherwise.
    pub margin: f64,
    /// Where the speeds came from: `tach` (pulse trains), `given` (nominal or exact), or
    /// `estimated` (the spectrum alone).
    #[serde(default)]
    pub source: crate::signal::tach::SpeedSource,
}

/// A diagnosis: the speeds, the labelled spectrum and the verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DiagnosisReport {
    /// The shaft speeds the labels use, and how they were found.
    pub speeds: SpeedReport,
    /// Frequency resolution of the spectrum, Hz.
    pub resolution_hz: f64,
    /// Labelled peaks, by frequency.
    pub peaks: Vec<LabelledPeak>,
    /// Fraction of the signal's variance carried by the peaks, 0 to 1. Near 1 the response is
    /// a sum of lines (periodic or quasi-periodic); well below, much of it is broadband (noise,
    /// or a non-periodic, possibly chaotic, response whose line amplitudes are not exact).
    pub line_power_fraction: f64,
    /// Whether the lines carry at least 90% of the variance (`LINE_SPECTRUM_FRACTION`).
    pub line_spectrum: bool,
    /// The rub-impact verdict and its evidence. With several sensors of one record judged
    /// against the machine's model, the verdict of them all together.
    pub verdict: Verdict,
    /// Model basis with several sensors: each sensor's own verdict, in the request's order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channel_verdicts: Vec<ChannelVerdict>,
    /// A run-up (speeds that vary by more than the speed window, or asked for): the verdict
    /// per window of speed. Then the fields above are those of the whole record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runup: Option<runup::RunupReport>,
    /// What makes the report doubtful although it could be made: measured speeds (given or
    /// estimated) that explain almost none of the peaks' energy, or given ones that look
    /// swapped. Always present; empty when there is nothing to warn of. A client should not
    /// act on a verdict that carries a warning without checking the inputs it names. (Speeds
    /// whose lines lie above the spectrum's top are refused, not warned of.)
    #[serde(default)]
    pub warnings: Vec<ReportWarning>,
}

/// A doubt about a report's inputs: its code, the request field, and what was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ReportWarning {
    /// What kind of doubt it is.
    pub code: WarningCode,
    /// The request field the warning is about (`n1_rpm`).
    pub field: String,
    /// What was found, with its numbers, and what to check.
    pub message: String,
}

/// What a warning is about. Stable: a client may match on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum WarningCode {
    /// The speeds' combination grid carries less than [`MIN_EXPLAINED_ENERGY`] of the peaks'
    /// energy: the speeds are likely wrong (a unit, a factor of ten, another operating point),
    /// and the labels and the verdict with them.
    SpeedsExplainLittle,
    /// Given N1 (LP) above N2 (HP): in a dual-rotor engine the HP rotor turns faster, and N1
    /// is the LP rotor's speed (the system's first rotor). Swapped speeds swap every label.
    SpeedsSwapped,
}

/// Below this share of the peaks' energy on their combination grid, speeds get a
/// [`WarningCode::SpeedsExplainLittle`] warning. Right speeds explain 0.95 to 1 of a rig
/// record's energy; ten times or a tenth of them, under 0.04.
pub const MIN_EXPLAINED_ENERGY: f64 = 0.25;

/// The warnings of measured speeds (nominal or estimated; exact ones are a simulation's own).
fn speed_warnings(
    source: &SpeedSource,
    speeds: &ShaftSpeeds,
    explained: f64,
) -> Vec<ReportWarning> {
    let mut warnings = Vec::new();
    if matches!(source, SpeedSource::Exact { .. }) {
        return warnings;
    }
    if explained < MIN_EXPLAINED_ENERGY {
        let given = match source {
            SpeedSource::Estimate => "estimated",
            _ => "given",
        };
        warnings.push(ReportWarning {
            code: WarningCode::SpeedsExplainLittle,
            field: "n1_rpm".to_owned(),
            message: format!(
                "the {given} speeds N1 = {:.1} rpm and N2 = {:.1} rpm explain {:.1}% of the peaks' energy (under {:.0}%): they are likely not the record's; check n1_rpm and n2_rpm (their unit is rpm) before trusting the labels and the verdict",
                speeds.n1_hz * 60.0,
                speeds.n2_hz * 60.0,
                100.0 * explained,
                100.0 * MIN_EXPLAINED_ENERGY
            ),
        });
    }
    if matches!(source, SpeedSource::Nominal { .. }) && speeds.n1_hz.abs() > speeds.n2_hz.abs() {
        warnings.push(ReportWarning {
            code: WarningCode::SpeedsSwapped,
            field: "n1_rpm".to_owned(),
            message: format!(
                "N1 = {:.1} rpm is above N2 = {:.1} rpm: N1 is the LP rotor's speed, and the LP rotor is the slower; if the speeds are swapped, every label is",
                speeds.n1_hz * 60.0,
                speeds.n2_hz * 60.0
            ),
        });
    }
    warnings
}

/// One sensor's verdict, beside the verdict of every sensor together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelVerdict {
    /// The sensor as node and direction (`7x`).
    pub channel: String,
    /// The verdict on that sensor's spectrum alone.
    pub verdict: Verdict,
}

/// Share of the variance the peaks must carry for a spectrum to count as a line spectrum.
pub const LINE_SPECTRUM_FRACTION: f64 = 0.9;

/// Why no diagnosis could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DiagnosisError {
    /// Too few peaks above the noise floor to estimate the shaft speeds.
    #[error(
        "the spectrum has {peaks} peak(s) above its noise floor, too few to estimate two shaft speeds; give n1_rpm and n2_rpm"
    )]
    TooFewPeaks {
        /// Peaks found above the noise floor.
        peaks: usize,
    },
    /// A speed that is not finite, or zero.
    #[error("{field}: must be a finite, nonzero speed, got {value}")]
    BadSpeed {
        /// The request field (`n1_rpm`).
        field: &'static str,
        /// The speed given, in the field's unit.
        value: f64,
    },
    /// A nominal speed that is not positive and finite (a measured spectrum has no sign).
    #[error(
        "{field}: must be a positive, finite speed, got {value} (a measured spectrum cannot tell the direction of rotation: give the speed's magnitude)"
    )]
    NotPositiveSpeed {
        /// The request field (`n1_rpm`).
        field: &'static str,
        /// The speed given, rpm.
        value: f64,
    },
    /// A refinement window outside 0 to its maximum.
    #[error("speed_window: must be between 0 and {max}, got {value}")]
    BadSpeedWindow {
        /// The window given, a fraction of each speed.
        value: f64,
        /// The largest window allowed, a fraction of each speed.
        max: f64,
    },
    /// A highest combination order outside 1 to its maximum.
    #[error("max_order: must be between 1 and {max}, got {value}")]
    BadMaxOrder {
        /// The order given.
        value: u32,
        /// The highest order allowed.
        max: u32,
    },
    /// One shaft's speed given without the other's.
    #[error("{field}: give it with {with}, or give neither")]
    LoneSpeed {
        /// The request field given (`n1_rpm`).
        field: &'static str,
        /// The request field missing (`n2_rpm`).
        with: &'static str,
    },
    /// A speed whose line lies above the record's Nyquist frequency.
    #[error(
        "{field}: its line at {hz:.3} Hz (with the refinement window, up to {reach_hz:.3} Hz) lies above the record's Nyquist frequency {nyquist_hz:.3} Hz; sample faster, or check the speed's unit (rpm)"
    )]
    AboveNyquist {
        /// The request field (`n1_rpm`).
        field: &'static str,
        /// The speed's line, Hz.
        hz: f64,
        /// The top of its refinement window, Hz.
        reach_hz: f64,
        /// The record's Nyquist frequency, Hz.
        nyquist_hz: f64,
    },
    /// The two shaft speeds are too close for their combination lines to be told apart.
    #[error(
        "n2_rpm: N1 = {n1_hz:.3} Hz and N2 = {n2_hz:.3} Hz are too close to tell apart (within {gap_hz:.3} Hz: the refinement windows and the resolution): every combination m·N1 + n·N2 would have several labels"
    )]
    SpeedsTooClose {
        /// The LP shaft's speed N1, Hz.
        n1_hz: f64,
        /// The HP shaft's speed N2, Hz.
        n2_hz: f64,
        /// The least separation needed (refinement windows and resolution), Hz.
        gap_hz: f64,
    },
}

impl DiagnosisError {
    /// The request field the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::TooFewPeaks { .. } => "n1_rpm",
            Self::BadSpeed { field, .. }
            | Self::NotPositiveSpeed { field, .. }
            | Self::LoneSpeed { field, .. } => field,
            Self::BadMaxOrder { .. } => "max_order",
            Self::BadSpeedWindow { .. } => "speed_window",
            Self::AboveNyquist { field, .. } => field,
            Self::SpeedsTooClose { .. } => "n2_rpm",
        }
    }
}

/// Highest `max_order` allowed: beyond it the combination grid covers every frequency.
pub const MAX_ORDER_LIMIT: u32 = 10;

fn check_speed(field: &'static str, value: f64) -> Result<(), DiagnosisError> {
    if value.is_finite() && value != 0.0 {
        Ok(())
    } else {
        Err(DiagnosisError::BadSpeed { field, value })
    }
}

/// Checks that given speeds can be told apart and seen: each line, with its refinement
/// `window` (a fraction), below the spectrum's top frequency, and N1 and N2 apart by more than
/// their windows and the resolution.
pub fn check_speed_pair(
    n1_hz: f64,
    n2_hz: f64,
    window: f64,
    spectrum: &Spectrum,
) -> Result<(), DiagnosisError> {
    let nyquist_hz = spectrum.resolution_hz * (spectrum.amplitudes.len() - 1) as f64;
    for (field, hz) in [("n1_rpm", n1_hz.abs()), ("n2_rpm", n2_hz.abs())] {
        let reach_hz = hz * (1.0 + window);
        if reach_hz >= nyquist_hz {
            return Err(DiagnosisError::AboveNyquist {
                field,
                hz,
                reach_hz,
                nyquist_hz,
            });
        }
    }
    let gap_hz = window * (n1_hz.abs() + n2_hz.abs()) + spectrum.resolution_hz;
    if (n2_hz.abs() - n1_hz.abs()).abs() <= gap_hz {
        return Err(DiagnosisError::SpeedsTooClose {
            n1_hz,
            n2_hz,
            gap_hz,
        });
    }
    Ok(())
}

/// Diagnoses a signal sampled at `sample_rate_hz`, against a baseline signal if given.
pub fn diagnose(
    samples: &[f64],
    sample_rate_hz: f64,
    baseline: Option<(&[f64], f64)>,
    options: &DiagnosisOptions,
) -> Result<DiagnosisReport, DiagnosisError> {
    diagnose_keeping_spectrum(samples, sample_rate_hz, baseline, options).map(|(report, _)| report)
}

/// [`diagnose`], and the signal's spectrum (to draw it).
pub fn diagnose_keeping_spectrum(
    samples: &[f64],
    sample_rate_hz: f64,
    baseline: Option<(&[f64], f64)>,
    options: &DiagnosisOptions,
) -> Result<(DiagnosisReport, Spectrum), DiagnosisError> {
    let spectrum = Spectrum::new(samples, sample_rate_hz, Window::Hann);
    let baseline = baseline.map(|(s, rate)| Spectrum::new(s, rate, Window::Hann));
    let report = diagnose_spectrum(&spectrum, baseline.as_ref(), options)?;
    Ok((report, spectrum))
}

/// Diagnoses a spectrum, against a baseline spectrum at the same speeds if given.
pub fn diagnose_spectrum(
    spectrum: &Spectrum,
    baseline: Option<&Spectrum>,
    options: &DiagnosisOptions,
) -> Result<DiagnosisReport, DiagnosisError> {
    if !(1..=MAX_ORDER_LIMIT).contains(&options.max_order) {
        return Err(DiagnosisError::BadMaxOrder {
            value: options.max_order,
            max: MAX_ORDER_LIMIT,
        });
    }
    let resolution = spectrum.resolution_hz;
    let peaks = find_peaks(spectrum, &options.peaks);
    let order = options.max_order;
    let (speeds, origin, explained_energy, margin) = match options.speeds {
        SpeedSource::Exact { n1_hz, n2_hz } => {
            check_speed("n1_rpm", n1_hz)?;
            check_speed("n2_rpm", n2_hz)?;
            check_speed_pair(n1_hz, n2_hz, 0.0, spectrum)?;
            let speeds = ShaftSpeeds {
                n1_hz,
                n2_hz,
                uncertainty_hz: [0.0; 2],
            };
            let explained = explained_energy(&peaks, &speeds, resolution, order);
            (speeds, SpeedOrigin::Given, explained, 1.0)
        }
        SpeedSource::Nominal {
            n1_hz,
            n2_hz,
            window,
        } => {
            check_speed("n1_rpm", n1_hz)?;
            check_speed("n2_rpm", n2_hz)?;
            check_speed_pair(n1_hz, n2_hz, window, spectrum)?;
            let e = refine_speeds(&peaks, [n1_hz, n2_hz], window, resolution, order);
            (e.speeds, SpeedOrigin::Refined, e.explained_energy, e.margin)
        }
        SpeedSource::Estimate => {
            let e = estimate_speeds(&peaks, resolution, order)
                .ok_or(DiagnosisError::TooFewPeaks { peaks: peaks.len() })?;
            (
                e.speeds,
                SpeedOrigin::Estimated,
                e.explained_energy,
                e.margin,
            )
        }
    };
    let bearing_lines: Vec<_> = options
        .bearings
        .iter()
        .map(|b| b.line(speeds.n1_hz, speeds.n2_hz))
        .collect();
    let labelled = label_peaks(&peaks, &speeds, resolution, &bearing_lines, order);
    let line_power: f64 = peaks.iter().map(|p| 0.5 * p.amplitude * p.amplitude).sum();
    let line_power_fraction = (line_power / spectrum.power().max(f64::MIN_POSITIVE)).min(1.0);
    let baseline = baseline.map(|b| {
        let lines = find_peaks(b, &options.peaks);
        let floor = noise_floor(b) * options.peaks.floor_factor;
        (
            label_peaks(&lines, &speeds, b.resolution_hz, &bearing_lines, order),
            floor,
        )
    });
    let verdict = verdict(
        &labelled,
        baseline
            .as_ref()
            .map(|(lines, floor)| (lines.as_slice(), *floor)),
    );
    Ok(DiagnosisReport {
        speeds: SpeedReport {
            n1_hz: speeds.n1_hz,
            n2_hz: speeds.n2_hz,
            estimated: origin == SpeedOrigin::Estimated,
            origin,
            uncertainty_hz: speeds.uncertainty_hz,
            explained_energy,
            margin,
            source: match origin {
                SpeedOrigin::Estimated => crate::signal::tach::SpeedSource::Estimated,
                SpeedOrigin::Given | SpeedOrigin::Refined => {
                    crate::signal::tach::SpeedSource::Given
                }
            },
        },
        resolution_hz: resolution,
        peaks: labelled,
        line_power_fraction,
        line_spectrum: line_power_fraction >= LINE_SPECTRUM_FRACTION,
        verdict,
        channel_verdicts: Vec::new(),
        runup: None,
        warnings: speed_warnings(&options.speeds, &speeds, explained_energy),
    })
}
