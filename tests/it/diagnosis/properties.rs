//! Properties of the spectrum, the peaks and the labels, on seeded random cases.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rotordiag::signal::{
    Peak, PeakOptions, ShaftSpeeds, Spectrum, Window, find_peaks, label_peaks,
};

fn config() -> Config {
    Config {
        cases: 200,
        rng_seed: RngSeed::Fixed(20261213),
        ..Config::default()
    }
}

const RATE: f64 = 1000.0;
const COUNT: usize = 4096;

fn tone(frequency: f64, amplitude: f64, phase: f64) -> Vec<f64> {
    (0..COUNT)
        .map(|n| amplitude * (std::f64::consts::TAU * frequency * n as f64 / RATE + phase).sin())
        .collect()
}

proptest! {
    #![proptest_config(config())]

    /// A pure tone anywhere between bins reads its amplitude within 0.5% and its frequency
    /// within a tenth of a bin.
    #[test]
    fn a_pure_tone_reads_its_amplitude_and_frequency(
        bin in 8usize..2000,
        offset in 0.0f64..1.0,
        amplitude in 1e-7f64..1e2,
        phase in 0.0f64..std::f64::consts::TAU,
    ) {
        let resolution = RATE / COUNT as f64;
        let frequency = (bin as f64 + offset) * resolution;
        let spectrum = Spectrum::new(&tone(frequency, amplitude, phase), RATE, Window::Hann);
        let peaks = find_peaks(&spectrum, &PeakOptions::default());
        prop_assert_eq!(peaks.len(), 1, "{:?}", peaks);
        prop_assert!((peaks[0].frequency_hz - frequency).abs() <= 0.1 * resolution, "{:?}", peaks);
        prop_assert!((peaks[0].amplitude / amplitude - 1.0).abs() <= 5e-3, "{:?}", peaks);
    }

    /// Two tones closer than the resolution are not reported as two lines.
    #[test]
    fn tones_closer_than_the_resolution_are_not_two_lines(
        bin in 20usize..1900,
        separation in 0.05f64..1.0,
        ratio in 0.2f64..1.0,
    ) {
        let resolution = RATE / COUNT as f64;
        let f1 = bin as f64 * resolution;
        let f2 = f1 + separation * resolution;
        let samples: Vec<f64> = tone(f1, 1.0, 0.3).iter().zip(tone(f2, ratio, 1.1)).map(|(a, b)| a + b).collect();
        let spectrum = Spectrum::new(&samples, RATE, Window::Hann);
        let peaks = find_peaks(&spectrum, &PeakOptions::default());
        let near = peaks.iter().filter(|p| (p.frequency_hz - f1).abs() < 3.0 * resolution).count();
        prop_assert!(near <= 1, "{:?}", peaks);
    }

    /// A label is never further from its peak than its tolerance, and its m, n and error add
    /// up to the peak's frequency.
    #[test]
    fn a_label_is_never_further_from_its_peak_than_the_tolerance(
        n1 in 5.0f64..80.0,
        kappa in 1.1f64..2.5,
        sigma in 0.0f64..0.3,
        resolution in 0.05f64..1.0,
        frequencies in proptest::collection::vec(0.5f64..500.0, 1..40),
    ) {
        let speeds = ShaftSpeeds { n1_hz: n1, n2_hz: kappa * n1, uncertainty_hz: [sigma, sigma] };
        let peaks: Vec<Peak> = frequencies.iter().map(|&frequency_hz| Peak { frequency_hz, amplitude: 1.0 }).collect();
        for labelled in label_peaks(&peaks, &speeds, resolution, &[], 4) {
            match (labelled.m, labelled.n, labelled.error_hz, labelled.tolerance_hz) {
                (Some(m), Some(n), Some(error), Some(tolerance)) => {
                    prop_assert!(error.abs() <= tolerance);
                    prop_assert!(m.abs() <= 4 && n.abs() <= 4);
                    // A half-order line counts m and n in halves, and only up to order 3.
                    let scale = match labelled.order_denominator {
                        None => 1.0,
                        Some(2) => {
                            prop_assert!(m.abs() + n.abs() <= 3 && (m % 2 != 0 || n % 2 != 0));
                            0.5
                        }
                        Some(other) => return Err(TestCaseError::fail(format!("denominator {other}"))),
                    };
                    let line = scale * (f64::from(m) * speeds.n1_hz + f64::from(n) * speeds.n2_hz);
                    prop_assert!((line + error - labelled.frequency_hz).abs() < 1e-9);
                    let spread = scale * f64::from(m.abs() + n.abs()) * sigma;
                    prop_assert!((tolerance - resolution - spread).abs() < 1e-9);
                }
                (None, None, None, None) => prop_assert!(labelled.label.is_empty()),
                other => prop_assert!(false, "inconsistent label {:?}", other),
            }
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 300, ..config() })]

    /// A line placed on the combination grid m·N1 + n·N2 gets a label that fits it within its
    /// tolerance, of no higher order than the line placed (lowest order wins).
    #[test]
    fn a_line_on_the_grid_gets_its_label(
        n1 in 5.0f64..80.0,
        kappa in 1.1f64..2.5,
        m in -4i32..=4,
        n in -4i32..=4,
        resolution in 0.05f64..0.5,
    ) {
        let speeds = ShaftSpeeds { n1_hz: n1, n2_hz: kappa * n1, uncertainty_hz: [0.0, 0.0] };
        let frequency = f64::from(m) * n1 + f64::from(n) * speeds.n2_hz;
        prop_assume!(frequency > 2.0 * resolution);
        let peaks = [Peak { frequency_hz: frequency, amplitude: 1.0 }];
        let labelled = label_peaks(&peaks, &speeds, resolution, &[], 4);
        let line = &labelled[0];
        let (Some(lm), Some(ln), Some(tolerance)) = (line.m, line.n, line.tolerance_hz) else {
            return Err(TestCaseError::fail(format!("{m}·N1 + {n}·N2 = {frequency} Hz unlabelled: {line:?}")));
        };
        let fitted = f64::from(lm) * n1 + f64::from(ln) * speeds.n2_hz;
        prop_assert!((fitted - frequency).abs() <= tolerance + 1e-9, "{line:?}");
        prop_assert!(lm.abs() + ln.abs() <= m.abs() + n.abs(), "{line:?} for m {m}, n {n}");
    }
}
