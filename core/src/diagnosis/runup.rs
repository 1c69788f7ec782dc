//! Run-ups and coast-downs: the measured cascade.
//!
//! **Windows.** The record is cut into windows of `window_s` (default 2 s), end to end; a
//! last window shorter than that is dropped.
//!
//! **Speeds.** From tach channels ([`crate::signal::tach`]), or tracked from the spectrum
//! ([`track_speeds`]): in half-overlapping windows the speeds are estimated as for one
//! stationary record, pairs whose ratio N2/N1 strays more than 3% from the median are dropped
//! (another pair of the lattice won), and N1 and N2 are each fitted by a polynomial of time
//! (degree up to 3, least squares, points more than 2% off refitted without; when it misses two
//! points by more than 1%, the line through their running medians instead),
//! integrated to each shaft's angle.
//!
//! **Order tracking.** Each window is resampled at constant LP shaft angle (cubic
//! interpolation at the times the LP profile turns through equal angles), as many samples per
//! revolution as the window's mean speed gives at the record's rate: the resampled window is
//! the record the machine would have given at its mean speeds, and its lines are sharp however
//! the speed ramps inside it.
//!
//! **Per window.** The resampled window is diagnosed as a stationary record
//! ([`super::diagnose_spectrum`]) at the window's mean speeds: the tach's; or, tracked, each
//! shaft's own line in the order-tracked spectrum (the strongest within
//! [`TRACKED_SPEED_WINDOW`] of the fit), which corrects the fit's error in the mean. Not the
//! least-squares refit of every labelled line, which a weak LP line leaves to the high orders'
//! leverage (0.4% off in the simulated run-up). The verdict is the
//! signal-only rub index ([`super::verdict`], basis `absolute`): a model verdict per window
//! would simulate a population at every window's speeds. `probability` is that verdict's,
//! null on the absolute basis.
//!
//! **The band.** `rub_speed_range_rpm` spans the N1 of the windows that read rub, from the
//! lowest speed at their edges to the highest (a window covers the speeds it sweeps, not only
//! its mean); null when none does.

use serde::{Deserialize, Serialize};

use super::{DiagnosisError, DiagnosisOptions, DiagnosisReport, Reading, SpeedSource};
use crate::signal::tach::{SpeedProfile, SpeedSource as Source};
use crate::signal::{Spectrum, Window, estimate_speeds, find_peaks};

/// Default window of a run-up, s.
/// 2 s, the record the rub index's threshold was calibrated on (0.5 Hz bins): at 1 s and
/// 0.5 s the healthy preset reads above it between 1500 and 1900 rpm.
pub const DEFAULT_RUNUP_WINDOW_S: f64 = 2.0;
/// Refinement window of tracked speeds in an order-tracked window, a fraction of each.
pub const TRACKED_SPEED_WINDOW: f64 = 0.01;
/// Fewest windows a run-up is cut into.
pub const MIN_RUNUP_WINDOWS: usize = 2;

/// One window of a run-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RunupWindow {
    /// Start of the window from the record's start, s.
    pub t_start_s: f64,
    /// End of the window, s.
    pub t_end_s: f64,
    /// Mean LP speed over the window, rpm.
    pub n1_rpm: f64,
    /// Mean HP speed over the window, rpm.
    pub n2_rpm: f64,
    /// The window's verdict in one word.
    pub reading: Reading,
    /// The verdict's probability of rub (model basis); null on the absolute basis.
    pub probability: Option<f64>,
}

/// A run-up's verdict per speed band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RunupReport {
    /// The windows, in time order.
    pub windows: Vec<RunupWindow>,
    /// Lowest and highest N1 of the windows that read rub, rpm; null when none does.
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 2))]
    pub rub_speed_range_rpm: Option<[f64; 2]>,
}

/// A run-up analysed: the report, and each window's full diagnosis and order-tracked
/// spectrum (its labelled spectrum at its speeds: the measured cascade).
#[derive(Debug, Clone, PartialEq)]
pub struct RunupAnalysis {
    /// The run-up's report: each window's speeds and verdict, and the run-up's own.
    pub report: RunupReport,
    /// Each window's full diagnosis, in time order.
    pub diagnoses: Vec<DiagnosisReport>,
    /// Each window's spectrum after order tracking, on one grid (every window has as many
    /// samples), in the signal's units.
    pub spectra: Vec<Spectrum>,
}

