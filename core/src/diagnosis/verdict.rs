//! The rub-impact verdict from labelled spectra.
//!
//! **Indicator without a baseline**: the rub index I = √(R_lp · H), the geometric mean of
//! - R_lp = √(Σ A²) / √(Σ A²_fundamental) over the LP-dominant mixed lines m·N1 + n·N2 with
//!   |m| > |n| (2N1−N2, 3N1−N2, 2N1+N2, …: the family the paper finds whenever rub happens), and
//! - H = √(Σ A²) / √(Σ A²_fundamental) over the harmonics k·N1, k·N2 (k ≥ 2).
//!
//! A healthy machine's own mixed lines, made by the ball bearings' clearance and Hertz contact,
//! are dominated by HP-heavy combinations (3N2−N1, 4N2−2N1, N1+N2 near a mode) and can match a
//! rub's in total energy (the all-mixed ratio R, reported beside it, does not separate the
//! calibration matrix); a rub's impacts, timed by both rotors' phases, clip the orbit and raise
//! the LP-dominant lines and the harmonics together. Harmonics alone never make a verdict
//! (docs/model.md §5): without LP-dominant mixed lines I is 0. Bearing lines do not enter.
//!
//! **Indicator against a baseline** at the same speeds: the new mixed-line energy
//! D = √(Σ max(0, A²_mixed − B²_mixed)) / √(Σ A²_fundamental) over every mixed line, where B is
//! the same line (same m and n) in the baseline, or the baseline's peak threshold where the
//! baseline has no such peak. Lines that were there before and did not grow add nothing.
//!
//! **Decision**: *marginal* when the indicator lies within a factor `MARGINAL_FACTOR` of its
//! threshold, either side; rub above that, healthy below. `severity` is the indicator
//! divided by its threshold: 1 at the threshold. Both thresholds were calibrated on simulations
//! of the preset (the verdict-matrix test, `tests/it/diagnosis/verdict_matrix.rs`, prints the table):
//! the largest I of a record without contact was 0.0232 and the smallest with contact 0.0246
//! (the threshold is their geometric mean: a margin of 3% either side, which is thin); the
//! largest D without contact 0.016, the smallest with contact 0.062. Light rubs at 1500 rpm
//! (1–4% contact) can read below the threshold at node 7 without a baseline; against one,
//! node 5 sees them.

use serde::{Deserialize, Serialize};

use crate::signal::{LabelledPeak, LineKind};

/// Rub index I above which a spectrum without a baseline is called rubbing.
pub const RUB_INDEX_THRESHOLD: f64 = 0.0239;
/// New mixed-line energy D above which a spectrum is called rubbing against its baseline.
pub const BASELINE_THRESHOLD: f64 = 0.03;
/// An indicator within this factor of its threshold (either side) is marginal.
pub const MARGINAL_FACTOR: f64 = 1.4;
/// How many lines of evidence are reported.
pub const EVIDENCE_LINES: usize = 6;

/// What the decision rests on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Basis {
    /// The rub index against a fixed threshold (no machine given).
    Absolute,
    /// The growth of the mixed lines against a baseline.
    Baseline,
    /// The machine's own physics: a simulated population of its family, healthy and rubbing,
    /// at the measured speeds.
    Model,
}

/// The verdict in one word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Reading {
    /// The evidence for rub-impact is strong.
    Rub,
    /// Not enough to tell either way: a graze, or a machine unlike its model.
    Marginal,
    /// The evidence is against rub-impact.
    Healthy,
    /// Model basis: the measurement reads unlike every simulated rig of the machine's
    /// family, healthy or rubbing (the wrong node or speeds, a run-up, another fault); the
    /// verdict's `note` says what does not fit. Neither rub nor healthy.
    UnlikeModel,
}

/// A value with an interval around it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Interval {
    /// Best estimate.
    pub value: f64,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

/// How severe a rub is, from the simulated rigs that read most like this measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RubEstimate {
    /// Fraction of the time the rotor is in contact with the limiter, 0 to 1.
    pub contact_fraction: Interval,
    /// The rub limiter's radial clearance, m.
    pub clearance_m: Interval,
    /// Largest normal contact force, N.
    pub max_normal_force_n: Interval,
    /// How many simulated rigs the estimate rests on (its nearest neighbours in line space).
    pub neighbours: usize,
}

