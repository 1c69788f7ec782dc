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
    /// Periodic Hann, w[n] = 0.5 − 0.5 cos(2π n / N): sidelobes −31 dB, falling 18 dB/octave.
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
    pub resolution_hz: f64,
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn tone(len: usize, rate: f64, freq: f64, amplitude: f64) -> Vec<f64> {
        (0..len)
            .map(|n| amplitude * (std::f64::consts::TAU * freq * n as f64 / rate + 0.3).sin())
            .collect()
    }

    /// A slow reference: the DFT magnitude at one bin, summed directly.
    fn naive_dft_amplitude(samples: &[f64], k: usize, window: Window) -> f64 {
        let len = samples.len();
        let mean = samples.iter().sum::<f64>() / len as f64;
        let (mut re, mut im, mut sum) = (0.0, 0.0, 0.0);
        for (n, x) in samples.iter().enumerate() {
            let w = window.coefficient(n, len);
            sum += w;
            let angle = -std::f64::consts::TAU * (k * n) as f64 / len as f64;
            re += (x - mean) * w * angle.cos();
            im += (x - mean) * w * angle.sin();
        }
        2.0 * re.hypot(im) / sum
    }

    #[test]
    fn fft_matches_a_naive_dft() {
        let samples: Vec<f64> = (0..300)
            .map(|n| ((n * n) % 17) as f64 - 3.0 * (n as f64 * 0.1).sin())
            .collect();
        for window in [Window::Hann, Window::Rectangular] {
            let spectrum = Spectrum::new(&samples, 1000.0, window);
            for k in [1, 7, 50, 149] {
                assert_relative_eq!(
                    spectrum.amplitudes[k],
                    naive_dft_amplitude(&samples, k, window),
                    max_relative = 1e-9
                );
            }
        }
    }

    #[test]
    fn parseval_holds_with_the_window() {
        // White-ish noise: the spectrum's power is the signal's variance within 5%.
        let mut state = 12345_u64;
        let samples: Vec<f64> = (0..4096)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let variance =
            samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / samples.len() as f64;
        let tone = tone(4096, 1000.0, 50.0, 2.0);
        for (signal, expected) in [(samples, variance), (tone, 2.0)] {
            let power = Spectrum::new(&signal, 1000.0, Window::Hann).power();
            assert_relative_eq!(power, expected, max_relative = 0.05);
        }
    }

    #[test]
    fn a_tone_on_a_bin_reads_its_amplitude() {
        let spectrum = Spectrum::new(&tone(1000, 1000.0, 50.0, 2.5), 1000.0, Window::Hann);
        assert_relative_eq!(spectrum.resolution_hz, 1.0);
        assert_relative_eq!(spectrum.amplitudes[50], 2.5, max_relative = 1e-9);
    }

    #[test]
    fn window_response_matches_the_spectrum_between_bins() {
        // A tone 0.3 bins above bin 40: the bins either side follow the window's response.
        let spectrum = Spectrum::new(&tone(2000, 2000.0, 40.3, 1.0), 2000.0, Window::Hann);
        for (k, offset) in [(40, 0.3), (41, 0.7), (39, 1.3)] {
            assert_relative_eq!(
                spectrum.amplitudes[k],
                Window::Hann.response(offset),
                max_relative = 1e-3
            );
        }
    }
}
