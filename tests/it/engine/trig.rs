//! The phase sine and cosine against libm.

use rotordiag::model::trig::{PhaseTable, sin_cos, sin_cos_lanes};

#[test]
fn agrees_with_libm_over_the_phase_range() {
    let mut worst: f64 = 0.0;
    let mut x = -3.0e4;
    while x < 3.0e4 {
        let (s, c) = sin_cos(x);
        let (s0, c0) = x.sin_cos();
        worst = worst.max((s - s0).abs()).max((c - c0).abs());
        x += 0.618_033_988_7;
    }
    assert!(worst < 1e-15, "worst difference {worst:e}");
    assert_eq!(sin_cos(2.0e7), 2.0e7_f64.sin_cos());
}

#[test]
fn four_lanes_agree_with_libm_in_every_quadrant() {
    let mut worst: f64 = 0.0;
    let mut x = -3.0e4;
    while x < 3.0e4 {
        // Four angles a quarter turn and a bit apart: every quadrant in one call.
        let angles = [x, x + 1.6, x + 3.2, x + 4.8];
        let (sin, cos) = sin_cos_lanes(angles);
        for (l, angle) in angles.iter().enumerate() {
            let (s0, c0) = angle.sin_cos();
            worst = worst.max((sin[l] - s0).abs()).max((cos[l] - c0).abs());
        }
        x += 0.377_777_7;
    }
    assert!(worst < 1e-15, "worst difference {worst:e}");
    // One lane beyond the reduction's range sends all four to libm.
    let (sin, cos) = sin_cos_lanes([2.0e7, 1.0, -1.0, 0.0]);
    assert_eq!((sin[0], cos[0]), 2.0e7_f64.sin_cos());
    assert_eq!((sin[1], cos[1]), 1.0_f64.sin_cos());
}

/// Angular speeds for the phase table: both rotors of the preset at the paper's point, cages,
/// a lane at rest and one turning backwards.
const SPEEDS: [f64; 8] = [209.4, 330.9, 0.0, -50.0, 81.2, 128.7, 95.3, 7.0];

/// Times over 0–3 000 s in a scrambled order, some a few microseconds apart as a step's stages
/// are, some far apart.
fn scrambled_times() -> Vec<f64> {
    let mut times = Vec::new();
    let mut u = 0.123_456_789_f64;
    for k in 0..20_000 {
        u = (u * 997.0 + 0.618_033_988_7).fract();
        let base = if k % 3 == 0 { 3000.0 * u } else { 4.0 * u };
        times.extend([base, base + 1.7e-5, base + 8.5e-5]);
    }
    times
}

#[test]
fn the_phase_table_agrees_with_libm_and_depends_on_the_time_alone() {
    let table = PhaseTable::new(SPEEDS);
    let times = scrambled_times();
    let mut worst: f64 = 0.0;
    let mut first = Vec::new();
    for &t in &times {
        let (sin, cos) = table.at(t);
        for (l, w) in SPEEDS.iter().enumerate() {
            let angle = w * t;
            let (s0, c0) = angle.sin_cos();
            // Both round the angle ω t (to an ulp of up to 1e6 rad, 1.2e-10), each its own way.
            let allowed = 1e-15 + 4.0 * angle.abs() * f64::EPSILON;
            worst = worst.max(((sin[l] - s0).abs()).max((cos[l] - c0).abs()) / allowed);
        }
        first.push((sin, cos));
    }
    assert!(worst <= 1.0, "worst difference {worst} times the allowance");
    // Asked again in the opposite order, from a fresh table and from the used one, every value
    // is the same to the last bit.
    for table in [PhaseTable::new(SPEEDS), table] {
        for (t, want) in times.iter().zip(&first).rev() {
            assert_eq!(table.at(*t), *want, "at t = {t}");
        }
    }
}