/// Which rub limiter is touching, from the simulated rigs that read most like this
/// measurement: the limiter most of them touched at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RubLocation {
    /// The node of the limiter.
    pub node: u32,
    /// The share of those rigs that touched there, 0 to 1 (the rest touched elsewhere).
    pub share: f64,
    /// How many rigs that share is of.
    pub neighbours: usize,
}

/// What a model-based verdict was judged against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct PopulationSummary {
    /// Rigs drawn from the machine's declared uncertainty, each simulated healthy and rubbing.
    pub rigs: usize,
    /// Rubbing simulations that touched the limiter for at least `min_contact_fraction` of the
    /// record: the rub class the classifier learned.
    pub rubbing: usize,
    /// Least contact fraction of a rubbing simulation that counts as rub, 0 to 1.
    pub min_contact_fraction: f64,
    /// LP and HP speeds simulated, rpm.
    pub speeds_rpm: [f64; 2],
    /// Seed of the draws: the same seed gives the same population.
    pub seed: u64,
    /// The sensor the population was recorded at: node id.
    pub node: u32,
    /// Rate at which the classifier, cross-validated on the population, called rubbing rigs
    /// rubbing (at this verdict's decision rule).
    pub detection_rate: f64,
    /// Healthy references of this machine the population was conditioned on (0: none).
    #[serde(default)]
    pub references: usize,
    /// Rigs the verdict rests on after conditioning on the references: the effective number
    /// (Σw)² / Σw² of the rigs' weights; all the rigs without references.
    #[serde(default)]
    pub effective_rigs: f64,
    /// The sensors judged together, as node and direction (`7y`).
    #[serde(default)]
    pub channels: Vec<String>,
    /// The score above which the verdict reads rub: where at most 1% of the healthy rigs'
    /// cross-validated scores lie above, by a fitted normal's tail and by their own count.
    #[serde(default)]
    pub rub_threshold: f64,
    /// The score below which the verdict reads healthy: where at most 5% of the healthy rigs'
    /// cross-validated scores lie above, by both counts.
    #[serde(default)]
    pub healthy_threshold: f64,
    /// The machine's twin: the family's uncertain factors fitted to its healthy references.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
    /// Length of each rig's simulated record, s, after its transient: the measurement is read
    /// on its last stretch of that length too.
    #[serde(default)]
    pub record_time: f64,
    /// Why the record is that long: what it has to resolve, or the measurement's own length.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub record_basis: String,
}

/// The standard normal's upper 1% point: a model verdict reads rub this many healthy-score
/// standard deviations above the healthy rigs' mean.
pub const Z_RUB: f64 = 2.326_347_874;
/// The standard normal's upper 5% point: a model verdict reads healthy below this many.
pub const Z_HEALTHY: f64 = 1.644_853_627;

/// A model verdict's score as a standard score: how many standard deviations of the healthy
/// rigs' scores it sits above their mean, recovered from the two thresholds (which sit
/// [`Z_RUB`] and [`Z_HEALTHY`] of them above it). None when the thresholds do not give a
/// spread (not a model verdict, or a population without one).
pub fn standard_score(indicator: f64, rub_threshold: f64, healthy_threshold: f64) -> Option<f64> {
    let spread = (rub_threshold - healthy_threshold) / (Z_RUB - Z_HEALTHY);
    let z = (indicator - healthy_threshold) / spread + Z_HEALTHY;
    (spread > 0.0 && z.is_finite()).then_some(z)
}

impl PopulationSummary {
    /// `indicator` (the verdict's score) as a [`standard_score`].
    pub fn standard_score(&self, indicator: f64) -> Option<f64> {
        standard_score(indicator, self.rub_threshold, self.healthy_threshold)
    }
}

/// The family narrowed to one machine by its healthy references: Bayesian model updating of
/// the declared uncertainty by importance sampling in rounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Calibration {
    /// Healthy references that informed the fit.
    pub references: usize,
    /// Rigs simulated in all (the first round on a Latin hypercube of the declared family,
    /// then the rounds drawn near the rigs that read like the references).
    pub rigs: usize,
    /// Rounds of draws.
    pub rounds: usize,
    /// The effective number of rigs the fit rests on.
    pub effective_rigs: f64,
    /// Each uncertain factor, as a multiplier of the declared value (an added angle, rad, for
    /// a phase): the declared range and the fitted one.
    pub parameters: Vec<CalibratedParameter>,
}

