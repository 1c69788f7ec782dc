//! Combination-frequency labels (docs/model.md §5): every peak is matched to f = m·N1 + n·N2, to a
//! ball bearing's varying-compliance line (VC, VC ± N1, VC ± N2), or reported as unmatched.
//!
//! **Tolerance.** A peak matches a line at f(m, n) when |f_peak − f(m, n)| ≤
//! Δf + |m|·σ1 + |n|·σ2, with Δf the spectral resolution and σ1, σ2 the uncertainties of the
//! speeds (Hz). The one-bin term covers a line read off a bin (half a bin) and the pull of
//! neighbouring lines and noise on the interpolation; σ is 0 for exact speeds (a simulation)
//! and half a bin for speeds read off the spectrum, since an error in N1 is multiplied by m in
//! m·N1. A bearing line VC ± k·N is held to Δf + k·σ.
//!
//! **Choice.** Among matches the lowest order wins (|m| + |n| for combinations; 1 for VC and 2
//! for its side bands), then combinations before bearing lines, then the smallest error.
//! Frequencies are matched with |N1| and |N2|, so counter-rotation labels alike.

use serde::{Deserialize, Serialize};

use super::Peak;

/// The shaft speeds a spectrum is labelled with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ShaftSpeeds {
    /// LP rotor speed N1, Hz.
    pub n1_hz: f64,
    /// HP rotor speed N2, Hz.
    pub n2_hz: f64,
    /// Uncertainty of N1 and N2, Hz (0 when exact).
    pub uncertainty_hz: [f64; 2],
}

/// A bearing's varying-compliance frequency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BearingLine {
    /// The bearing's id, as in the rotor system (`B1`).
    pub bearing: String,
    /// N_b ω_c / 2π, Hz.
    pub vc_hz: f64,
}

/// A ball bearing's geometry: enough to place its VC line at any shaft speeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BearingGeometry {
    /// The bearing's id (`B1`).
    pub bearing: String,
    /// Number of balls N_b.
    pub balls: u32,
    /// Inner race radius R_i, m.
    pub inner_race_radius: f64,
    /// Outer race radius R_o, m.
    pub outer_race_radius: f64,
    /// Which shaft carries the inner race: 1 (LP, N1) or 2 (HP, N2).
    pub inner_shaft: u8,
    /// Which shaft carries the outer race, if any (none for a pedestal or ground).
    pub outer_shaft: Option<u8>,
}

impl BearingGeometry {
    /// The bearing's VC line at speeds N1, N2 (Hz): N_b times the cage speed (docs/model.md §2.1).
    pub fn line(&self, n1_hz: f64, n2_hz: f64) -> BearingLine {
        let shaft = |s: u8| if s == 1 { n1_hz } else { n2_hz };
        let cage = crate::model::cage_speed(
            shaft(self.inner_shaft),
            self.outer_shaft.map_or(0.0, shaft),
            self.inner_race_radius,
            self.outer_race_radius,
        );
        BearingLine {
            bearing: self.bearing.clone(),
            vc_hz: f64::from(self.balls) * cage.abs(),
        }
    }
}

/// What a spectral line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LineKind {
    /// N1 or N2.
    Fundamental,
    /// k·N1 or k·N2, k ≥ 2.
    Harmonic,
    /// m·N1 + n·N2 with m ≠ 0 and n ≠ 0: the rub-impact evidence.
    Mixed,
    /// A half-order line m·N1/2 + n·N2/2 off the integer grid: sub-harmonics of a heavy rub
    /// (N1 + ½N2 is `(2N1+N2)/2`).
    HalfOrder,
    /// A bearing's VC line or one of its side bands.
    Bearing,
    /// Nothing within tolerance.
    Unmatched,
}

/// A peak with its label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LabelledPeak {
    /// Interpolated frequency, Hz.
    pub frequency_hz: f64,
    /// Interpolated amplitude, in the signal's units.
    pub amplitude: f64,
    /// Multiple of N1 (null when not a combination).
    pub m: Option<i32>,
    /// Multiple of N2 (null when not a combination).
    pub n: Option<i32>,
    /// 2 for a half-order line m·N1/2 + n·N2/2 (then `m` and `n` count halves).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order_denominator: Option<u32>,
    /// The label as the paper's tables write it (`2N1-N2`, `VC(B1)+N1`), empty when unmatched.
    pub label: String,
    /// What the line is: a fundamental, a harmonic, a mixed line, a bearing line, or unlabelled.
    pub kind: LineKind,
    /// Peak frequency minus the matched line's, Hz (null when unmatched).
    pub error_hz: Option<f64>,
    /// The tolerance the match was held to, Hz (null when unmatched).
    pub tolerance_hz: Option<f64>,
}

