//! A ridge-regularised logistic regression on standardised features, fitted by iteratively
//! reweighted least squares (Newton's method on the penalised log-likelihood).

use nalgebra::{DMatrix, DVector};

/// Penalty of the one-feature calibration fit (Platt scaling): light, only enough to keep
/// the slope finite when the cross-validated scores separate the classes.
pub const CALIBRATION_RIDGE: f64 = 0.1;
const ITERATIONS: usize = 30;

/// Per-feature mean and spread of a training set.
#[derive(Debug, Clone)]
pub struct Standardiser {
    mean: Vec<f64>,
    scale: Vec<f64>,
}

impl Standardiser {
    /// Fitted to `rows`; a feature that never varies gets a spread of 1e-3.
    pub fn fit(rows: &[&[f64]]) -> Self {
        Self::fit_with_floor(rows, 1e-3)
    }

    /// Fitted to `rows`, each spread at least `floor`.
    pub fn fit_with_floor(rows: &[&[f64]], floor: f64) -> Self {
        let dims = rows[0].len();
        let count = rows.len() as f64;
        let mean: Vec<f64> = (0..dims)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / count)
            .collect();
        let scale = (0..dims)
            .map(|j| {
                let var = rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / count;
                // A feature that never varies (a line always at the floor) carries nothing.
                var.sqrt().max(floor)
            })
            .collect();
        Self { mean, scale }
    }

    pub fn apply(&self, row: &[f64]) -> Vec<f64> {
        row.iter()
            .zip(self.mean.iter().zip(&self.scale))
            .map(|(x, (m, s))| (x - m) / s)
            .collect()
    }
}

/// A fitted classifier: log-odds = bias + weights · standardised features.
#[derive(Debug, Clone)]
pub struct Logistic {
    pub standardiser: Standardiser,
    pub weights: Vec<f64>,
    pub bias: f64,
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

impl Logistic {
    /// Fits rows (features) to labels (true: rub), each row weighted by `weights`, with
    /// penalty `ridge` on the squared weights of the standardised features.
    pub fn fit(rows: &[&[f64]], labels: &[bool], weights: &[f64], ridge: f64) -> Self {
        let standardiser = Standardiser::fit(rows);
        let dims = rows[0].len();
        let standardised: Vec<Vec<f64>> = rows.iter().map(|r| standardiser.apply(r)).collect();
        let x = DMatrix::from_fn(rows.len(), dims + 1, |i, j| {
            if j == dims { 1.0 } else { standardised[i][j] }
        });
        let mut beta = DVector::zeros(dims + 1);
        for _ in 0..ITERATIONS {
            let z = &x * &beta;
            let mut gradient = DVector::zeros(dims + 1);
            let mut hessian = DMatrix::zeros(dims + 1, dims + 1);
            for i in 0..rows.len() {
                let p = sigmoid(z[i]);
                let y = f64::from(u8::from(labels[i]));
                let row = x.row(i).transpose();
                gradient += &row * (weights[i] * (y - p));
                hessian += &row * row.transpose() * (weights[i] * p * (1.0 - p));
            }
            for j in 0..dims {
                gradient[j] -= ridge * beta[j];
                hessian[(j, j)] += ridge;
            }
            hessian[(dims, dims)] += 1e-9;
            let Some(step) = hessian.lu().solve(&gradient) else {
                break;
            };
            beta += &step;
            if step.amax() < 1e-10 {
                break;
            }
        }
        Self {
            standardiser,
            weights: beta.as_slice()[..dims].to_vec(),
            bias: beta[dims],
        }
    }

    /// Each standardised feature's share of the log-odds: weight × value.
    pub fn contributions(&self, row: &[f64]) -> Vec<f64> {
        self.standardiser
            .apply(row)
            .iter()
            .zip(&self.weights)
            .map(|(z, w)| z * w)
            .collect()
    }

    /// The log-odds that `row` is a rub.
    pub fn log_odds(&self, row: &[f64]) -> f64 {
        self.bias + self.contributions(row).iter().sum::<f64>()
    }
}

/// The upper tail of the standard normal distribution, P(Z > z).
pub fn normal_upper_tail(z: f64) -> f64 {
    0.5 * libm::erfc(z / std::f64::consts::SQRT_2)
}

/// The median of `values` (the upper one of an even count); NaN when there are none.
pub(super) fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}
