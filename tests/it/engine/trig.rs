//! The phase sine and cosine against libm.

use rotordiag::model::trig::{sin_cos, sin_cos_lanes};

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
