//! `sin_cos` for the right-hand side's phase angles: the same polynomials as fdlibm's kernels
//! on [−π/4, π/4] after a three-part Cody–Waite reduction by π/2, inlined and without libm's
//! call and dispatch. Within 1e-15 of `f64::sin_cos` (absolute) for |x| < 2^20 rad, the range
//! every phase ω t stays in (330 rad/s for 3 000 s); larger angles go to `f64::sin_cos`.
//! [`PhaseTable`] gives the phases of fixed speeds at times close together for a fraction of
//! that cost.

use std::cell::Cell;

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

/// Largest angle, rad, that [`PhaseTable`] turns a reference phase by: its polynomials are
/// exact to double precision up to it (the first terms left out are x¹¹/11! ≈ 2.5e-19 and
/// x¹²/12! ≈ 2e-21 at 0.1).
const LARGEST_TURN: f64 = 0.1;

/// (sin, cos) of the phases ω_l t of fixed angular speeds, `N` at a time, as the right-hand
/// side asks for them: at times close to each other, step after step. Time is cut into cells
/// short enough that no phase turns by more than `LARGEST_TURN` within one; the phases at a
/// cell's start come from [`sin_cos_lanes`] and are kept, and a time inside the cell turns them
/// by ω_l (t − t_cell) through short polynomials. The value is a function of t alone (the
/// cell's start is), whatever was asked before; the kept cell only saves work.
#[derive(Debug, Clone)]
pub struct PhaseTable<const N: usize> {
    speeds: [f64; N],
    /// Length of a cell, s.
    cell: f64,
    /// The cell last asked for, by index, and the phases at its start.
    kept: Cell<f64>,
    kept_sin: Cell<[f64; N]>,
    kept_cos: Cell<[f64; N]>,
}

impl<const N: usize> PhaseTable<N> {
    /// A table for angular speeds `speeds`, rad/s.
    pub fn new(speeds: [f64; N]) -> Self {
        let fastest = speeds.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
        let cell = if fastest > 0.0 {
            LARGEST_TURN / fastest
        } else {
            1.0
        };
        Self {
            speeds,
            cell,
            kept: Cell::new(f64::NAN),
            kept_sin: Cell::new([0.0; N]),
            kept_cos: Cell::new([1.0; N]),
        }
    }

    /// (sin ω_l t, cos ω_l t) for every lane.
    #[inline(always)]
    pub fn at(&self, t: f64) -> ([f64; N], [f64; N]) {
        let index = (t / self.cell).floor();
        let start = index * self.cell;
        if index != self.kept.get() {
            let (sin, cos) = sin_cos_lanes(self.speeds.map(|w| w * start));
            self.kept_sin.set(sin);
            self.kept_cos.set(cos);
            self.kept.set(index);
        }
        let (sin0, cos0) = (self.kept_sin.get(), self.kept_cos.get());
        let dt = t - start;
        let mut sin = [0.0; N];
        let mut cos = [0.0; N];
        for l in 0..N {
            let (s, c) = small_turn(self.speeds[l] * dt);
            sin[l] = sin0[l] * c + cos0[l] * s;
            cos[l] = cos0[l] * c - sin0[l] * s;
        }
        (sin, cos)
    }
}

/// (sin x, cos x) for |x| ≤ [`LARGEST_TURN`] (a little beyond is as good), by their Taylor
/// series to x⁹ and x¹⁰.
#[inline(always)]
fn small_turn(x: f64) -> (f64, f64) {
    let z = x * x;
    let sin = x
        * (1.0
            + z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362_880.0)))));
    let cos = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0 + z * (1.0 / 40_320.0 + z * (-1.0 / 3_628_800.0)))));
    (sin, cos)
}