/// Each shaft's angle against time.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftProfiles {
    /// The LP shaft's (N1) angle against time.
    pub lp: SpeedProfile,
    /// The HP shaft's (N2) angle against time.
    pub hp: SpeedProfile,
    /// Where they came from.
    pub source: Source,
}

/// Why a run-up could not be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunupError {
    /// A window length that is not positive and finite.
    #[error("runup.window_s: must be a positive, finite time, got {value}")]
    BadWindow {
        /// The window given, s.
        value: f64,
    },
    /// A record too short for the fewest windows a run-up needs.
    #[error(
        "the record's {duration_s:.3} s make fewer than {min} windows of {window_s} s; give a shorter window or a longer record"
    )]
    TooShort {
        /// The record's length, s.
        duration_s: f64,
        /// The window's length, s.
        window_s: f64,
        /// The fewest windows a run-up needs.
        min: usize,
    },
    /// Too few windows gave shaft speeds from their spectra to track the speeds.
    #[error(
        "speeds: only {found} of {windows} windows gave two shaft speeds from the spectrum, too few to track them; give tach channels"
    )]
    Untracked {
        /// Windows that gave two shaft speeds (at a ratio near the median's).
        found: usize,
        /// Windows in the record.
        windows: usize,
    },
    /// One window's diagnosis failed.
    #[error("the window from {t_start_s:.3} s to {t_end_s:.3} s: {error}")]
    Window {
        /// The window's start, s.
        t_start_s: f64,
        /// The window's end, s.
        t_end_s: f64,
        /// Why its diagnosis failed.
        error: DiagnosisError,
    },
}

/// Window bounds (start and end sample) of `len` samples in windows of `width` every `hop`.
fn windows(len: usize, width: usize, hop: usize) -> Vec<(usize, usize)> {
    (0..)
        .map(|k| k * hop)
        .take_while(|start| start + width <= len)
        .map(|start| (start, start + width))
        .collect()
}

fn window_samples(window_s: f64, rate: f64, len: usize) -> Result<usize, RunupError> {
    if !(window_s.is_finite() && window_s > 0.0) {
        return Err(RunupError::BadWindow { value: window_s });
    }
    let width = (window_s * rate).round() as usize;
    if width < 16 || len / width.max(1) < MIN_RUNUP_WINDOWS {
        return Err(RunupError::TooShort {
            duration_s: len as f64 / rate,
            window_s,
            min: MIN_RUNUP_WINDOWS,
        });
    }
    Ok(width)
}

/// Whether `profiles` vary over the record by more than `speed_window` (a fraction of the
/// mean speed) from window to window: a run-up, not a stationary record.
pub fn is_runup(
    profiles: &ShaftProfiles,
    duration_s: f64,
    window_s: f64,
    speed_window: f64,
) -> bool {
    let count = (duration_s / window_s).floor().max(1.0) as usize;
    let speeds: Vec<f64> = (0..count)
        .map(|k| {
            profiles
                .lp
                .mean_hz(k as f64 * window_s, (k + 1) as f64 * window_s)
        })
        .collect();
    let (low, high) = speeds
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(l, h), &s| (l.min(s), h.max(s)));
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    high - low > speed_window * mean
}

