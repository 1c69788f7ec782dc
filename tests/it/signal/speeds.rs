use rotordiag::signal::{Peak, estimate_speeds, refine_speeds};

fn peaks(lines: &[(f64, f64)]) -> Vec<Peak> {
    lines
        .iter()
        .map(|&(frequency_hz, amplitude)| Peak {
            frequency_hz,
            amplitude,
        })
        .collect()
}

#[test]
fn a_least_squares_fit_recovers_exact_speeds() {
    // Exact lines of N1 = 30 Hz and N2 = 47 Hz, read from nominal speeds 1% off.
    let lines = peaks(&[(30.0, 1.0), (47.0, 1.0), (17.0, 0.1), (77.0, 0.1)]);
    let estimate = refine_speeds(&lines, [30.3, 46.6], 0.05, 0.25, 4);
    let (n1, n2) = (estimate.speeds.n1_hz, estimate.speeds.n2_hz);
    assert!(
        (n1 - 30.0).abs() < 1e-9 && (n2 - 47.0).abs() < 1e-9,
        "{estimate:?}"
    );
    // Harmonics of N1 alone do not pin N2 down: it stays where it was given.
    let harmonics = peaks(&[(30.0, 1.0), (60.0, 1.0)]);
    let estimate = refine_speeds(&harmonics, [30.0, 47.0], 0.02, 0.25, 4);
    assert!((estimate.speeds.n2_hz - 47.0).abs() < 1e-9, "{estimate:?}");
}

#[test]
fn strong_fundamentals_with_mixed_lines_are_found() {
    let (n1, n2) = (31.2, 49.7);
    let spectrum = peaks(&[
        (n1, 1.0),
        (n2, 2.0),
        (n2 - n1, 0.1),
        (n1 + n2, 0.2),
        (2.0 * n1, 0.05),
        (2.0 * n2 - n1, 0.05),
        (123.4, 0.01),
    ]);
    let estimate = estimate_speeds(&spectrum, 0.25, 4).unwrap();
    assert!((estimate.speeds.n1_hz - n1).abs() < 0.01, "{estimate:?}");
    assert!((estimate.speeds.n2_hz - n2).abs() < 0.01, "{estimate:?}");
    assert!(
        estimate.explained_energy > 0.99 && estimate.margin > 0.1,
        "{estimate:?}"
    );
}
