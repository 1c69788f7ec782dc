//! A support vector machine with a Gaussian (RBF) kernel on standardised features, fitted by
//! sequential minimal optimisation with second-order working-set selection (Fan, Chen and Lin
//! 2005, the method of LIBSVM), each row's box bound scaled by its weight.
//!
//! A healthy rig's lines move with its 12 uncertain parameters along a curved set, and a rub
//! adds to them differently in different parts of it: a linear score draws one plane through
//! that, a Gaussian kernel follows it (docs/validation.md, "The classifier").

use super::classifier::Standardiser;

/// Bound on the dual variables of a row of weight 1 (LIBSVM's `C`). Over C 1–10 and γ ×
/// features 0.5–2 the held-out detection stayed within 6 points, always above the logistic's
/// (docs/validation.md, "The classifier"); 3 is in the middle of that range.
pub const COST: f64 = 3.0;
/// The kernel's width: γ = `GAMMA_SCALE` / features on standardised features (LIBSVM's and
/// scikit-learn's default, 1 / (features × variance), with unit variance).
pub const GAMMA_SCALE: f64 = 1.0;
/// Stopping tolerance on the largest violation of the optimality conditions (LIBSVM's).
pub const TOLERANCE: f64 = 1e-3;
/// The least spread a feature is standardised by: 0.05 decades of a level (12% in amplitude),
/// or a twentieth of a full-strength biphase vector. A feature the family hardly moves (the
/// biphase of a line that stands in the noise at nearly every rig) would otherwise be divided
/// by a spread far below what the measurement's own noise moves it, and a record that lifts
/// that line a little would stand ten spreads from every rig in it, more than all its other
/// features together in a wide channel set. In the quick fleet's populations no level but a
/// line the resolution limit leaves unread has a spread below it (docs/validation.md, "The
/// biphase").
pub const SPREAD_FLOOR: f64 = 0.05;
/// A floor on the curvature of a pair's step, for a kernel matrix that is not strictly positive.
const TAU: f64 = 1e-12;

/// A fitted kernel classifier: score = Σ cᵢ K(zᵢ, z) − ρ on standardised features z.
#[derive(Debug, Clone)]
pub struct KernelClassifier {
    /// Per-feature mean and spread of the training rows.
    pub(super) standardiser: Standardiser,
    gamma: f64,
    /// Each standardised feature's least and greatest value over the training rows: a row
    /// is scored with its features clamped to them ([`KernelClassifier::score`]).
    range: Vec<(f64, f64)>,
    /// The support vectors, standardised.
    support: Vec<Vec<f64>>,
    /// αᵢ yᵢ of each support vector.
    coefficients: Vec<f64>,
    /// Each support vector's row in the training set.
    rows: Vec<usize>,
    rho: f64,
}

/// The dual problem: min ½ αᵀQα − Σα, 0 ≤ αᵢ ≤ Cᵢ, Σ yᵢαᵢ = 0, Qᵢⱼ = yᵢyⱼKᵢⱼ.
struct Dual {
    kernel: Vec<f64>,
    n: usize,
    y: Vec<f64>,
    bound: Vec<f64>,
    alpha: Vec<f64>,
    /// ∂/∂α of the objective: Qα − 1.
    gradient: Vec<f64>,
}

impl Dual {
    fn k(&self, i: usize, j: usize) -> f64 {
        self.kernel[i * self.n + j]
    }

    fn in_up(&self, t: usize) -> bool {
        if self.y[t] > 0.0 {
            self.alpha[t] < self.bound[t]
        } else {
            self.alpha[t] > 0.0
        }
    }

    fn in_low(&self, t: usize) -> bool {
        if self.y[t] > 0.0 {
            self.alpha[t] > 0.0
        } else {
            self.alpha[t] < self.bound[t]
        }
    }