/// Tracks both shafts' speeds from the spectrum of half-overlapping windows of `window_s`.
pub fn track_speeds(
    samples: &[f64],
    sample_rate_hz: f64,
    window_s: f64,
    options: &DiagnosisOptions,
) -> Result<ShaftProfiles, RunupError> {
    let width = window_samples(window_s, sample_rate_hz, samples.len())?;
    let bounds = windows(samples.len(), width, width / 2);
    let mut points = Vec::new();
    for &(a, b) in &bounds {
        let spectrum = Spectrum::new(&samples[a..b], sample_rate_hz, Window::Hann);
        let peaks = find_peaks(&spectrum, &options.peaks);
        if let Some(e) = estimate_speeds(&peaks, spectrum.resolution_hz, options.max_order) {
            let t = 0.5 * (a + b) as f64 / sample_rate_hz;
            points.push((t, e.speeds.n1_hz, e.speeds.n2_hz));
        }
    }
    let mut ratios: Vec<f64> = points.iter().map(|p| p.2 / p.1).collect();
    ratios.sort_by(f64::total_cmp);
    let median_ratio = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
    points.retain(|p| (p.2 / p.1 / median_ratio - 1.0).abs() <= 0.03);
    if points.len() < 3 {
        return Err(RunupError::Untracked {
            found: points.len(),
            windows: bounds.len(),
        });
    }
    let duration_s = samples.len() as f64 / sample_rate_hz;
    Ok(fitted_profiles(&points, duration_s))
}

fn fitted_profiles(points: &[(f64, f64, f64)], duration_s: f64) -> ShaftProfiles {
    let lp: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
    let hp: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.2)).collect();
    ShaftProfiles {
        lp: fitted_profile(&lp, duration_s),
        hp: fitted_profile(&hp, duration_s),
        source: Source::Estimated,
    }
}

/// A speed profile through (t, speed) points: the least-squares polynomial of degree up to 3
/// (refitted without the points more than 2% off), or, when it misses two points or more by
/// more than 1% (a dwell between ramps, a trip), the line through the points' running medians
/// of five. Integrated to revolutions with knots every 1 ms over the record.
fn fitted_profile(points: &[(f64, f64)], duration_s: f64) -> SpeedProfile {
    let mut kept: Vec<(f64, f64)> = points.to_vec();
    let mut coefficients = polyfit(&kept, duration_s);
    for _ in 0..2 {
        let before = kept.len();
        kept.retain(|&(t, v)| (polyval(&coefficients, t / duration_s) / v - 1.0).abs() <= 0.02);
        if kept.len() < 3 || kept.len() == before {
            break;
        }
        coefficients = polyfit(&kept, duration_s);
    }
    let cubic = |t: f64| polyval(&coefficients, t / duration_s);
    let missed = points
        .iter()
        .filter(|&&(t, v)| (cubic(t) / v - 1.0).abs() > 0.01)
        .count();
    if missed >= 2 {
        let knots = running_medians(points, 5);
        integrated(|t| piecewise_linear(&knots, t), duration_s)
    } else {
        integrated(cubic, duration_s)
    }
}

/// Each point's speed replaced by the median of the `width` points centred on it.
fn running_medians(points: &[(f64, f64)], width: usize) -> Vec<(f64, f64)> {
    (0..points.len())
        .map(|k| {
            // Centred: narrower near the ends, so that a ramp's medians stay on it.
            let half = (width / 2).min(k).min(points.len() - 1 - k);
            let (from, to) = (k - half, k + half + 1);
            let mut around: Vec<f64> = points[from..to].iter().map(|p| p.1).collect();
            around.sort_by(f64::total_cmp);
            (points[k].0, around[around.len() / 2])
        })
        .collect()
}

/// The line through `knots` (times rising, at least two) at `t`, extended beyond the ends.
fn piecewise_linear(knots: &[(f64, f64)], t: f64) -> f64 {
    let k = knots
        .partition_point(|p| p.0 <= t)
        .clamp(1, knots.len() - 1);
    let ((t0, v0), (t1, v1)) = (knots[k - 1], knots[k]);
    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
}

/// Revolutions of `speed` (Hz) from 0, by the trapezoid rule on knots every 1 ms.
fn integrated(speed: impl Fn(f64) -> f64, duration_s: f64) -> SpeedProfile {
    let steps = ((duration_s * 1000.0).ceil() as usize).max(2);
    let times: Vec<f64> = (0..=steps)
        .map(|k| duration_s * k as f64 / steps as f64)
        .collect();
    let mut revolutions = Vec::with_capacity(times.len());
    let mut turned = 0.0;
    revolutions.push(0.0);
    for pair in times.windows(2) {
        turned += 0.5 * (speed(pair[0]) + speed(pair[1])) * (pair[1] - pair[0]);
        revolutions.push(turned);
    }
    SpeedProfile::new(times, revolutions)
}

