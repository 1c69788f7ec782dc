//! `sin_cos` for the right-hand side's phase angles: the same polynomials as fdlibm's kernels
//! on [−π/4, π/4] after a three-part Cody–Waite reduction by π/2, inlined and without libm's
//! call and dispatch. Within 1e-15 of `f64::sin_cos` (absolute) for |x| < 2^20 rad, the range
//! every phase ω t stays in (330 rad/s for 3 000 s); larger angles go to `f64::sin_cos`.

const PIO2_1: f64 = 1.570_796_326_734_125_6; // first 33 bits of π/2
const PIO2_2: f64 = 6.077_100_506_303_966e-11; // next 33 bits
const PIO2_3: f64 = 2.022_266_248_711_166_5e-21; // next 33 bits
const REDUCIBLE: f64 = 1_048_576.0; // 2^20: n·PIO2_1 stays exact below it

/// (sin x, cos x).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() >= REDUCIBLE {
        return x.sin_cos();
    }
    reduced(x)
}

/// (sin, cos) of `N` angles at once, branch-free, so that the compiler keeps them in vector
/// registers: the right-hand side's phases (rotors and cages) go through it together, eight
/// at a time, two independent chains in flight.
#[inline(always)]
pub fn sin_cos_lanes<const N: usize>(x: [f64; N]) -> ([f64; N], [f64; N]) {
    if x.iter().any(|v| v.abs() >= REDUCIBLE) {
        let pairs = x.map(f64::sin_cos);
        return (pairs.map(|p| p.0), pairs.map(|p| p.1));
    }
    let mut sin = [0.0; N];
    let mut cos = [0.0; N];
    for l in 0..N {
        (sin[l], cos[l]) = reduced(x[l]);
    }
    (sin, cos)
}

/// (sin x, cos x) for |x| < 2^20, without a branch on the quadrant: the quadrant m = n mod 4
/// swaps the kernel's pair (m odd) and sets the signs (m ≥ 2 for sin, m = 1 or 2 for cos).
/// m is found in floating point (n is an exact integer there), so four lanes stay in one
/// register: AVX2 has no conversion of doubles to 64-bit integers.
#[inline(always)]
fn reduced(x: f64) -> (f64, f64) {
    let n = (x * std::f64::consts::FRAC_2_PI).round();
    let r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_3;
    let (s, c) = kernel(r);
    let m = n - 4.0 * (0.25 * n).floor();
    let odd = m == 1.0 || m == 3.0;
    let (sin_base, cos_base) = if odd { (c, s) } else { (s, c) };
    let sin_sign = if m >= 2.0 { -1.0 } else { 1.0 };
    let cos_sign = if m == 1.0 || m == 2.0 { -1.0 } else { 1.0 };
    (sin_sign * sin_base, cos_sign * cos_base)
}

/// (sin r, cos r) for |r| ≤ π/4 (fdlibm's __kernel_sin and __kernel_cos coefficients).
#[inline(always)]
fn kernel(r: f64) -> (f64, f64) {
    let z = r * r;
    let sin_poly = -1.666_666_666_666_663_2e-1
        + z * (8.333_333_333_322_49e-3
            + z * (-1.984_126_982_985_795e-4
                + z * (2.755_731_370_707_007e-6
                    + z * (-2.505_076_025_340_686_3e-8 + z * 1.589_690_995_211_55e-10))));
    let cos_poly = 4.166_666_666_666_66e-2
        + z * (-1.388_888_888_887_411e-3
            + z * (2.480_158_728_947_673e-5
                + z * (-2.755_731_435_139_066_3e-7
                    + z * (2.087_572_321_298_175e-9 + z * -1.135_964_755_778_819_5e-11))));
    (r + r * z * sin_poly, 1.0 - 0.5 * z + z * z * cos_poly)
}