impl LabelledPeak {
    /// A peak that matches nothing.
    pub fn unmatched(peak: &Peak) -> Self {
        Self {
            frequency_hz: peak.frequency_hz,
            amplitude: peak.amplitude,
            m: None,
            n: None,
            order_denominator: None,
            label: String::new(),
            kind: LineKind::Unmatched,
            error_hz: None,
            tolerance_hz: None,
        }
    }
}

/// The text of m·N1 + n·N2 as the paper writes it, the positive term first: `N1`, `2N1`,
/// `N2-N1`, `2N1-N2`, `N1+N2`, `2N2-2N1`.
pub fn combination_label(m: i32, n: i32) -> String {
    fn term(k: i32, name: &str) -> String {
        match k.abs() {
            1 => name.to_owned(),
            a => format!("{a}{name}"),
        }
    }
    match (m, n) {
        (0, 0) => String::new(),
        (m, 0) => term(m, "N1"),
        (0, n) => term(n, "N2"),
        (m, n) if m > 0 && n > 0 => format!("{}+{}", term(m, "N1"), term(n, "N2")),
        (m, n) if m > 0 => format!("{}-{}", term(m, "N1"), term(n, "N2")),
        (m, n) => format!("{}-{}", term(n, "N2"), term(m, "N1")),
    }
}

/// The text of m·N1/2 + n·N2/2: `N1/2`, `(2N1+N2)/2`.
pub fn half_order_label(m: i32, n: i32) -> String {
    let whole = combination_label(m, n);
    if whole.contains(['+', '-']) {
        format!("({whole})/2")
    } else {
        format!("{whole}/2")
    }
}

/// Half-order lines rank after every integer line and bearing line: one never replaces a
/// label that fits on the integer grid.
const HALF_ORDER_RANK: i32 = 1000;

/// The kind of the combination m·N1 + n·N2.
pub fn combination_kind(m: i32, n: i32) -> LineKind {
    match (m.abs(), n.abs()) {
        (1, 0) | (0, 1) => LineKind::Fundamental,
        (_, 0) | (0, _) => LineKind::Harmonic,
        _ => LineKind::Mixed,
    }
}

/// A candidate line: where it is, how it is written, and how it ranks.
struct Line {
    frequency_hz: f64,
    tolerance_hz: f64,
    order: i32,
    combination: Option<(i32, i32)>,
    /// 2 for a half-order line (`combination` then counts halves), else 1.
    denominator: u32,
    label: String,
}

/// Every line of the combination grid up to `max_order` in |m| and |n|, and the bearing lines.
fn lines(
    speeds: &ShaftSpeeds,
    resolution_hz: f64,
    bearings: &[BearingLine],
    max_order: u32,
) -> Vec<Line> {
    let (n1, n2) = (speeds.n1_hz.abs(), speeds.n2_hz.abs());
    let [s1, s2] = speeds.uncertainty_hz;
    let k = max_order as i32;
    let mut lines = Vec::new();
    for m in -k..=k {
        for n in -k..=k {
            let frequency_hz = f64::from(m) * n1 + f64::from(n) * n2;
            if frequency_hz <= 0.0 {
                continue;
            }
            lines.push(Line {
                frequency_hz,
                tolerance_hz: resolution_hz + f64::from(m.abs()) * s1 + f64::from(n.abs()) * s2,
                order: m.abs() + n.abs(),
                combination: Some((m, n)),
                denominator: 1,
                label: combination_label(m, n),
            });
        }
    }
    lines.extend(half_order_lines(n1, n2, [s1, s2], resolution_hz, k));
    for b in bearings {
        let vc = format!("VC({})", b.bearing);
        let bands = [
            (0.0, 0.0, String::new()),
            (n1, s1, "+N1".to_owned()),
            (-n1, s1, "-N1".to_owned()),
            (n2, s2, "+N2".to_owned()),
            (-n2, s2, "-N2".to_owned()),
        ];
        for (offset, sigma, suffix) in bands {
            let frequency_hz = b.vc_hz + offset;
            if frequency_hz > 0.0 {
                lines.push(Line {
                    frequency_hz,
                    tolerance_hz: resolution_hz + sigma,
                    order: if suffix.is_empty() { 1 } else { 2 },
                    combination: None,
                    denominator: 1,
                    label: format!("{vc}{suffix}"),
                });
            }
        }
    }
    lines
}

/// Highest |m| + |n| (in halves) of a half-order line: N1/2, (N2−N1)/2, 3N1/2, (2N1+N2)/2, …
/// A denser half grid would label noise.
pub const MAX_HALF_ORDER: i32 = 3;