    /// The most violating pair by the second-order rule, or none when the largest violation
    /// is within [`TOLERANCE`].
    fn working_set(&self) -> Option<(usize, usize)> {
        let (mut i, mut g_max) = (None, f64::NEG_INFINITY);
        for t in (0..self.n).filter(|&t| self.in_up(t)) {
            let v = -self.y[t] * self.gradient[t];
            if v >= g_max {
                (i, g_max) = (Some(t), v);
            }
        }
        let i = i?;
        let (mut j, mut best, mut g_min) = (None, f64::INFINITY, f64::INFINITY);
        for t in (0..self.n).filter(|&t| self.in_low(t)) {
            let v = -self.y[t] * self.gradient[t];
            g_min = g_min.min(v);
            let b = g_max - v;
            if b > 0.0 {
                let a = (self.k(i, i) + self.k(t, t) - 2.0 * self.k(i, t)).max(TAU);
                let objective = -b * b / a;
                if objective <= best {
                    (j, best) = (Some(t), objective);
                }
            }
        }
        (g_max - g_min >= TOLERANCE).then_some(())?;
        j.map(|j| (i, j))
    }

    /// The analytic step on the pair (i, j), clipped to the box (LIBSVM's update).
    fn step(&mut self, i: usize, j: usize) {
        let (ci, cj) = (self.bound[i], self.bound[j]);
        let (old_i, old_j) = (self.alpha[i], self.alpha[j]);
        let quad = (self.k(i, i) + self.k(j, j) - 2.0 * self.k(i, j)).max(TAU);
        let (gi, gj) = (self.gradient[i], self.gradient[j]);
        let (mut ai, mut aj) = (old_i, old_j);
        if self.y[i] != self.y[j] {
            let delta = (-gi - gj) / quad;
            let diff = ai - aj;
            ai += delta;
            aj += delta;
            if diff > 0.0 && aj < 0.0 {
                (aj, ai) = (0.0, diff);
            } else if diff <= 0.0 && ai < 0.0 {
                (ai, aj) = (0.0, -diff);
            }
            if diff > ci - cj && ai > ci {
                (ai, aj) = (ci, ci - diff);
            } else if diff <= ci - cj && aj > cj {
                (aj, ai) = (cj, cj + diff);
            }
        } else {
            let delta = (gi - gj) / quad;
            let sum = ai + aj;
            ai -= delta;
            aj += delta;
            if sum > ci && ai > ci {
                (ai, aj) = (ci, sum - ci);
            } else if sum <= ci && aj < 0.0 {
                (aj, ai) = (0.0, sum);
            }
            if sum > cj && aj > cj {
                (aj, ai) = (cj, sum - cj);
            } else if sum <= cj && ai < 0.0 {
                (ai, aj) = (0.0, sum);
            }
        }
        (self.alpha[i], self.alpha[j]) = (ai, aj);
        let (di, dj) = (ai - old_i, aj - old_j);
        for t in 0..self.n {
            let q_ti = self.y[t] * self.y[i] * self.k(t, i);
            let q_tj = self.y[t] * self.y[j] * self.k(t, j);
            self.gradient[t] += q_ti * di + q_tj * dj;
        }
    }

    /// ρ: the mean of yᵢ∇ᵢ over the free rows, or the middle of its feasible range when none
    /// is free.
    fn rho(&self) -> f64 {
        let (mut upper, mut lower) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut free, mut sum) = (0usize, 0.0);
        for t in 0..self.n {
            let yg = self.y[t] * self.gradient[t];
            let at_upper = self.alpha[t] >= self.bound[t];
            let at_lower = self.alpha[t] <= 0.0;
            match (at_upper, at_lower, self.y[t] > 0.0) {
                (true, _, false) | (false, true, true) => upper = upper.min(yg),
                (true, _, true) | (false, true, false) => lower = lower.max(yg),
                (false, false, _) => {
                    free += 1;
                    sum += yg;
                }
            }
        }
        if free > 0 {
            sum / free as f64
        } else {
            0.5 * (upper + lower)
        }
    }
}

fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

