//! Healthy references of the machine, each at its own speeds, narrowing what healthy means for
//! *this* machine: every rig of the family is also simulated healthy at each reference's
//! speeds, and a rig weighs by how closely its lines there read like the reference's.
//!
//! A rig's weight is exp(−½ d²/τ²), d² the mean squared standardised difference of its line
//! ratios from the references' (each line scaled by its spread over the rigs). The bandwidth τ
//! is the smallest of a ladder that leaves at least [`MIN_EFFECTIVE_RIGS`] effective rigs, so
//! that the verdict never rests on a handful. Weights are scaled to sum to that effective
//! count: the conditioned population is worth as many rigs as it effectively holds.

use serde::{Deserialize, Serialize};

use super::features::{FEATURES, LineReading};
use super::judge::effective_count;
use super::population::Population;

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
}

/// Most references one diagnosis takes: each costs a simulation per rig.
pub const MAX_REFERENCES: usize = 8;
/// How far a reference's LP speed may be from the measurement's, as a fraction of it.
pub const MAX_SPEED_OFFSET: f64 = 0.3;
/// How far a reference's speed ratio N2/N1 may be from the measurement's, as a fraction of it.
pub const MAX_RATIO_OFFSET: f64 = 0.1;
/// Fewest effective rigs the conditioned population keeps.
pub const MIN_EFFECTIVE_RIGS: f64 = 12.0;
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

/// Each rig's weight given the references' line readings at sensor `sensor` (one reading per
/// population reference point, in order). Without references every rig weighs 1.
pub fn rig_weights(population: &Population, sensor: usize, readings: &[LineReading]) -> Vec<f64> {
    let rigs = population.rigs.len();
    if readings.is_empty() || rigs == 0 {
        return vec![1.0; rigs];
    }
    let mut squared = vec![0.0; rigs];
    for (r, reading) in readings.iter().enumerate() {
        let rows: Vec<&[f64]> = population
            .rigs
            .iter()
            .map(|rig| rig.references[r].readings[sensor].log_ratios.as_slice())
            .collect();
        for j in 0..FEATURES {
            let mean = rows.iter().map(|row| row[j]).sum::<f64>() / rigs as f64;
            let spread = (rows.iter().map(|row| (row[j] - mean).powi(2)).sum::<f64>()
                / rigs as f64)
                .sqrt()
                .max(0.05);
            for (i, row) in rows.iter().enumerate() {
                squared[i] += ((row[j] - reading.log_ratios[j]) / spread).powi(2);
            }
        }
    }
    let count = (readings.len() * FEATURES) as f64;
    let distances: Vec<f64> = squared.iter().map(|s| s / count).collect();
    let weights_at = |tau: f64| -> Vec<f64> {
        // Relative to the nearest rig, so that no bandwidth underflows every weight.
        let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
        distances
            .iter()
            .map(|d| (-0.5 * (d - nearest) / (tau * tau)).exp())
            .collect()
    };
    let wanted = MIN_EFFECTIVE_RIGS.min(rigs as f64);
    let weights = BANDWIDTHS
        .iter()
        .map(|&tau| weights_at(tau))
        .find(|w| effective_count(w) >= wanted)
        .unwrap_or_else(|| vec![1.0; rigs]);
    let scale = effective_count(&weights) / weights.iter().sum::<f64>();
    weights.iter().map(|w| w * scale).collect()
}
