use approx::assert_relative_eq;
use rotordiag::signal::{Spectrum, Window};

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
    let variance = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / samples.len() as f64;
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