/// One uncertain factor of the family after the references.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CalibratedParameter {
    /// The factor's path in the rotor system (`bearings[B1].radial_clearance`).
    pub name: String,
    /// The declared range, low and high.
    pub prior: [f64; 2],
    /// The fitted median with its 10–90% interval.
    pub posterior: Interval,
    /// How much the references narrowed it: the fitted 10–90% width over the declared
    /// one's (0.8 for a uniform range the references did not inform).
    pub width_ratio: f64,
}

/// A line that drove the verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Evidence {
    /// The line's label, as the paper's tables write it (`N2-N1`).
    pub label: String,
    /// Multiple of N1.
    pub m: i32,
    /// Multiple of N2.
    pub n: i32,
    /// 2 for a half-order line m·N1/2 + n·N2/2 (then `m` and `n` count halves).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order_denominator: Option<u32>,
    /// The line's frequency, Hz.
    pub frequency_hz: f64,
    /// The line's amplitude, in the signal's units (m for displacement).
    pub amplitude: f64,
    /// The same line's amplitude in the baseline (its peak threshold where it had none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline_amplitude: Option<f64>,
    /// Model basis: the line's share of the classifier's score (to first order), positive toward
    /// rub.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_odds: Option<f64>,
    /// Model basis with several sensors judged together: the sensor the line was read at
    /// (`7x`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
}

/// The rub-impact verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Verdict {
    /// Whether the spectrum reads as rub-impact: only when the evidence is strong (never
    /// together with `marginal`).
    pub rub_impact: bool,
    /// Not enough to tell: the indicator is close to its threshold (a graze), or the machine
    /// reads unlike its model.
    pub marginal: bool,
    /// `rub`, `marginal` or `healthy`.
    pub reading: Reading,
    /// Model basis: the probability, 0 to 1, that a machine of the family reading as this one
    /// does is rubbing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probability: Option<f64>,
    /// Model basis: the rate, 0 to 1, at which healthy machines of the family read as rubbing
    /// at least as strongly as this one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub false_alarm_rate: Option<f64>,
    /// Model basis, when it reads rub or marginal: the rub's severity with intervals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<RubEstimate>,
    /// Model basis, when it reads rub or marginal: which rub limiter is touching (with more
    /// than one, the one the rigs that read most like it touched at).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<RubLocation>,
    /// Model basis: the population judged against.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<PopulationSummary>,
    /// Why the verdict is what it is, where a number does not say it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Indicator / threshold (absolute and baseline), or the standard score over the rub
    /// threshold's 2.326 (model): above 1 reads rub.
    pub severity: f64,
    /// `absolute`: the index against a fixed threshold; `baseline`: growth against a healthy
    /// baseline; `model`: the machine's simulated family.
    pub basis: Basis,
    /// I (absolute), D (baseline), or the classifier's score (model), dimensionless.
    pub indicator: f64,
    /// The indicator's threshold for a rub verdict.
    pub threshold: f64,
    /// R: all mixed lines against the fundamentals (reported, not decided on).
    pub mixed_ratio: f64,
    /// R_lp: LP-dominant mixed lines (|m| > |n|) against the fundamentals.
    pub lp_mixed_ratio: f64,
    /// H: harmonics against the fundamentals; support, never a decision on its own.
    pub harmonic_ratio: f64,
    /// The lines that weigh most in the indicator, strongest first.
    pub evidence: Vec<Evidence>,
}

impl Reading {
    /// The word as the JSON writes it: `rub`, `marginal`, `healthy` or `unlike_model`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rub => "rub",
            Self::Marginal => "marginal",
            Self::Healthy => "healthy",
            Self::UnlikeModel => "unlike_model",
        }
    }

    /// The word for a verdict's two flags.
    pub fn of(rub_impact: bool, marginal: bool) -> Self {
        match (rub_impact, marginal) {
            (true, _) => Self::Rub,
            (false, true) => Self::Marginal,
            (false, false) => Self::Healthy,
        }
    }
}