impl KernelClassifier {
    /// Fits `rows` to `labels` (true: rub), row i's dual bound [`COST`] × its weight over the
    /// mean weight, so that a row of twice the weight may pull twice as hard.
    pub fn fit(rows: &[&[f64]], labels: &[bool], weights: &[f64]) -> Self {
        let standardiser = Standardiser::fit_with_floor(rows, SPREAD_FLOOR);
        let z: Vec<Vec<f64>> = rows.iter().map(|r| standardiser.apply(r)).collect();
        let n = z.len();
        let dims = z.first().map_or(1, Vec::len).max(1);
        let gamma = GAMMA_SCALE / dims as f64;
        let mut kernel = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let k = (-gamma * squared_distance(&z[i], &z[j])).exp();
                kernel[i * n + j] = k;
                kernel[j * n + i] = k;
            }
        }
        let mean_weight = weights.iter().sum::<f64>() / n.max(1) as f64;
        let scale = if mean_weight > 0.0 {
            COST / mean_weight
        } else {
            COST
        };
        let mut dual = Dual {
            kernel,
            n,
            y: labels.iter().map(|&l| if l { 1.0 } else { -1.0 }).collect(),
            bound: weights.iter().map(|w| (w * scale).max(0.0)).collect(),
            alpha: vec![0.0; n],
            gradient: vec![-1.0; n],
        };
        for _ in 0..(1000 * n).max(10_000) {
            let Some((i, j)) = dual.working_set() else {
                break;
            };
            dual.step(i, j);
        }
        let rho = dual.rho();
        let rows: Vec<usize> = (0..n).filter(|&t| dual.alpha[t] > 0.0).collect();
        let range = (0..dims)
            .map(|j| {
                z.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                        (lo.min(r[j]), hi.max(r[j]))
                    })
            })
            .collect();
        Self {
            standardiser,
            range,
            gamma,
            support: rows.iter().map(|&t| z[t].clone()).collect(),
            coefficients: rows.iter().map(|&t| dual.alpha[t] * dual.y[t]).collect(),
            rows,
            rho,
        }
    }

    /// The score of `row`: positive on the rub side of the boundary, ±1 on the margins. Each
    /// feature is clamped to the training rows' range first. A Gaussian kernel's score falls
    /// to −ρ far from every row, so a rub whose lines outgrow every rubbing rig's would read
    /// less rub than a lighter one; clamped, it reads as the heaviest rigs do. (A record unlike
    /// the family in a way rubs do not explain is the family check's, not the score's.)
    pub fn score(&self, row: &[f64]) -> f64 {
        self.score_standardised(&self.standardised(row))
    }

    /// `row` standardised and clamped to the training rows' range.
    fn standardised(&self, row: &[f64]) -> Vec<f64> {
        let mut z = self.standardiser.apply(row);
        for (zj, &(lo, hi)) in z.iter_mut().zip(&self.range) {
            if lo <= hi {
                *zj = zj.clamp(lo, hi);
            }
        }
        z
    }

    fn score_standardised(&self, z: &[f64]) -> f64 {
        self.support
            .iter()
            .zip(&self.coefficients)
            .map(|(s, c)| c * (-self.gamma * squared_distance(s, z)).exp())
            .sum::<f64>()
            - self.rho
    }

    /// Each standardised feature's share of the score, to first order: the score's gradient
    /// times the feature's distance from the training rows' mean, so that the shares add up
    /// to about the score's rise from the mean row.
    pub fn contributions(&self, row: &[f64]) -> Vec<f64> {
        let z = self.standardised(row);
        let mut gradient = vec![0.0; z.len()];
        for (s, c) in self.support.iter().zip(&self.coefficients) {
            let k = c * (-self.gamma * squared_distance(s, &z)).exp();
            for (g, (zj, sj)) in gradient.iter_mut().zip(z.iter().zip(s)) {
                *g -= 2.0 * self.gamma * k * (zj - sj);
            }
        }
        gradient.iter().zip(&z).map(|(g, zj)| g * zj).collect()
    }

    /// The dual solution: each support vector's training row and αᵢ yᵢ (every other row has
    /// αᵢ = 0), for checking the optimality conditions.
    pub fn dual_coefficients(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.rows
            .iter()
            .copied()
            .zip(self.coefficients.iter().copied())
    }
}
