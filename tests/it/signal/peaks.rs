use rotordiag::signal::{PeakOptions, Spectrum, Window, find_peaks};

fn signal(len: usize, rate: f64, tones: &[(f64, f64)]) -> Vec<f64> {
    (0..len)
        .map(|n| {
            let t = n as f64 / rate;
            tones
                .iter()
                .map(|(f, a)| a * (std::f64::consts::TAU * f * t).cos())
                .sum::<f64>()
        })
        .collect()
}

#[test]
fn a_tone_between_bins_is_refined() {
    let rate = 1000.0;
    let len = 4000; // 0.25 Hz bins
    for f in [33.3, 52.71, 100.125, 251.9] {
        let spectrum = Spectrum::new(&signal(len, rate, &[(f, 1e-5)]), rate, Window::Hann);
        let peaks = find_peaks(&spectrum, &PeakOptions::default());
        assert_eq!(peaks.len(), 1, "{f} Hz: {peaks:?}");
        assert!((peaks[0].frequency_hz - f).abs() < 0.1 * spectrum.resolution_hz);
        assert!((peaks[0].amplitude / 1e-5 - 1.0).abs() < 5e-3, "{peaks:?}");
    }
}

#[test]
fn sidelobes_of_a_strong_line_are_not_lines() {
    let rate = 1000.0;
    let tones = [(33.37, 1.0), (80.0, 1e-3)];
    let spectrum = Spectrum::new(&signal(2000, rate, &tones), rate, Window::Hann);
    let peaks = find_peaks(&spectrum, &PeakOptions::default());
    let found: Vec<f64> = peaks.iter().map(|p| p.frequency_hz).collect();
    assert_eq!(peaks.len(), 2, "{found:?}");
    assert!((found[0] - 33.37).abs() < 0.05 && (found[1] - 80.0).abs() < 0.05);
}

#[test]
fn two_tones_closer_than_the_main_lobe_are_one_line() {
    let rate = 1000.0;
    let spectrum = Spectrum::new(
        &signal(1000, rate, &[(50.0, 1.0), (51.2, 0.8)]),
        rate,
        Window::Hann,
    );
    let peaks = find_peaks(&spectrum, &PeakOptions::default());
    assert_eq!(peaks.len(), 1, "{peaks:?}");
}
