//! The phase sine and cosine against libm.

use rotordiag::model::trig::sin_cos;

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
