//! Healthy references of the machine, each at its own speeds, calibrate a twin of *this*
//! machine: Bayesian model updating of the family's declared uncertainty by importance
//! sampling in rounds (population Monte Carlo).
//!
//! - **Likelihood.** Every rig is also simulated healthy at each reference's speeds. A rig's
//!   likelihood is exp(−½ d²/τ²), d² the mean squared standardised difference of its line
//!   ratios there from the references' (each line scaled by its spread over the rigs). The
//!   temperature τ is the smallest of a ladder that leaves at least [`MIN_EFFECTIVE_RIGS`]
//!   effective rigs, so that the verdict never rests on a handful.
//! - **Rounds.** The first round is the population's Latin hypercube over the declared
//!   ranges. Each later round draws [`ROUND_RIGS`] of the first round's rigs near the
//!   weighted ones: a rig picked by its weight, each factor moved by a normal of twice the
//!   weighted variance (truncated to the declared range). Every rig's importance weight is
//!   then the declared (uniform) density over the rounds' mixture density, so that the
//!   weighted population stays a sample of the posterior, denser where it lies.
//! - **Report.** Each factor's weighted median and 10–90% interval against its declared
//!   range ([`crate::diagnosis::Calibration`]).

use serde::{Deserialize, Serialize};

use super::classifier::normal_upper_tail;
use super::features::{FEATURES, LineReading};
use super::judge::{RigWeights, effective_count};
use super::population::Population;
use crate::diagnosis::{CalibratedParameter, Calibration, Interval};
use crate::model::{FactorRange, RigSampler, RotorSystem};
use crate::simulation::{Progress, SimulationError};

/// A healthy record of the machine at its own speeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// Displacement samples, m.
    pub samples: Vec<f64>,
    /// Sample rate, Hz.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub sample_rate_hz: f64,
    /// Nominal LP speed of the reference, rpm (refined on its spectrum); with `n2_rpm`, or
    /// neither (then estimated from its spectrum).
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed of the reference, rpm.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub n2_rpm: Option<f64>,
    /// The reference's other sensors: the measurement's other channels, in their order, each
    /// `{node, direction, samples}`.
    #[serde(default, rename = "channels")]
    pub other_channels: Vec<super::record::SensorRecord>,
}

/// Most references one diagnosis takes: each costs a simulation per rig.
pub const MAX_REFERENCES: usize = 8;
/// How far a reference's LP speed may be from the measurement's, as a fraction of it.
pub const MAX_SPEED_OFFSET: f64 = 0.3;
/// How far a reference's speed ratio N2/N1 may be from the measurement's, as a fraction of it.
pub const MAX_RATIO_OFFSET: f64 = 0.1;
/// Fewest effective rigs the conditioned population keeps.
pub const MIN_EFFECTIVE_RIGS: f64 = 32.0;
/// Bandwidths tried, narrowest first, in units of the lines' spread over the rigs.
const BANDWIDTHS: [f64; 8] = [0.5, 0.7, 1.0, 1.4, 2.0, 3.0, 5.0, 10.0];

/// Why a reference's speeds (LP, HP, rpm) are too far from the measurement's, if they are.
pub fn speed_offset_reason(reference_rpm: [f64; 2], measured_rpm: [f64; 2]) -> Option<String> {
    let lp = reference_rpm[0] / measured_rpm[0] - 1.0;
    let ratio = (reference_rpm[1] / reference_rpm[0]) / (measured_rpm[1] / measured_rpm[0]) - 1.0;
    if lp.abs() > MAX_SPEED_OFFSET {
        return Some(format!(
            "its N1 = {:.1} rpm is {:+.0}% from the measurement's {:.1} rpm; a reference may be at most ±{:.0}% away (the family's responses further off say little about these speeds)",
            reference_rpm[0],
            100.0 * lp,
            measured_rpm[0],
            100.0 * MAX_SPEED_OFFSET
        ));
    }
    if ratio.abs() > MAX_RATIO_OFFSET {
        return Some(format!(
            "its speed ratio N2/N1 = {:.3} is {:+.0}% from the measurement's {:.3}; at most ±{:.0}% is allowed",
            reference_rpm[1] / reference_rpm[0],
            100.0 * ratio,
            measured_rpm[1] / measured_rpm[0],
            100.0 * MAX_RATIO_OFFSET
        ));
    }
    None
}

/// Share of the population drawn again near the references, per round after the first.
pub const ROUND_RIGS: f64 = 0.5;
/// Rounds of draws after the first.
pub const ROUNDS: usize = 1;
/// Least spread of a factor's proposal, in units of its declared range.
const MIN_PROPOSAL_SPREAD: f64 = 0.03;

