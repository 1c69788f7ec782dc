//! The biphase features against closed forms: a line made from N1 and N2 with a known phase
//! relation reads that relation, whatever the record's start; a line in the noise reads a
//! short vector.

use rotordiag::assessment::{COUPLED_LINES, LEVEL_FEATURES, LineReading};

const RATE_HZ: f64 = 5000.0;
const N1_HZ: f64 = 33.3;
const N2_HZ: f64 = 52.6;

/// N1 and N2 (phases `a`, `b`, amplitudes 1 and 0.8) and N2 − N1 (amplitude 0.05, phase
/// `b − a + theta`), `seconds` long from time `start`, with a deterministic white noise of
/// about 0.6% of N1 (rms), near the family's 1% sensor noise.
fn record(a: f64, b: f64, theta: f64, start: f64, seconds: f64) -> Vec<f64> {
    let tau = std::f64::consts::TAU;
    let mut state = 99_u64;
    (0..(seconds * RATE_HZ) as usize)
        .map(|k| {
            let t = start + k as f64 / RATE_HZ;
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let noise = 2e-2 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            (tau * N1_HZ * t + a).cos()
                + 0.8 * (tau * N2_HZ * t + b).cos()
                + 0.05 * (tau * (N2_HZ - N1_HZ) * t + b - a + theta).cos()
                + noise
        })
        .collect()
}

/// The (s·cos θ, s·sin θ) the reading gives line `line`.
fn biphase(reading: &LineReading, line: (i32, i32)) -> (f64, f64) {
    let k = COUPLED_LINES.iter().position(|&l| l == line).unwrap();
    let j = LEVEL_FEATURES + 2 * k;
    (reading.features[j], reading.features[j + 1])
}

#[test]
fn a_difference_line_reads_its_biphase_whatever_the_start_and_the_unbalances_phases() {
    for (a, b, theta, start) in [
        (0.3, -1.2, 0.9, 0.0),
        (2.0, 0.4, 0.9, 0.137),
        (-2.5, 3.0, -2.2, 1.0),
    ] {
        let samples = record(a, b, theta, start, 2.0);
        let reading = LineReading::of_record(&samples, RATE_HZ, N1_HZ, N2_HZ);
        let (c, s) = biphase(&reading, (-1, 1));
        // The line stands more than a decade above the floor: strength 1.
        assert!(
            (c - theta.cos()).abs() < 0.02,
            "{a} {b} {theta} {start}: {c} {s}"
        );
        assert!(
            (s - theta.sin()).abs() < 0.02,
            "{a} {b} {theta} {start}: {c} {s}"
        );
    }
}

#[test]
fn a_line_in_the_noise_has_no_biphase() {
    let samples = record(0.3, -1.2, 0.9, 0.0, 2.0);
    let reading = LineReading::of_record(&samples, RATE_HZ, N1_HZ, N2_HZ);
    // N1 + N2 and 2N1 − N2 are not in the record: the largest noise bin near them stands a
    // fraction of a decade above the floor (the median bin), against 1 for a line.
    for line in [(1, 1), (2, -1)] {
        let (c, s) = biphase(&reading, line);
        assert!(c.hypot(s) < 0.4, "{line:?}: {c} {s}");
    }
    let (c, s) = biphase(&reading, (-1, 1));
    assert!((c.hypot(s) - 1.0).abs() < 1e-9, "{c} {s}");
}
