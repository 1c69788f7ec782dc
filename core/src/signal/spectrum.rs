//! Amplitude spectra (docs/model.md §5).
//!
//! Conventions: the mean is removed, the signal is windowed (periodic Hann by default) and
//! transformed with a real FFT; the single-sided amplitude is scaled by 2 / Σw, so that a sine
//! of amplitude A reads A at its peak when it falls on a bin. The frequency resolution is
//! fs / N for N samples.

use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

/// The analysis window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// Periodic Hann, w\[n\] = 0.5 − 0.5 cos(2π n / N): sidelobes −31 dB, falling 18 dB/octave.
    #[default]
    Hann,
    /// No window: exact for lines on bins, heavy leakage between them.
    Rectangular,
}

impl Window {
    /// The window's coefficient n of N.
    pub fn coefficient(self, n: usize, len: usize) -> f64 {
        match self {
            Self::Hann => 0.5 - 0.5 * (std::f64::consts::TAU * n as f64 / len as f64).cos(),
            Self::Rectangular => 1.0,
        }
    }

    /// Magnitude response, normalised to 1 at 0, of a line `offset` bins away (large-N limit).
    pub fn response(self, offset: f64) -> f64 {
        let d = offset.abs();
        let sinc = if d < 1e-9 {
            1.0
        } else {
            (std::f64::consts::PI * d).sin() / (std::f64::consts::PI * d)
        };
        match self {
            Self::Hann if (d - 1.0).abs() < 1e-9 => 0.5,
            Self::Hann => (sinc / (1.0 - d * d)).abs(),
            Self::Rectangular => sinc.abs(),
        }
    }

    /// An upper bound of the response's sidelobes `offset` bins from a line (|offset| ≥ 1).
    pub fn sidelobe_envelope(self, offset: f64) -> f64 {
        let d = offset.abs().max(1.0 + 1e-9);
        match self {
            Self::Hann => 1.0 / (std::f64::consts::PI * d * (d * d - 1.0)),
            Self::Rectangular => 1.0 / (std::f64::consts::PI * d),
        }
    }

    /// Equivalent noise bandwidth, bins: Σ w² N / (Σ w)².
    pub fn equivalent_noise_bandwidth(self) -> f64 {
        match self {
            Self::Hann => 1.5,
            Self::Rectangular => 1.0,
        }
    }

    /// Half-width of the main lobe, bins.
    pub fn main_lobe_bins(self) -> f64 {
        match self {
            Self::Hann => 2.0,
            Self::Rectangular => 1.0,
        }
    }

    /// Offset in bins, in [0, 1], of a line from the larger of two neighbouring bins, given
    /// the ratio of the smaller to the larger: exact for these windows in the large-N limit.
    pub fn offset_from_ratio(self, ratio: f64) -> f64 {
        let ratio = ratio.clamp(0.0, 1.0);
        match self {
            // Hann: ratio = (1 + d) / (2 − d).
            Self::Hann => (2.0 * ratio - 1.0) / (1.0 + ratio),
            // Rectangular: ratio = d / (1 − d).
            Self::Rectangular => ratio / (1.0 + ratio),
        }
        .clamp(0.0, 1.0)
    }
}

/// A single-sided amplitude spectrum: bin k is at k · `resolution_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// The spacing of the bins, Hz.
    pub resolution_hz: f64,
    /// The window applied to the samples before the transform.
    pub window: Window,
    /// Amplitudes in the signal's units, from 0 Hz to the Nyquist frequency.
    pub amplitudes: Vec<f64>,
}

impl Spectrum {
    /// The amplitude spectrum of `samples` taken at `sample_rate_hz`. Needs at least two samples.
    pub fn new(samples: &[f64], sample_rate_hz: f64, window: Window) -> Self {
        let len = samples.len();
        assert!(len >= 2, "a spectrum needs at least two samples");
        let mean = samples.iter().sum::<f64>() / len as f64;
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(len);
        let mut input = fft.make_input_vec();
        let mut window_sum = 0.0;
        for (n, (slot, x)) in input.iter_mut().zip(samples).enumerate() {
            let w = window.coefficient(n, len);
            window_sum += w;
            *slot = (x - mean) * w;
        }
        let mut output = fft.make_output_vec();
        fft.process(&mut input, &mut output)
            .expect("buffers come from the plan");
        let scale = 2.0 / window_sum;
        let mut amplitudes: Vec<f64> = output.iter().map(|c| c.norm() * scale).collect();
        // DC and (for even N) Nyquist have no mirror image.
        amplitudes[0] *= 0.5;
        if len.is_multiple_of(2) {
            *amplitudes.last_mut().expect("len >= 2") *= 0.5;
        }
        Self {
            resolution_hz: sample_rate_hz / len as f64,
            window,
            amplitudes,
        }
    }

    /// The signal's variance (mean removed) as the spectrum holds it (Parseval with the
    /// window's equivalent noise bandwidth), in the signal's units squared.
    pub fn power(&self) -> f64 {
        self.amplitudes.iter().map(|a| a * a).sum::<f64>()
            / (2.0 * self.window.equivalent_noise_bandwidth())
    }

    /// Frequency of bin `k`, Hz.
    pub fn frequency(&self, k: usize) -> f64 {
        k as f64 * self.resolution_hz
    }
}