/// Each rig's squared distance from the references' line readings (`readings[r][k]`:
/// reference r at sensor k of `sensors`), averaged over the references and the features.
fn distances(
    population: &Population,
    sensors: &[usize],
    readings: &[Vec<LineReading>],
) -> Vec<f64> {
    let rigs = population.rigs.len();
    let mut squared = vec![0.0; rigs];
    for (r, reading) in readings.iter().enumerate() {
        for (k, &sensor) in sensors.iter().enumerate() {
            let rows: Vec<&[f64]> = population
                .rigs
                .iter()
                .map(|rig| rig.references[r].readings[sensor].features.as_slice())
                .collect();
            for j in 0..FEATURES {
                let mean = rows.iter().map(|row| row[j]).sum::<f64>() / rigs as f64;
                let spread = (rows.iter().map(|row| (row[j] - mean).powi(2)).sum::<f64>()
                    / rigs as f64)
                    .sqrt()
                    .max(0.05);
                for (i, row) in rows.iter().enumerate() {
                    squared[i] += ((row[j] - reading[k].features[j]) / spread).powi(2);
                }
            }
        }
    }
    let count = (readings.len() * sensors.len() * FEATURES).max(1) as f64;
    squared.iter().map(|s| s / count).collect()
}

/// Each rig's weights in a verdict: the importance weights in the fit, and for the machine
/// its posterior given the references ([`rig_weights`]).
pub fn verdict_weights(
    population: &Population,
    sensors: &[usize],
    readings: &[Vec<LineReading>],
) -> RigWeights {
    RigWeights {
        fit: population.rigs.iter().map(|r| r.prior_weight).collect(),
        machine: rig_weights(population, sensors, readings),
    }
}

/// Each rig's weight given the references: its importance weight times its tempered
/// likelihood, scaled to sum to the effective count. Without references, the importance
/// weights alone.
pub fn rig_weights(
    population: &Population,
    sensors: &[usize],
    readings: &[Vec<LineReading>],
) -> Vec<f64> {
    let prior: Vec<f64> = population.rigs.iter().map(|r| r.prior_weight).collect();
    let rigs = prior.len();
    if readings.is_empty() || rigs == 0 {
        return prior;
    }
    let distances = distances(population, sensors, readings);
    let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
    let weights_at = |tau: f64| -> Vec<f64> {
        // Relative to the nearest rig, so that no temperature underflows every weight.
        distances
            .iter()
            .zip(&prior)
            .map(|(d, p)| p * (-0.5 * (d - nearest) / (tau * tau)).exp())
            .collect()
    };
    // At most half the population's own effective count: a small population keeps a choice.
    let wanted = MIN_EFFECTIVE_RIGS.min(0.5 * effective_count(&prior));
    let weights = BANDWIDTHS
        .iter()
        .map(|&tau| weights_at(tau))
        .find(|w| effective_count(w) >= wanted)
        .unwrap_or(prior);
    let scale = effective_count(&weights) / weights.iter().sum::<f64>();
    weights.iter().map(|w| w * scale).collect()
}

/// Weighted mean and variance of each factor over the rigs.
fn factor_moments(population: &Population, weights: &[f64]) -> Vec<(f64, f64)> {
    let total: f64 = weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let dims = population.rigs.first().map_or(0, |r| r.units.len());
    (0..dims)
        .map(|d| {
            let mean = population
                .rigs
                .iter()
                .zip(weights)
                .map(|(r, w)| w * r.units[d])
                .sum::<f64>()
                / total;
            let var = population
                .rigs
                .iter()
                .zip(weights)
                .map(|(r, w)| w * (r.units[d] - mean).powi(2))
                .sum::<f64>()
                / total;
            (mean, var)
        })
        .collect()
}

/// A factor the references informed: its weighted variance is under this share of the
/// declared (uniform) range's, 1/12.
const INFORMED_VARIANCE: f64 = 0.5 / 12.0;

/// A proposal of the later rounds: a mixture of truncated normals around weighted rigs in the
/// factors the references informed, the declared range itself in the others. Moving only
/// those keeps the importance weights even: over 35 factors, a normal in every one would
/// leave a few rigs with all the weight.
struct Proposal {
    centres: Vec<Vec<f64>>,
    weights: Vec<f64>,
    /// Each factor's spread, or `None` for one drawn from its declared range.
    spreads: Vec<Option<f64>>,
}

impl Proposal {
    fn new(population: &Population, weights: &[f64]) -> Self {
        let total: f64 = weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let spreads = factor_moments(population, weights)
            .iter()
            .map(|&(_, var)| {
                (var < INFORMED_VARIANCE)
                    .then(|| (2.0 * var).sqrt().clamp(MIN_PROPOSAL_SPREAD, 1.0))
            })
            .collect();
        Self {
            centres: population.rigs.iter().map(|r| r.units.clone()).collect(),
            weights: weights.iter().map(|w| w / total).collect(),
            spreads,
        }
    }

