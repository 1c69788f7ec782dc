//! Spectral peaks (docs/model.md §5): local maxima above a noise floor estimated from the spectrum
//! itself, refined between bins, with window leakage recognised as such.
//!
//! - **Floor**: the median amplitude of the spectrum (0 Hz excluded) times `floor_factor`.
//!   For broadband noise the median sits near the noise level and its largest bin about 3–4
//!   times above it, so the default factor of 6 keeps noise out.
//! - **Refinement**: the offset of the line from its largest bin comes from the ratio of the
//!   larger neighbour to it, inverted exactly for the window ([`Window::offset_from_ratio`]);
//!   the amplitude is the bin's divided by the window's response at that offset.
//! - **Leakage**: a candidate within a main-lobe half-width plus one bin of a stronger peak
//!   (3 bins for Hann: two tones closer than that distort each other's lobes into spurious
//!   bumps), or not above twice the sidelobe envelope of some stronger peak, is that peak's
//!   leakage and not a line. Two tones closer than that are reported as one line. Nothing
//!   within a main-lobe half-width of 0 Hz is a peak.

use serde::{Deserialize, Serialize};

use super::spectrum::Spectrum;

/// A spectral line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Peak {
    /// Interpolated frequency, Hz.
    pub frequency_hz: f64,
    /// Interpolated amplitude, in the signal's units (m for displacement).
    pub amplitude: f64,
}

/// How peaks are picked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakOptions {
    /// A peak must exceed the median amplitude times this (default 6).
    pub floor_factor: f64,
    /// At most this many peaks, the strongest (default 60).
    pub max_peaks: usize,
    /// Only peaks at or below this frequency, Hz (default: the Nyquist frequency).
    pub max_frequency_hz: f64,
}

impl Default for PeakOptions {
    fn default() -> Self {
        Self {
            floor_factor: 6.0,
            max_peaks: 60,
            max_frequency_hz: f64::INFINITY,
        }
    }
}

/// The median-based noise floor of a spectrum (its amplitude units).
pub fn noise_floor(spectrum: &Spectrum) -> f64 {
    let mut sorted: Vec<f64> = spectrum.amplitudes.iter().skip(1).copied().collect();
    if sorted.is_empty() {
        return 0.0;
    }
    let mid = sorted.len() / 2;
    *sorted.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The peaks of `spectrum`, sorted by frequency.
pub fn find_peaks(spectrum: &Spectrum, options: &PeakOptions) -> Vec<Peak> {
    let a = &spectrum.amplitudes;
    let window = spectrum.window;
    let threshold = noise_floor(spectrum) * options.floor_factor;
    let last_bin = ((options.max_frequency_hz / spectrum.resolution_hz).floor() as usize)
        .min(a.len().saturating_sub(2));

    // Candidates: strict local maxima above the floor, refined, strongest first. Bins within
    // the main lobe of 0 Hz hold what mean removal and windowing leave there, not lines.
    let first_bin = window.main_lobe_bins() as usize + 1;
    let mut candidates: Vec<(f64, Peak)> = (first_bin..=last_bin)
        .filter(|&k| a[k] > threshold && a[k] > a[k - 1] && a[k] >= a[k + 1])
        .map(|k| {
            let (neighbour, sign) = if a[k + 1] >= a[k - 1] {
                (a[k + 1], 1.0)
            } else {
                (a[k - 1], -1.0)
            };
            let offset = window.offset_from_ratio(neighbour / a[k]);
            let peak = Peak {
                frequency_hz: (k as f64 + sign * offset) * spectrum.resolution_hz,
                amplitude: a[k] / window.response(offset),
            };
            (a[k], peak)
        })
        .collect();
    candidates.sort_by(|x, y| y.0.total_cmp(&x.0));

    let mut lines: Vec<Peak> = Vec::new();
    for (_, candidate) in candidates {
        if lines.len() >= options.max_peaks {
            break;
        }
        let leakage = lines.iter().any(|line| {
            let offset = (candidate.frequency_hz - line.frequency_hz) / spectrum.resolution_hz;
            offset.abs() <= window.main_lobe_bins() + 1.0
                || candidate.amplitude <= 2.0 * line.amplitude * window.sidelobe_envelope(offset)
        });
        if !leakage {
            lines.push(candidate);
        }
    }
    lines.sort_by(|x, y| x.frequency_hz.total_cmp(&y.frequency_hz));
    lines
}