fn polyval(coefficients: &[f64], u: f64) -> f64 {
    coefficients.iter().rev().fold(0.0, |acc, c| acc * u + c)
}

/// Coefficients (constant first) of the least-squares polynomial in u = t / `scale`.
fn polyfit(points: &[(f64, f64)], scale: f64) -> Vec<f64> {
    let degree = (points.len() - 1).min(3);
    let n = degree + 1;
    let mut a = nalgebra::DMatrix::<f64>::zeros(points.len(), n);
    let mut b = nalgebra::DVector::<f64>::zeros(points.len());
    for (row, &(t, v)) in points.iter().enumerate() {
        for k in 0..n {
            a[(row, k)] = (t / scale).powi(k as i32);
        }
        b[row] = v;
    }
    let svd = a.svd(true, true);
    let x = svd.solve(&b, 1e-12).expect("the SVD was asked for U and V");
    x.iter().copied().collect()
}

/// Catmull–Rom interpolation of `samples` at fractional index `u`.
fn interpolate(samples: &[f64], u: f64) -> f64 {
    let last = samples.len() as isize - 1;
    let i = u.floor() as isize;
    let f = u - i as f64;
    let at = |k: isize| samples[k.clamp(0, last) as usize];
    let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
    p1 + 0.5
        * f
        * (p2 - p0 + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)))
}

/// The window from `t0` to `t1` resampled at constant LP angle, as many samples per
/// revolution as the record's rate gives at the window's mean LP speed: a record at that
/// speed, at the record's rate.
pub fn order_track(
    samples: &[f64],
    sample_rate_hz: f64,
    lp: &SpeedProfile,
    t0: f64,
    t1: f64,
) -> Vec<f64> {
    let (r0, r1) = (lp.revolutions_at(t0), lp.revolutions_at(t1));
    let per_revolution = sample_rate_hz * (t1 - t0) / (r1 - r0);
    let count = ((r1 - r0) * per_revolution).round() as usize;
    (0..count)
        .map(|j| {
            let t = lp.time_at(r0 + j as f64 / per_revolution);
            interpolate(samples, t * sample_rate_hz)
        })
        .collect()
}

/// Analyses a run-up in windows of `window_s` at the shafts' `profiles`.
pub fn analyse_runup(
    samples: &[f64],
    sample_rate_hz: f64,
    profiles: &ShaftProfiles,
    window_s: f64,
    options: &DiagnosisOptions,
) -> Result<RunupAnalysis, RunupError> {
    let width = window_samples(window_s, sample_rate_hz, samples.len())?;
    let mut report = RunupReport {
        windows: Vec::new(),
        rub_speed_range_rpm: None,
    };
    let (mut diagnoses, mut spectra) = (Vec::new(), Vec::new());
    for (a, b) in windows(samples.len(), width, width) {
        let (t0, t1) = (a as f64 / sample_rate_hz, b as f64 / sample_rate_hz);
        let (diagnosis, spectrum) =
            window_diagnosis(samples, sample_rate_hz, profiles, t0, t1, options).map_err(
                |error| RunupError::Window {
                    t_start_s: t0,
                    t_end_s: t1,
                    error,
                },
            )?;
        report.windows.push(RunupWindow {
            t_start_s: t0,
            t_end_s: t1,
            n1_rpm: diagnosis.speeds.n1_hz * 60.0,
            n2_rpm: diagnosis.speeds.n2_hz * 60.0,
            reading: diagnosis.verdict.reading,
            probability: diagnosis.verdict.probability,
        });
        diagnoses.push(diagnosis);
        spectra.push(spectrum);
    }
    report.rub_speed_range_rpm = rub_band(&report.windows, &profiles.lp);
    Ok(RunupAnalysis {
        report,
        diagnoses,
        spectra,
    })
}