fn energy_of(peaks: &[LabelledPeak], keep: impl Fn(&LabelledPeak) -> bool) -> f64 {
    peaks
        .iter()
        .filter(|p| keep(p))
        .map(|p| p.amplitude * p.amplitude)
        .sum()
}

fn is_lp_mixed(p: &LabelledPeak) -> bool {
    p.kind == LineKind::Mixed && p.m.unwrap_or(0).abs() > p.n.unwrap_or(0).abs()
}

fn evidence_of(p: &LabelledPeak, baseline_amplitude: Option<f64>) -> Evidence {
    Evidence {
        label: p.label.clone(),
        m: p.m.unwrap_or(0),
        n: p.n.unwrap_or(0),
        order_denominator: None,
        frequency_hz: p.frequency_hz,
        amplitude: p.amplitude,
        baseline_amplitude,
        log_odds: None,
        channel: None,
    }
}

/// The strongest `EVIDENCE_LINES` of (weight, evidence), weight > 0.
fn strongest(mut lines: Vec<(f64, Evidence)>) -> Vec<Evidence> {
    lines.sort_by(|a, b| b.0.total_cmp(&a.0));
    lines
        .into_iter()
        .filter(|(w, _)| *w > 0.0)
        .take(EVIDENCE_LINES)
        .map(|(_, e)| e)
        .collect()
}

/// The verdict on `peaks`, against `baseline` (its labelled peaks and its peak threshold) when
/// one is given.
pub fn verdict(peaks: &[LabelledPeak], baseline: Option<(&[LabelledPeak], f64)>) -> Verdict {
    let fundamental = energy_of(peaks, |p| p.kind == LineKind::Fundamental)
        .sqrt()
        .max(f64::MIN_POSITIVE);
    let ratio = |keep: &dyn Fn(&LabelledPeak) -> bool| energy_of(peaks, keep).sqrt() / fundamental;
    let mixed_ratio = ratio(&|p| p.kind == LineKind::Mixed);
    let lp_mixed_ratio = ratio(&is_lp_mixed);
    let harmonic_ratio = ratio(&|p| p.kind == LineKind::Harmonic);

    let (basis, threshold, indicator, evidence) = match baseline {
        None => {
            let lines = peaks
                .iter()
                .filter(|p| is_lp_mixed(p) || p.kind == LineKind::Harmonic)
                .map(|p| (p.amplitude, evidence_of(p, None)))
                .collect();
            let index = (lp_mixed_ratio * harmonic_ratio).sqrt();
            (
                Basis::Absolute,
                RUB_INDEX_THRESHOLD,
                index,
                strongest(lines),
            )
        }
        Some((before, floor)) => {
            // Each mixed line's growth in energy against the same line in the baseline.
            let growth: Vec<(f64, Evidence)> = peaks
                .iter()
                .filter(|p| p.kind == LineKind::Mixed)
                .map(|p| {
                    let b = before
                        .iter()
                        .find(|b| {
                            b.m == p.m && b.n == p.n && b.order_denominator == p.order_denominator
                        })
                        .map_or(floor, |b| b.amplitude);
                    let weight = (p.amplitude * p.amplitude - b * b).max(0.0);
                    (weight, evidence_of(p, Some(b)))
                })
                .collect();
            let new_energy = growth.iter().map(|(w, _)| w).sum::<f64>().sqrt() / fundamental;
            (
                Basis::Baseline,
                BASELINE_THRESHOLD,
                new_energy,
                strongest(growth),
            )
        }
    };
    let severity = indicator / threshold;
    let marginal = (1.0 / MARGINAL_FACTOR..=MARGINAL_FACTOR).contains(&severity);
    let rub_impact = severity > MARGINAL_FACTOR;
    Verdict {
        rub_impact,
        marginal,
        reading: Reading::of(rub_impact, marginal),
        probability: None,
        false_alarm_rate: None,
        estimate: None,
        location: None,
        population: None,
        note: None,
        severity,
        basis,
        indicator,
        threshold,
        mixed_ratio,
        lp_mixed_ratio,
        harmonic_ratio,
        evidence,
    }
}
