//! Synthetic signals for the tests: sums of tones with seeded Gaussian noise.

/// A small seeded generator (SplitMix64) with Box–Muller normals: the same noise every run.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(f64::MIN_POSITIVE);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// `count` samples at `rate` of Σ a cos(2π f t + φ_k) plus noise of standard deviation `sigma`.
pub fn tones(rate: f64, count: usize, lines: &[(f64, f64)], sigma: f64, seed: u64) -> Vec<f64> {
    let mut noise = Noise::new(seed);
    (0..count)
        .map(|n| {
            let t = n as f64 / rate;
            lines
                .iter()
                .enumerate()
                .map(|(k, (f, a))| a * (std::f64::consts::TAU * f * t + 0.7 * k as f64).cos())
                .sum::<f64>()
                + sigma * noise.normal()
        })
        .collect()
}
