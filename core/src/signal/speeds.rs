//! Shaft speeds from a spectrum: estimated when none are given, refined when nominal ones are.
//!
//! **Estimate.** Every pair of the strongest peaks (N1 the lower) is tried as (N1, N2); each
//! peak its grid explains (within the label tolerance, [`super::labels`]) adds its energy A²
//! divided by the square of the order |m| + |n| of its line, so that a pair of strong
//! fundamentals beats the other bases of the same lattice (N1 and N2 − N1, say). The winner's
//! speeds are then fitted to all the lines it explains by weighted least squares.
//!
//! **Refine.** Each nominal speed moves to the strongest peak within `window` (a fraction of
//! it, default 2%), then both are fitted to every line they explain. A speed with no peak in its
//! window keeps its nominal value.
//!
//! **Confidence.** `explained_energy` is the fraction of all peak energy that the chosen grid
//! explains; `margin` is 1 − (runner-up's score / winner's score), 0 when two pairs explain the
//! spectrum equally well.

use serde::{Deserialize, Serialize};

use super::Peak;
use super::labels::{ShaftSpeeds, label_peaks};

/// How many of the strongest peaks are tried as fundamentals.
const CANDIDATES: usize = 8;

/// Speeds found in a spectrum, and how sure the finding is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SpeedEstimate {
    /// The shaft speeds found.
    pub speeds: ShaftSpeeds,
    /// Fraction of the peaks' energy on the speeds' combination grid, 0 to 1.
    pub explained_energy: f64,
    /// 1 − runner-up score / winner score (1 when there was no other candidate pair).
    pub margin: f64,
}

/// Uncertainty of a speed read off the spectrum: half a bin.
fn read_off_uncertainty(resolution_hz: f64) -> [f64; 2] {
    [0.5 * resolution_hz; 2]
}

/// The lines `speeds` explain: (m, n, frequency, amplitude).
fn explained(
    peaks: &[Peak],
    speeds: &ShaftSpeeds,
    resolution_hz: f64,
    max_order: u32,
) -> Vec<(i32, i32, f64, f64)> {
    label_peaks(peaks, speeds, resolution_hz, &[], max_order)
        .into_iter()
        // Half orders are labels for an operator, not evidence of the speeds.
        .filter(|p| p.order_denominator.is_none())
        .filter_map(|p| Some((p.m?, p.n?, p.frequency_hz, p.amplitude)))
        .collect()
}

/// Weighted least-squares fit of (N1, N2) to lines f ≈ m N1 + n N2, weights A. Returns `None`
/// when the lines do not pin both speeds down.
fn fit(lines: &[(i32, i32, f64, f64)]) -> Option<(f64, f64)> {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(m, n, f, amplitude) in lines {
        let (m, n) = (f64::from(m), f64::from(n));
        a11 += amplitude * m * m;
        a12 += amplitude * m * n;
        a22 += amplitude * n * n;
        b1 += amplitude * m * f;
        b2 += amplitude * n * f;
    }
    let det = a11 * a22 - a12 * a12;
    if det.abs() <= 1e-12 * (a11 * a22).max(f64::MIN_POSITIVE) {
        return None;
    }
    Some(((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det))
}

/// Refits `speeds` to the lines they explain, keeping them when the fit is degenerate or
/// moves a speed by more than a bin.
fn refit(peaks: &[Peak], speeds: ShaftSpeeds, resolution_hz: f64, max_order: u32) -> ShaftSpeeds {
    let lines = explained(peaks, &speeds, resolution_hz, max_order);
    match fit(&lines) {
        Some((n1, n2))
            if (n1 - speeds.n1_hz).abs() <= resolution_hz
                && (n2 - speeds.n2_hz).abs() <= resolution_hz =>
        {
            ShaftSpeeds {
                n1_hz: n1,
                n2_hz: n2,
                ..speeds
            }
        }
        _ => speeds,
    }
}

fn energy(peaks: &[Peak]) -> f64 {
    peaks.iter().map(|p| p.amplitude * p.amplitude).sum()
}

/// Fraction of the peaks' energy that lies on the combination grid of `speeds`, 0 to 1.
pub fn explained_energy(
    peaks: &[Peak],
    speeds: &ShaftSpeeds,
    resolution_hz: f64,
    max_order: u32,
) -> f64 {
    let on_grid: f64 = explained(peaks, speeds, resolution_hz, max_order)
        .iter()
        .map(|&(_, _, _, a)| a * a)
        .sum();
    on_grid / energy(peaks).max(f64::MIN_POSITIVE)
}

/// Estimates N1 < N2 from the peaks alone. `None` when there are fewer than two peaks.
pub fn estimate_speeds(
    peaks: &[Peak],
    resolution_hz: f64,
    max_order: u32,
) -> Option<SpeedEstimate> {
    let mut strongest: Vec<&Peak> = peaks.iter().collect();
    strongest.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    strongest.truncate(CANDIDATES);
    let uncertainty_hz = read_off_uncertainty(resolution_hz);

    let mut scored: Vec<(f64, ShaftSpeeds)> = Vec::new();
    for (i, a) in strongest.iter().enumerate() {
        for b in &strongest[i + 1..] {
            let (low, high) = if a.frequency_hz < b.frequency_hz {
                (a, b)
            } else {
                (b, a)
            };
            // Two lines within a bin or two are one speed, not two.
            if high.frequency_hz - low.frequency_hz <= 2.0 * resolution_hz {
                continue;
            }
            let speeds = ShaftSpeeds {
                n1_hz: low.frequency_hz,
                n2_hz: high.frequency_hz,
                uncertainty_hz,
            };
            let score = explained(peaks, &speeds, resolution_hz, max_order)
                .iter()
                .map(|&(m, n, _, amplitude)| {
                    amplitude * amplitude / f64::from((m.abs() + n.abs()).pow(2))
                })
                .sum();
            scored.push((score, speeds));
        }
    }
    scored.sort_by(|x, y| y.0.total_cmp(&x.0));
    let (best_score, best) = *scored.first()?;
    let margin = scored.get(1).map_or(1.0, |(s, _)| 1.0 - s / best_score);
    let speeds = refit(peaks, best, resolution_hz, max_order);
    Some(SpeedEstimate {
        speeds,
        explained_energy: explained_energy(peaks, &speeds, resolution_hz, max_order),
        margin,
    })
}

/// Refines nominal speeds (Hz) within `window` (a fraction of each speed).
pub fn refine_speeds(
    peaks: &[Peak],
    nominal: [f64; 2],
    window: f64,
    resolution_hz: f64,
    max_order: u32,
) -> SpeedEstimate {
    let nearest_strong = |nominal: f64| {
        let reach = (window * nominal.abs()).max(resolution_hz);
        peaks
            .iter()
            .filter(|p| (p.frequency_hz - nominal.abs()).abs() <= reach)
            .max_by(|a, b| a.amplitude.total_cmp(&b.amplitude))
            .map_or(nominal.abs(), |p| p.frequency_hz)
    };
    let start = ShaftSpeeds {
        n1_hz: nearest_strong(nominal[0]),
        n2_hz: nearest_strong(nominal[1]),
        uncertainty_hz: read_off_uncertainty(resolution_hz),
    };
    let speeds = refit(peaks, start, resolution_hz, max_order);
    SpeedEstimate {
        speeds,
        explained_energy: explained_energy(peaks, &speeds, resolution_hz, max_order),
        margin: 1.0,
    }
}
