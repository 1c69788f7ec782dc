//! Evidence over time: a machine's successive measurements at one operating point judged
//! together, with a false-alarm rate stated for a number of healthy measurements.
//!
//! Each model-based verdict gives its score as a **standard score** z: how many standard
//! deviations of the family's healthy scores it sits above their mean
//! ([`crate::diagnosis::PopulationSummary::standard_score`]). A healthy machine's scores are
//! not independent draws: the machine sits somewhere in its family and stays there, so its z
//! is an offset b common to all its measurements plus a scatter e from one measurement to the
//! next (noise, speed jitter). With the scatter's share of the variance w² (the rest, 1 − w²,
//! is the offset's), the mean of the last j measurements has variance v_j = 1 − w² + w²/j
//! when the machine is healthy. Averaging removes the scatter, never the offset: repeated
//! measurements of a machine that reads high for its family do not make it rub.
//!
//! The test scans every run of the latest measurements (the last 1, 2, …, k of the window):
//! T_j = mean_j / √v_j, and reads
//! - **rub** when the largest T_j reaches the bound c, the (1 − α) quantile of that scan's
//!   maximum over a whole window of healthy measurements, simulated under the model above
//!   with w² estimated as here, and the largest over w² up to [`MAX_SCATTER_SHARE`] (so at
//!   most α of healthy machines raise it within `window` measurements); the run that reached
//!   it is the number of measurements it took;
//! - **healthy** when the mean of the whole window is below the single verdict's healthy bar
//!   (z = 1.645) and no run reaches c;
//! - **marginal** otherwise.
//!
//! w² is estimated from the window's own scatter, shrunk towards 0 (all offset, the
//! conservative end: no gain from averaging) by [`PRIOR_LOOKS`] pseudo-measurements.

use serde::{Deserialize, Serialize};

use crate::diagnosis::{Reading, Z_HEALTHY};
use crate::model::RigSampler;

/// The false-alarm rate over a window of healthy measurements.
pub const SEQUENTIAL_FALSE_ALARM_RATE: f64 = 0.01;
/// The most measurements judged together: the latest ones at the latest's operating point.
pub const SEQUENTIAL_WINDOW: usize = 10;
/// Two measurements share an operating point when both speeds agree within this fraction.
pub const OPERATING_POINT_TOLERANCE: f64 = 0.01;
/// Pseudo-measurements of no scatter that the scatter's estimate is shrunk with.
pub const PRIOR_LOOKS: f64 = 4.0;
/// Healthy windows simulated for the bound.
const BOUND_STREAMS: usize = 20_000;
/// The largest share of a healthy machine's score variance that changes from one measurement
/// to the next that the bound holds for: the preset's family measured again with fresh noise
/// and speeds 0.2% apart scatters by 0.01 to 0.18 (tests/it/diagnosis/sequential.rs).
pub const MAX_SCATTER_SHARE: f64 = 0.3;
/// Scatter shares tried for the bound, from 0 to [`MAX_SCATTER_SHARE`].
const SCATTER_STEPS: usize = 6;
const BOUND_SEED: u64 = 0x5e9_7e57;

/// One measurement in a machine's stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// Its model-based verdict's standard score.
    pub standard_score: f64,
    /// Its speeds (LP, HP), rpm.
    pub speeds_rpm: [f64; 2],
}

/// The sequential test: its settings and its rub bound, simulated once.
#[derive(Debug, Clone, PartialEq)]
pub struct SequentialTest {
    /// At most this share of healthy machines reads rub within `window` measurements.
    pub false_alarm_rate: f64,
    /// The most measurements judged together.
    pub window: usize,
    /// Relative speed difference within which measurements share an operating point.
    pub speed_tolerance: f64,
    /// The rub bound c on the scan statistic.
    pub bound: f64,
}

impl Default for SequentialTest {
    fn default() -> Self {
        Self::new(
            SEQUENTIAL_FALSE_ALARM_RATE,
            SEQUENTIAL_WINDOW,
            OPERATING_POINT_TOLERANCE,
        )
    }
}

/// What a machine's stream of measurements at one operating point reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SequentialReading {
    /// `rub`, `marginal` or `healthy`.
    pub reading: Reading,
    /// The measurements judged together: the latest ones at the latest's speeds, at most
    /// `window`.
    pub measurements: usize,
    /// How many of the latest measurements it took to decide: the run that reached the rub
    /// bound, or every measurement for healthy; none while marginal.
    pub decided_after: Option<usize>,
    /// The largest T_j over the runs of the latest measurements, in standard deviations.
    pub statistic: f64,
    /// The rub bound c on `statistic`.
    pub bound: f64,
    /// The mean standard score of all `measurements`.
    pub mean_score: f64,
    /// The estimated share of a healthy machine's score variance that changes from one
    /// measurement to the next (w²), 0 to 1.
    pub scatter_share: f64,
    /// At most this share of healthy machines reads rub within `window` measurements.
    pub false_alarm_rate: f64,
    /// The window, measurements.
    pub window: usize,
    /// The operating point judged (the latest measurement's), rpm.
    pub speeds_rpm: [f64; 2],
}