/// One window order-tracked and diagnosed at its mean speeds, and its order-tracked spectrum.
fn window_diagnosis(
    samples: &[f64],
    sample_rate_hz: f64,
    profiles: &ShaftProfiles,
    t0: f64,
    t1: f64,
    options: &DiagnosisOptions,
) -> Result<(DiagnosisReport, Spectrum), DiagnosisError> {
    let resampled = order_track(samples, sample_rate_hz, &profiles.lp, t0, t1);
    let spectrum = Spectrum::new(&resampled, sample_rate_hz, Window::Hann);
    let (mut n1_hz, mut n2_hz) = (profiles.lp.mean_hz(t0, t1), profiles.hp.mean_hz(t0, t1));
    if profiles.source == Source::Estimated {
        let peaks = find_peaks(&spectrum, &options.peaks);
        n1_hz = fundamental(&peaks, n1_hz, TRACKED_SPEED_WINDOW);
        n2_hz = fundamental(&peaks, n2_hz, TRACKED_SPEED_WINDOW);
    }
    let speeds = SpeedSource::Exact { n1_hz, n2_hz };
    let window_options = DiagnosisOptions {
        speeds,
        ..options.clone()
    };
    let mut report = super::diagnose_spectrum(&spectrum, None, &window_options)?;
    report.speeds.source = profiles.source;
    Ok((report, spectrum))
}

/// The strongest line within `window` (a fraction) of a tracked speed, Hz (the speed itself
/// when there is none).
fn fundamental(peaks: &[crate::signal::Peak], nominal_hz: f64, window: f64) -> f64 {
    peaks
        .iter()
        .filter(|p| (p.frequency_hz - nominal_hz).abs() <= window * nominal_hz)
        .max_by(|a, b| a.amplitude.total_cmp(&b.amplitude))
        .map_or(nominal_hz, |p| p.frequency_hz)
}

/// The N1 span of the windows that read rub: from the lowest to the highest speed at their
/// edges (the mean over a twentieth of the window at each edge), rpm.
fn rub_band(windows: &[RunupWindow], lp: &SpeedProfile) -> Option<[f64; 2]> {
    windows
        .iter()
        .filter(|w| w.reading == Reading::Rub)
        .flat_map(|w| {
            let edge = 0.05 * (w.t_end_s - w.t_start_s);
            [
                lp.mean_hz(w.t_start_s, w.t_start_s + edge) * 60.0,
                lp.mean_hz(w.t_end_s - edge, w.t_end_s) * 60.0,
            ]
        })
        .fold(None, |band, n1| match band {
            None => Some([n1, n1]),
            Some([low, high]) => Some([low.min(n1), high.max(n1)]),
        })
}

/// The tach channels of a record: each shaft's pulse train, sampled with the vibration.
#[derive(Debug, Clone, Copy)]
pub struct TachSignals<'a> {
    /// LP tach: its channel name and samples.
    pub lp: (&'a str, &'a [f64]),
    /// HP tach.
    pub hp: (&'a str, &'a [f64]),
    /// Pulses per revolution of both.
    pub pulses_per_rev: u32,
}

/// Why a record could not be diagnosed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A tach channel gave no speed.
    #[error("{0}")]
    Tach(#[from] crate::signal::tach::TachError),
    /// The run-up could not be analysed.
    #[error("{0}")]
    Runup(#[from] RunupError),
    /// The record's spectrum could not be diagnosed.
    #[error("{0}")]
    Diagnosis(#[from] DiagnosisError),
    /// A tach channel with another number of samples than the vibration.
    #[error(
        "tach channel {channel:?}: {found} samples where the vibration has {expected}; the tach must be sampled with it"
    )]
    TachLength {
        /// The tach channel's name.
        channel: String,
        /// Samples in the tach channel.
        found: usize,
        /// Samples in the vibration channel.
        expected: usize,
    },
}

/// Both shafts' profiles from their tach channels.
fn tach_profiles(
    tach: &TachSignals<'_>,
    len: usize,
    rate: f64,
) -> Result<ShaftProfiles, RecordError> {
    let options = crate::signal::tach::TachOptions {
        pulses_per_rev: tach.pulses_per_rev,
        ..Default::default()
    };
    let read = |(channel, samples): (&str, &[f64])| {
        if samples.len() != len {
            return Err(RecordError::TachLength {
                channel: channel.to_owned(),
                found: samples.len(),
                expected: len,
            });
        }
        Ok(crate::signal::tach::read_tach(channel, samples, rate, &options)?.profile)
    };
    Ok(ShaftProfiles {
        lp: read(tach.lp)?,
        hp: read(tach.hp)?,
        source: Source::Tach,
    })
}