    /// One draw: a centre picked by weight, each factor moved within [0, 1].
    fn draw(&self, sampler: &mut RigSampler) -> Vec<f64> {
        let mut pick = sampler.unit();
        let centre = self
            .weights
            .iter()
            .position(|w| {
                pick -= w;
                pick < 0.0
            })
            .unwrap_or(self.weights.len() - 1);
        self.centres[centre]
            .iter()
            .zip(&self.spreads)
            .map(|(&c, &h)| match h {
                None => sampler.unit(),
                Some(h) => loop {
                    let u = c + h * sampler.normal();
                    if (0.0..1.0).contains(&u) {
                        break u;
                    }
                },
            })
            .collect()
    }

    /// The log density of `units` under the mixture.
    fn log_density(&self, units: &[f64]) -> f64 {
        let terms: Vec<f64> = self
            .centres
            .iter()
            .zip(&self.weights)
            .filter(|(_, w)| **w > 0.0)
            .map(|(centre, w)| {
                let mut log = w.ln();
                let informed = units.iter().zip(centre).zip(&self.spreads);
                for ((&u, &c), h) in informed.filter_map(|(uc, h)| Some((uc, (*h)?))) {
                    let mass = 1.0 - normal_upper_tail((1.0 - c) / h) - normal_upper_tail(c / h);
                    let z = (u - c) / h;
                    log +=
                        -0.5 * z * z - (h * (std::f64::consts::TAU).sqrt() * mass.max(1e-300)).ln();
                }
                log
            })
            .collect();
        let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        top + terms.iter().map(|t| (t - top).exp()).sum::<f64>().ln()
    }
}

/// Calibrates the twin: adds [`ROUNDS`] rounds of rigs drawn near those that read like the
/// references, re-weighs every rig against the declared family, and reports the fit.
pub fn calibrate(
    system: &RotorSystem,
    population: &mut Population,
    sensors: &[usize],
    readings: &[Vec<LineReading>],
    progress: Progress<'_>,
) -> Result<Calibration, SimulationError> {
    let Progress { report, cancel } = progress;
    let first = population.rigs.len();
    let mut sampler = RigSampler::new(population.settings.seed ^ 0xca11_b8a7);
    let mut proposals = Vec::new();
    for _ in 0..ROUNDS {
        let weights = rig_weights(population, sensors, readings);
        let proposal = Proposal::new(population, &weights);
        let count = ((first as f64) * ROUND_RIGS).round() as usize;
        let draws = (0..count)
            .map(|_| (proposal.draw(&mut sampler), 1.0))
            .collect();
        population.add_rigs(
            system,
            draws,
            Progress {
                report: &mut *report,
                cancel,
            },
        )?;
        proposals.push((proposal, count));
    }
    // Deterministic mixture weights: the declared density (1 on the unit cube) over the
    // rounds' mixture, the Latin round counted as the declared density itself.
    let total = population.rigs.len() as f64;
    for rig in &mut population.rigs {
        let mixture = proposals
            .iter()
            .fold(first as f64 / total, |sum, (p, count)| {
                sum + (*count as f64 / total) * p.log_density(&rig.units).exp()
            });
        rig.prior_weight = 1.0 / mixture.max(f64::MIN_POSITIVE);
    }
    let weights = rig_weights(population, sensors, readings);
    let calibration = Calibration {
        references: readings.len(),
        rigs: population.rigs.len(),
        rounds: 1 + ROUNDS,
        effective_rigs: effective_count(&weights),
        parameters: calibrated_parameters(system, population, &weights),
    };
    Ok(calibration)
}

/// Each factor's fitted median and 10–90% interval, in the factor's own units.
fn calibrated_parameters(
    system: &RotorSystem,
    population: &Population,
    weights: &[f64],
) -> Vec<CalibratedParameter> {
    let factors = system.uncertainty().factors(system);
    factors
        .into_iter()
        .enumerate()
        .map(|(d, (name, FactorRange { low, high }))| {
            let mut values: Vec<(f64, f64)> = population
                .rigs
                .iter()
                .zip(weights)
                .map(|(r, &w)| (r.units[d], w))
                .collect();
            values.sort_by(|a, b| a.0.total_cmp(&b.0));
            let at = |u: f64| low + (high - low) * u;
            let (q10, q50, q90) = (
                quantile(&values, 0.1),
                quantile(&values, 0.5),
                quantile(&values, 0.9),
            );
            CalibratedParameter {
                name,
                prior: [low, high],
                posterior: Interval {
                    value: at(q50),
                    low: at(q10),
                    high: at(q90),
                },
                width_ratio: q90 - q10,
            }
        })
        .collect()
}

/// The weighted quantile `q` of sorted (value, weight) pairs.
fn quantile(sorted: &[(f64, f64)], q: f64) -> f64 {
    let total: f64 = sorted.iter().map(|(_, w)| w).sum();
    let mut below = 0.0;
    for &(value, w) in sorted {
        below += w;
        if below >= q * total {
            return value;
        }
    }
    sorted.last().map_or(f64::NAN, |(v, _)| *v)
}