/// The half-order lines m·N1/2 + n·N2/2 off the integer grid (m or n odd), |m| + |n| ≤
/// [`MAX_HALF_ORDER`] and within the integer grid's `k`.
fn half_order_lines(n1: f64, n2: f64, [s1, s2]: [f64; 2], resolution_hz: f64, k: i32) -> Vec<Line> {
    let mut lines = Vec::new();
    let k = k.min(MAX_HALF_ORDER);
    for m in -k..=k {
        for n in -k..=k {
            let frequency_hz = 0.5 * (f64::from(m) * n1 + f64::from(n) * n2);
            let whole = m % 2 == 0 && n % 2 == 0;
            if whole || m.abs() + n.abs() > MAX_HALF_ORDER || frequency_hz <= 0.0 {
                continue;
            }
            lines.push(Line {
                frequency_hz,
                tolerance_hz: resolution_hz
                    + 0.5 * (f64::from(m.abs()) * s1 + f64::from(n.abs()) * s2),
                order: HALF_ORDER_RANK + m.abs() + n.abs(),
                combination: Some((m, n)),
                denominator: 2,
                label: half_order_label(m, n),
            });
        }
    }
    lines
}

/// Labels every peak with the line it matches: among the lines within tolerance, the lowest
/// order |m| + |n| wins, combinations before bearing lines, then the smallest error. A label
/// goes to one peak only: when two peaks claim it, the nearer keeps it and the other takes its
/// next candidate, or none.
pub fn label_peaks(
    peaks: &[Peak],
    speeds: &ShaftSpeeds,
    resolution_hz: f64,
    bearings: &[BearingLine],
    max_order: u32,
) -> Vec<LabelledPeak> {
    let lines = lines(speeds, resolution_hz, bearings, max_order);
    let candidates: Vec<Vec<(&Line, f64)>> = peaks
        .iter()
        .map(|peak| ranked_matches(&lines, peak.frequency_hz))
        .collect();
    let choice = one_peak_per_label(&candidates);
    peaks
        .iter()
        .zip(&candidates)
        .zip(choice)
        .map(
            |((peak, candidates), chosen)| match candidates.get(chosen) {
                Some(&(line, error)) => LabelledPeak {
                    frequency_hz: peak.frequency_hz,
                    amplitude: peak.amplitude,
                    m: line.combination.map(|(m, _)| m),
                    n: line.combination.map(|(_, n)| n),
                    order_denominator: (line.denominator == 2).then_some(2),
                    label: line.label.clone(),
                    kind: match line.combination {
                        None => LineKind::Bearing,
                        Some(_) if line.denominator == 2 => LineKind::HalfOrder,
                        Some((m, n)) => combination_kind(m, n),
                    },
                    error_hz: Some(error),
                    tolerance_hz: Some(line.tolerance_hz),
                },
                None => LabelledPeak::unmatched(peak),
            },
        )
        .collect()
}

/// The lines within tolerance of `frequency_hz`, best first, with the peak's error to each.
fn ranked_matches(lines: &[Line], frequency_hz: f64) -> Vec<(&Line, f64)> {
    let mut matches: Vec<(&Line, f64)> = lines
        .iter()
        .map(|line| (line, frequency_hz - line.frequency_hz))
        .filter(|(line, error)| error.abs() <= line.tolerance_hz)
        .collect();
    matches.sort_by(|(a, ea), (b, eb)| {
        a.order
            .cmp(&b.order)
            .then(a.combination.is_none().cmp(&b.combination.is_none()))
            .then(ea.abs().total_cmp(&eb.abs()))
    });
    matches
}

/// Which candidate each peak takes (an index past its list for none), so that no label goes
/// to two peaks: of two peaks claiming one, the farther moves to its next candidate, until no
/// two claim the same. Every move goes down a list, so it ends.
fn one_peak_per_label(candidates: &[Vec<(&Line, f64)>]) -> Vec<usize> {
    let mut choice = vec![0; candidates.len()];
    'resolve: loop {
        let mut holders: Vec<(&str, usize)> = Vec::new();
        for (k, list) in candidates.iter().enumerate() {
            let Some((line, error)) = list.get(choice[k]) else {
                continue;
            };
            match holders.iter().find(|(label, _)| *label == line.label) {
                Some(&(_, other)) => {
                    let other_error = candidates[other][choice[other]].1;
                    let farther = if error.abs() < other_error.abs() {
                        other
                    } else {
                        k
                    };
                    choice[farther] += 1;
                    continue 'resolve;
                }
                None => holders.push((&line.label, k)),
            }
        }
        return choice;
    }
}