/// Diagnoses a record that may be a run-up: with tach channels the speeds come from them;
/// the record is a run-up when `runup` asks for it or its speeds (the tach's, or tracked from
/// the spectrum when no speeds are given) vary by more than the speed window from one
/// [`DEFAULT_RUNUP_WINDOW_S`] window to the next. A run-up's report is that of its window of
/// highest severity, with `runup` beside it (and the spectrum is that window's, order-tracked);
/// otherwise the record is diagnosed whole, at the tach's mean speeds when there is a tach.
pub fn diagnose_record(
    samples: &[f64],
    sample_rate_hz: f64,
    tach: Option<&TachSignals<'_>>,
    runup: bool,
    options: &DiagnosisOptions,
) -> Result<RecordDiagnosis, RecordError> {
    let duration = samples.len() as f64 / sample_rate_hz;
    let window_s = DEFAULT_RUNUP_WINDOW_S;
    let speed_window = match options.speeds {
        SpeedSource::Nominal { window, .. } => window,
        _ => super::DEFAULT_SPEED_WINDOW,
    };
    let mut profiles = tach
        .map(|t| tach_profiles(t, samples.len(), sample_rate_hz))
        .transpose()?;
    let long_enough = duration >= MIN_RUNUP_WINDOWS as f64 * window_s;
    if profiles.is_none() && long_enough && (runup || options.speeds == SpeedSource::Estimate) {
        profiles = track_speeds(samples, sample_rate_hz, window_s, options).ok();
    }
    let varies = profiles
        .as_ref()
        .is_some_and(|p| long_enough && is_runup(p, duration, window_s, speed_window));
    match profiles {
        Some(profiles) if runup || varies => {
            let analysis = analyse_runup(samples, sample_rate_hz, &profiles, window_s, options)?;
            Ok(worst_window(analysis))
        }
        Some(profiles) if profiles.source == Source::Tach => {
            let speeds = SpeedSource::Exact {
                n1_hz: profiles.lp.mean_hz(0.0, duration),
                n2_hz: profiles.hp.mean_hz(0.0, duration),
            };
            let whole = DiagnosisOptions {
                speeds,
                ..options.clone()
            };
            let (mut report, spectrum) =
                super::diagnose_keeping_spectrum(samples, sample_rate_hz, None, &whole)?;
            report.speeds.source = Source::Tach;
            Ok(RecordDiagnosis::whole(report, spectrum))
        }
        _ if runup => Err(RunupError::Untracked {
            found: 0,
            windows: (duration / window_s) as usize,
        }
        .into()),
        _ => {
            let (report, spectrum) =
                super::diagnose_keeping_spectrum(samples, sample_rate_hz, None, options)?;
            Ok(RecordDiagnosis::whole(report, spectrum))
        }
    }
}

/// A record diagnosed: the report, the spectrum it read (a run-up's: its window of highest
/// severity, order-tracked) and, for a run-up, its analysis window by window.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordDiagnosis {
    /// The diagnosis report (a run-up's: its window of highest severity).
    pub report: DiagnosisReport,
    /// The spectrum the report read, in the signal's units.
    pub spectrum: Spectrum,
    /// A run-up's analysis, window by window; `None` for a steady record.
    pub runup: Option<RunupAnalysis>,
}

impl RecordDiagnosis {
    fn whole(report: DiagnosisReport, spectrum: Spectrum) -> Self {
        Self {
            report,
            spectrum,
            runup: None,
        }
    }
}

/// The run-up's window of highest severity, its order-tracked spectrum, and the run-up.
fn worst_window(analysis: RunupAnalysis) -> RecordDiagnosis {
    let (k, _) = analysis
        .diagnoses
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.verdict.severity.total_cmp(&b.1.verdict.severity))
        .expect("a run-up has windows");
    let mut report = analysis.diagnoses[k].clone();
    report.runup = Some(analysis.report.clone());
    RecordDiagnosis {
        report,
        spectrum: analysis.spectra[k].clone(),
        runup: Some(analysis),
    }
}
