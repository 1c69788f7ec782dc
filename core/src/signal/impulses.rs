//! How impulsive a record is above its shaft lines: what a rub's impacts add to a
//! displacement record beside the combination lines. Each impact rings the rotor's higher
//! modes for a moment, and a partial rub touches once per beat period N2 − N1, when the two
//! rotors' unbalance responses add up. So the record's *high band* (everything above
//! [`HIGH_BAND_ORDER`] × the faster shaft) is
//!
//! - **impulsive**: its kurtosis E[h⁴] / E[h²]² is 3 for Gaussian noise and 1.5 for a steady
//!   sine, and grows with short bursts;
//! - **modulated at the beat**: its power envelope h² carries a line at N2 − N1. The depth is
//!   2 |Σ h²(t) e^{−iωt}| / Σ h²(t), ω = 2π (N2 − N1): near 0 for a stationary band, up to 2
//!   for bursts once per beat.
//!
//! The band is cut in the frequency domain (a real FFT, the bins below the edge set to zero,
//! and back).

use realfft::RealFftPlanner;

/// The high band starts at this multiple of the faster shaft's frequency.
pub const HIGH_BAND_ORDER: f64 = 6.0;

/// A record's high band, as kurtosis and beat modulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impulsiveness {
    /// E\[h⁴\] / E\[h²\]² of the high band h, dimensionless (3 for Gaussian noise); 0 when the
    /// band is empty.
    pub kurtosis: f64,
    /// The depth of the high band's power envelope's line at the beat N2 − N1, 0 to 2.
    pub beat_modulation: f64,
}

/// The high band of `samples` taken at `sample_rate_hz`, above [`HIGH_BAND_ORDER`] ×
/// max(`n1_hz`, `n2_hz`).
fn high_band(samples: &[f64], sample_rate_hz: f64, n1_hz: f64, n2_hz: f64) -> Vec<f64> {
    let len = samples.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let forward = planner.plan_fft_forward(len);
    let inverse = planner.plan_fft_inverse(len);
    let mut input = samples.to_vec();
    let mut bins = forward.make_output_vec();
    if forward.process(&mut input, &mut bins).is_err() {
        return Vec::new();
    }
    let resolution = sample_rate_hz / len as f64;
    let edge = (HIGH_BAND_ORDER * n1_hz.abs().max(n2_hz.abs()) / resolution).ceil() as usize;
    for bin in bins.iter_mut().take(edge.min(len)) {
        *bin = realfft::num_complex::Complex::new(0.0, 0.0);
    }
    // The first and last bins of a real signal's spectrum are real.
    if let Some(last) = bins.last_mut() {
        last.im = 0.0;
    }
    let mut band = inverse.make_output_vec();
    if inverse.process(&mut bins, &mut band).is_err() {
        return Vec::new();
    }
    band
}

impl Impulsiveness {
    /// The impulsiveness of `samples` (at least 4) at `sample_rate_hz` with shaft speeds
    /// `n1_hz`, `n2_hz`.
    pub fn of(samples: &[f64], sample_rate_hz: f64, n1_hz: f64, n2_hz: f64) -> Self {
        let empty = Self {
            kurtosis: 0.0,
            beat_modulation: 0.0,
        };
        if samples.len() < 4 {
            return empty;
        }
        let band = high_band(samples, sample_rate_hz, n1_hz, n2_hz);
        let power: f64 = band.iter().map(|h| h * h).sum();
        if band.is_empty() || power <= 0.0 {
            return empty;
        }
        let count = band.len() as f64;
        let fourth: f64 = band.iter().map(|h| h.powi(4)).sum::<f64>() / count;
        let kurtosis = fourth / (power / count).powi(2);
        let omega = std::f64::consts::TAU * (n2_hz - n1_hz).abs() / sample_rate_hz;
        let (mut re, mut im) = (0.0, 0.0);
        for (t, h) in band.iter().enumerate() {
            let (sin, cos) = (omega * t as f64).sin_cos();
            re += h * h * cos;
            im -= h * h * sin;
        }
        Self {
            kurtosis,
            beat_modulation: 2.0 * re.hypot(im) / power,
        }
    }
}