impl SequentialTest {
    /// The test with the default settings, simulated once per process.
    pub fn shared() -> &'static SequentialTest {
        static SHARED: std::sync::OnceLock<SequentialTest> = std::sync::OnceLock::new();
        SHARED.get_or_init(SequentialTest::default)
    }

    /// The test with these settings; its bound simulated here (some tens of milliseconds).
    pub fn new(false_alarm_rate: f64, window: usize, speed_tolerance: f64) -> Self {
        let window = window.max(1);
        Self {
            false_alarm_rate,
            window,
            speed_tolerance,
            bound: simulated_bound(false_alarm_rate, window),
        }
    }

    /// The stream `looks` (oldest first) judged at its latest operating point; none when it
    /// is empty.
    pub fn judge(&self, looks: &[Look]) -> Option<SequentialReading> {
        let latest = looks.last()?;
        let scores = self.window_scores(looks, latest.speeds_rpm);
        let scatter_share = scatter_share(&scores);
        let (statistic, run) = scan(&scores, scatter_share);
        let bound = self.bound;
        let mean_score = mean(&scores);
        let (reading, decided_after) = if statistic >= bound {
            (Reading::Rub, Some(run))
        } else if mean_score / run_spread(scatter_share, scores.len()) < Z_HEALTHY {
            (Reading::Healthy, Some(scores.len()))
        } else {
            (Reading::Marginal, None)
        };
        Some(SequentialReading {
            reading,
            measurements: scores.len(),
            decided_after,
            statistic,
            bound,
            mean_score,
            scatter_share,
            false_alarm_rate: self.false_alarm_rate,
            window: self.window,
            speeds_rpm: latest.speeds_rpm,
        })
    }

    /// The standard scores of the latest `window` looks at `speeds`, oldest first.
    fn window_scores(&self, looks: &[Look], speeds: [f64; 2]) -> Vec<f64> {
        let same_point = |look: &&Look| {
            (0..2).all(|i| {
                (look.speeds_rpm[i] - speeds[i]).abs() <= self.speed_tolerance * speeds[i].abs()
            })
        };
        let mut scores: Vec<f64> = looks
            .iter()
            .rev()
            .filter(same_point)
            .take(self.window)
            .map(|l| l.standard_score)
            .collect();
        scores.reverse();
        scores
    }
}

/// The (1 − α) quantile of the scan's maximum over `window` healthy measurements, the
/// largest over scatter shares up to [`MAX_SCATTER_SHARE`], by simulation of the score model
/// with the scatter estimated from each stream as [`SequentialTest::judge`] does (a fixed
/// seed: the same bound for the same settings).
fn simulated_bound(false_alarm_rate: f64, window: usize) -> f64 {
    let mut sampler = RigSampler::new(BOUND_SEED);
    let shares = (0..=SCATTER_STEPS).map(|i| MAX_SCATTER_SHARE * i as f64 / SCATTER_STEPS as f64);
    let quantile = |share: f64| {
        let (offset, scatter) = ((1.0 - share).sqrt(), share.sqrt());
        let mut maxima: Vec<f64> = (0..BOUND_STREAMS)
            .map(|_| {
                let b = offset * sampler.normal();
                let stream: Vec<f64> = (0..window)
                    .map(|_| b + scatter * sampler.normal())
                    .collect();
                (1..=window)
                    .map(|n| scan(&stream[..n], scatter_share(&stream[..n])).0)
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        maxima.sort_by(f64::total_cmp);
        let at = ((1.0 - false_alarm_rate) * BOUND_STREAMS as f64).ceil() as usize;
        maxima[at.clamp(1, BOUND_STREAMS) - 1]
    };
    shares.map(quantile).fold(f64::NEG_INFINITY, f64::max)
}

/// The largest T_j over the runs of the last j scores, and that j.
fn scan(scores: &[f64], scatter_share: f64) -> (f64, usize) {
    let mut best = (f64::NEG_INFINITY, 0);
    let mut sum = 0.0;
    for (i, score) in scores.iter().rev().enumerate() {
        let j = i + 1;
        sum += score;
        let t = sum / j as f64 / run_spread(scatter_share, j);
        if t > best.0 {
            best = (t, j);
        }
    }
    best
}

/// √v_j: the standard deviation of a healthy machine's mean of j scores.
fn run_spread(scatter_share: f64, j: usize) -> f64 {
    (1.0 - scatter_share + scatter_share / j.max(1) as f64).sqrt()
}

/// w²: the scores' sample variance shrunk towards 0 by [`PRIOR_LOOKS`], at most
/// [`MAX_SCATTER_SHARE`] (more would credit the average with more than the bound allows).
fn scatter_share(scores: &[f64]) -> f64 {
    if scores.len() < 2 {
        return 0.0;
    }
    let m = mean(scores);
    let squares: f64 = scores.iter().map(|s| (s - m).powi(2)).sum();
    (squares / (scores.len() as f64 - 1.0 + PRIOR_LOOKS)).min(MAX_SCATTER_SHARE)
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}
