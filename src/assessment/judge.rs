//! The classifier trained on a population, and the verdict it gives a measurement.
//!
//! - **Training**: every rig's healthy response is class 0; its rubbing response is class 1
//!   when the limiter was touched for at least [`MIN_CONTACT_FRACTION`] of the record (lighter
//!   grazes are left out of both classes). Features: [`super::FEATURE_LINES`] as log ratios.
//! - **Calibration**: 4-fold cross-validation over rigs (a rig's two responses stay in one
//!   fold) gives scores the classifier never saw; a normal fitted to the healthy rigs' scores
//!   gives the false-alarm rate of any score, and a one-feature logistic fit on them (Platt
//!   scaling) its probability.
//! - **Decision**: rub when the probability is at least [`RUB_PROBABILITY`] and the
//!   false-alarm rate at most [`MAX_FALSE_ALARM_RATE`]; healthy when the probability is at
//!   most [`HEALTHY_PROBABILITY`], or at most [`TYPICAL_HEALTHY_PROBABILITY`] with a
//!   false-alarm rate of at least [`TYPICAL_HEALTHY_RATE`] (it scores like a typical healthy
//!   rig); marginal otherwise, and
//!   whenever a measurement that does not read rub reads unlike every rig of the family.
//! - **Severity**: the rubbing rigs nearest the measurement in standardised line space give
//!   the contact fraction, clearance and peak normal force, median and range.

use super::classifier::{CALIBRATION_RIDGE, Logistic, RIDGE, normal_upper_tail};
use super::features::{FEATURE_LINES, FEATURES, HALF_ORDER_LINES, LineReading, line_frequency};
use super::population::Population;
use crate::diagnosis::{
    Basis, EVIDENCE_LINES, Evidence, Interval, PopulationSummary, Reading, RubEstimate, Verdict,
};
use crate::signal::{combination_label, half_order_label};

/// Least contact fraction of a rubbing simulation that counts as rub.
pub const MIN_CONTACT_FRACTION: f64 = 0.005;
/// Least probability of a rub verdict.
pub const RUB_PROBABILITY: f64 = 0.9;
/// Largest probability of a healthy verdict.
pub const HEALTHY_PROBABILITY: f64 = 0.1;
/// A measurement with a probability of rub under [`TYPICAL_HEALTHY_PROBABILITY`] that scores
/// like at least this share of the healthy rigs reads healthy: it is a typical healthy
/// machine of the family.
pub const TYPICAL_HEALTHY_RATE: f64 = 0.2;
/// See [`TYPICAL_HEALTHY_RATE`].
pub const TYPICAL_HEALTHY_PROBABILITY: f64 = 0.3;
/// Largest false-alarm rate of a rub verdict.
pub const MAX_FALSE_ALARM_RATE: f64 = 0.02;
/// Fewest rubbing rigs a classifier is trained on.
const MIN_RUBBING: usize = 4;
const FOLDS: usize = 4;
const NEIGHBOURS: usize = 5;
/// A standardised line further than this from every healthy rig's reads as out of family.
const OUT_OF_FAMILY: f64 = 6.0;

/// Why a measurement could not be assessed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AssessmentError {
    #[error("{field}: {reason}")]
    Machine { field: String, reason: String },
    #[error("{0}")]
    Simulation(#[from] crate::simulation::SimulationError),
    #[error("{0}")]
    Diagnosis(#[from] crate::diagnosis::DiagnosisError),
}

impl AssessmentError {
    /// The JSON path of the value that was rejected, when the error is about one.
    pub fn field(&self) -> Option<String> {
        match self {
            Self::Machine { field, .. } => Some(field.clone()),
            Self::Simulation(e) => e.field(),
            Self::Diagnosis(e) => Some(e.field().to_owned()),
        }
    }

    /// Whether the work stopped because it was cancelled.
    pub fn is_cancelled(&self) -> bool {
        matches!(self, Self::Simulation(e) if e.is_cancelled())
    }
}

/// A rubbing rig's response as the severity estimate wants it.
#[derive(Debug, Clone)]
struct RubCase {
    row: Vec<f64>,
    contact_fraction: f64,
    clearance: f64,
    max_normal_force: f64,
}

/// A classifier trained on one sensor of a population.
#[derive(Debug, Clone)]
pub struct Judge {
    classifier: Option<Logistic>,
    /// Cross-validated score to probability.
    calibration: Option<Logistic>,
    /// Cross-validated log-odds of the healthy rigs, mean and spread.
    healthy_scores: (f64, f64),
    healthy_rows: Vec<Vec<f64>>,
    rub_cases: Vec<RubCase>,
    /// Median log ratio of each feature line over the healthy rigs.
    healthy_median: Vec<f64>,
    summary: PopulationSummary,
}

fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Weighted mean and spread of `values` (weights `weights`).
fn mean_and_spread(values: &[f64], weights: &[f64]) -> (f64, f64) {
    let total = weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let mean = values.iter().zip(weights).map(|(x, w)| w * x).sum::<f64>() / total;
    let effective = effective_count(weights);
    let var = values
        .iter()
        .zip(weights)
        .map(|(x, w)| w * (x - mean).powi(2))
        .sum::<f64>()
        / total
        * effective
        / (effective - 1.0).max(1.0);
    // A spread below 0.25 log-odds would claim more than tens of rigs can show.
    (mean, var.sqrt().max(0.25))
}

/// The effective number (Σw)² / Σw² of weighted samples.
pub fn effective_count(weights: &[f64]) -> f64 {
    let sum: f64 = weights.iter().sum();
    let squares: f64 = weights.iter().map(|w| w * w).sum();
    if squares > 0.0 {
        sum * sum / squares
    } else {
        0.0
    }
}

/// Rows, labels and weights of the rigs whose index satisfies `keep`.
fn training_set<'r>(
    healthy: &'r [(usize, Vec<f64>)],
    rubbing: &'r [(usize, Vec<f64>)],
    rig_weights: &[f64],
    keep: impl Fn(usize) -> bool,
) -> (Vec<&'r [f64]>, Vec<bool>, Vec<f64>) {
    let mut rows: Vec<&[f64]> = Vec::new();
    let (mut labels, mut weights) = (Vec::new(), Vec::new());
    for (class, set) in [(false, healthy), (true, rubbing)] {
        for (i, row) in set.iter().filter(|(i, _)| keep(*i)) {
            rows.push(row);
            labels.push(class);
            weights.push(rig_weights[*i]);
        }
    }
    (rows, labels, weights)
}

impl Judge {
    /// Trains on sensor `sensor` (an index into the population's sensors).
    pub fn train(population: &Population, sensor: usize) -> Self {
        Self::train_weighted(population, sensor, &vec![1.0; population.rigs.len()])
    }

    /// Trains with each rig weighted by `rig_weights` (its likeness to the machine's
    /// references).
    pub fn train_weighted(population: &Population, sensor: usize, rig_weights: &[f64]) -> Self {
        // A rubbing rig that never touched in the record is a healthy one too.
        let healthy: Vec<(usize, Vec<f64>)> = population
            .rigs
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                let untouched = r.rubbing.contact_fraction == 0.0;
                std::iter::once(&r.healthy)
                    .chain(untouched.then_some(&r.rubbing))
                    .map(move |response| (i, response.readings[sensor].log_ratios.clone()))
            })
            .collect();
        let rubbing: Vec<(usize, Vec<f64>)> = population
            .rigs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.rubbing.contact_fraction >= MIN_CONTACT_FRACTION)
            .map(|(i, r)| (i, r.rubbing.readings[sensor].log_ratios.clone()))
            .collect();
        let rub_cases = rubbing
            .iter()
            .map(|(i, row)| {
                let rig = &population.rigs[*i];
                RubCase {
                    row: row.clone(),
                    contact_fraction: rig.rubbing.contact_fraction,
                    clearance: rig.rub_clearance,
                    max_normal_force: rig.rubbing.max_normal_force,
                }
            })
            .collect();
        let healthy_median = (0..FEATURES)
            .map(|j| median(healthy.iter().map(|(_, r)| r[j])))
            .collect();
        let mut judge = Self {
            classifier: None,
            calibration: None,
            healthy_scores: (0.0, 1.0),
            healthy_rows: healthy.iter().map(|(_, r)| r.clone()).collect(),
            rub_cases,
            healthy_median,
            summary: PopulationSummary {
                rigs: population.rigs.len(),
                rubbing: rubbing.len(),
                min_contact_fraction: MIN_CONTACT_FRACTION,
                speeds_rpm: population.speeds_rpm,
                seed: population.settings.seed,
                node: population.sensors[sensor].node,
                detection_rate: 0.0,
                references: population.references.len(),
                effective_rigs: effective_count(rig_weights),
            },
        };
        if rubbing.len() >= MIN_RUBBING {
            judge.calibrate(&healthy, &rubbing, rig_weights);
        }
        judge
    }

    /// Fits the classifier, and from cross-validated scores the healthy score distribution
    /// and the detection rate.
    fn calibrate(
        &mut self,
        healthy: &[(usize, Vec<f64>)],
        rubbing: &[(usize, Vec<f64>)],
        rig_weights: &[f64],
    ) {
        // Cross-validated scores with their rigs' weights.
        let (mut healthy_cv, mut rub_cv) = (Vec::new(), Vec::new());
        for fold in 0..FOLDS {
            let (rows, labels, weights) =
                training_set(healthy, rubbing, rig_weights, |i| i % FOLDS != fold);
            if !labels.contains(&true) {
                continue;
            }
            let model = Logistic::fit(&rows, &labels, &weights, RIDGE);
            for (set, scores) in [(healthy, &mut healthy_cv), (rubbing, &mut rub_cv)] {
                for (i, row) in set.iter().filter(|(i, _)| i % FOLDS == fold) {
                    scores.push((model.log_odds(row), rig_weights[*i]));
                }
            }
        }
        let (rows, labels, weights) = training_set(healthy, rubbing, rig_weights, |_| true);
        self.classifier = Some(Logistic::fit(&rows, &labels, &weights, RIDGE));
        let (scores, weights): (Vec<f64>, Vec<f64>) = healthy_cv.iter().copied().unzip();
        self.healthy_scores = mean_and_spread(&scores, &weights);
        // Platt scaling: the probability of a score, fitted on scores the classifier never
        // saw, so that it means what it says.
        let cv: Vec<(f64, f64)> = healthy_cv.iter().chain(&rub_cv).copied().collect();
        let scores: Vec<[f64; 1]> = cv.iter().map(|&(s, _)| [s]).collect();
        let rows: Vec<&[f64]> = scores.iter().map(|s| s.as_slice()).collect();
        let labels: Vec<bool> = (0..scores.len()).map(|i| i >= healthy_cv.len()).collect();
        let weights: Vec<f64> = cv.iter().map(|&(_, w)| w).collect();
        self.calibration = Some(Logistic::fit(&rows, &labels, &weights, CALIBRATION_RIDGE));
        let total: f64 = rub_cv.iter().map(|&(_, w)| w).sum();
        let detected: f64 = rub_cv
            .iter()
            .filter(|&&(s, _)| self.reads_rub(s))
            .map(|&(_, w)| w)
            .sum();
        self.summary.detection_rate = detected / total.max(f64::MIN_POSITIVE);
    }

    /// The false-alarm rate of log-odds `score`: healthy rigs scoring at least as high.
    fn false_alarm_rate(&self, score: f64) -> f64 {
        let (mean, spread) = self.healthy_scores;
        normal_upper_tail((score - mean) / spread)
    }

    /// The calibrated probability that a rig scoring `score` rubs.
    fn probability(&self, score: f64) -> f64 {
        self.calibration
            .as_ref()
            .map_or_else(|| sigmoid(score), |c| sigmoid(c.log_odds(&[score])))
    }

    fn reads_rub(&self, score: f64) -> bool {
        self.probability(score) >= RUB_PROBABILITY
            && self.false_alarm_rate(score) <= MAX_FALSE_ALARM_RATE
    }

    /// The largest standardised distance of any line from the nearest healthy rig's.
    fn distance_from_family(&self, row: &[f64]) -> f64 {
        let scale = |j: usize| {
            let m = self.healthy_median[j];
            let spread = median(self.healthy_rows.iter().map(|r| (r[j] - m).abs()));
            spread.max(0.05)
        };
        (0..row.len())
            .map(|j| {
                let nearest = self
                    .healthy_rows
                    .iter()
                    .chain(self.rub_cases.iter().map(|c| &c.row))
                    .map(|r| (row[j] - r[j]).abs())
                    .fold(f64::INFINITY, f64::min);
                nearest / scale(j)
            })
            .fold(0.0, f64::max)
    }
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

impl Judge {
    /// The verdict on a measurement's line `reading` at speeds `n1_hz`, `n2_hz`; the
    /// signal-only `index` verdict lends its line ratios.
    pub fn verdict(
        &self,
        reading: &LineReading,
        n1_hz: f64,
        n2_hz: f64,
        index: &Verdict,
    ) -> Verdict {
        let row = &reading.log_ratios;
        let out_of_family = self.distance_from_family(row) > OUT_OF_FAMILY;
        let Some(classifier) = &self.classifier else {
            return self.without_rub_class(reading, n1_hz, n2_hz, index, out_of_family);
        };
        let score = classifier.log_odds(row);
        let probability = self.probability(score);
        let false_alarm_rate = self.false_alarm_rate(score);
        // A reading beyond every rig is no reason to doubt a rub (its lines grew further than
        // the population's), but it is to doubt a healthy reading.
        let rub_impact = self.reads_rub(score);
        let typical =
            probability <= TYPICAL_HEALTHY_PROBABILITY && false_alarm_rate >= TYPICAL_HEALTHY_RATE;
        let healthy = (probability <= HEALTHY_PROBABILITY || typical) && !out_of_family;
        let marginal = !rub_impact && !healthy;
        let reading_word = Reading::of(rub_impact, marginal);
        let contributions = classifier.contributions(row);
        let threshold = (RUB_PROBABILITY / (1.0 - RUB_PROBABILITY)).ln();
        Verdict {
            rub_impact,
            marginal,
            reading: reading_word,
            probability: Some(probability),
            false_alarm_rate: Some(false_alarm_rate),
            estimate: (reading_word != Reading::Healthy)
                .then(|| self.estimate(classifier, row))
                .flatten(),
            population: Some(self.summary.clone()),
            note: out_of_family.then(|| OUT_OF_FAMILY_NOTE.to_owned()),
            severity: score / threshold,
            basis: Basis::Model,
            indicator: score,
            threshold,
            evidence: self.evidence(reading, n1_hz, n2_hz, &contributions),
            ..index.clone()
        }
    }

    /// A verdict where no rig of the family rubbed at these speeds: healthy, unless the
    /// measurement reads unlike every rig.
    fn without_rub_class(
        &self,
        reading: &LineReading,
        n1_hz: f64,
        n2_hz: f64,
        index: &Verdict,
        out_of_family: bool,
    ) -> Verdict {
        let note = if out_of_family {
            format!("{NO_RUB_NOTE} {OUT_OF_FAMILY_NOTE}")
        } else {
            NO_RUB_NOTE.to_owned()
        };
        let deviations: Vec<f64> = reading
            .log_ratios
            .iter()
            .zip(&self.healthy_median)
            .map(|(x, m)| x - m)
            .collect();
        Verdict {
            rub_impact: false,
            marginal: out_of_family,
            reading: Reading::of(false, out_of_family),
            probability: None,
            false_alarm_rate: None,
            estimate: None,
            population: Some(self.summary.clone()),
            note: Some(note),
            severity: 0.0,
            basis: Basis::Model,
            indicator: 0.0,
            threshold: (RUB_PROBABILITY / (1.0 - RUB_PROBABILITY)).ln(),
            evidence: self.evidence(reading, n1_hz, n2_hz, &deviations),
            ..index.clone()
        }
    }

    /// The lines with the largest share of the decision, strongest first.
    fn evidence(
        &self,
        reading: &LineReading,
        n1_hz: f64,
        n2_hz: f64,
        weights: &[f64],
    ) -> Vec<Evidence> {
        let lines = FEATURE_LINES.len() + HALF_ORDER_LINES.len();
        let mut order: Vec<usize> = (0..lines).collect();
        order.sort_by(|&a, &b| weights[b].abs().total_cmp(&weights[a].abs()));
        order
            .into_iter()
            .take(EVIDENCE_LINES)
            .map(|j| {
                let (half, (m, n)) = match FEATURE_LINES.get(j) {
                    Some(&line) => (false, line),
                    None => (true, HALF_ORDER_LINES[j - FEATURE_LINES.len()]),
                };
                let frequency = line_frequency((m, n), n1_hz, n2_hz);
                Evidence {
                    label: if half {
                        half_order_label(m, n)
                    } else {
                        combination_label(m, n)
                    },
                    m,
                    n,
                    order_denominator: half.then_some(2),
                    frequency_hz: if half { 0.5 * frequency } else { frequency },
                    amplitude: reading.fundamental * 10f64.powf(reading.log_ratios[j]),
                    baseline_amplitude: Some(
                        reading.fundamental * 10f64.powf(self.healthy_median[j]),
                    ),
                    log_odds: Some(weights[j]),
                }
            })
            .collect()
    }

    /// The rub's severity from the rubbing rigs nearest `row`.
    fn estimate(&self, classifier: &Logistic, row: &[f64]) -> Option<RubEstimate> {
        let z = classifier.standardiser.apply(row);
        let mut near: Vec<(f64, &RubCase)> = self
            .rub_cases
            .iter()
            .map(|c| {
                let zc = classifier.standardiser.apply(&c.row);
                let d = z.iter().zip(&zc).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
                (d, c)
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        near.truncate(NEIGHBOURS);
        if near.is_empty() {
            return None;
        }
        let interval = |value: &dyn Fn(&RubCase) -> f64| {
            let values: Vec<f64> = near.iter().map(|(_, c)| value(c)).collect();
            Interval {
                value: median(values.iter().copied()),
                low: values.iter().copied().fold(f64::INFINITY, f64::min),
                high: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        };
        Some(RubEstimate {
            contact_fraction: interval(&|c| c.contact_fraction),
            clearance_m: interval(&|c| c.clearance),
            max_normal_force_n: interval(&|c| c.max_normal_force),
            neighbours: near.len(),
        })
    }
}

const OUT_OF_FAMILY_NOTE: &str = "The measurement reads unlike every simulated rig of the machine's family: the model or its declared uncertainty may not fit this machine.";
const NO_RUB_NOTE: &str = "No rig of the machine's family touches its rub limiter at these speeds, so the model gives no rub class to compare with.";

/// Assesses a measurement's `spectrum` at speeds `n1_hz`, `n2_hz` against a population
/// already simulated, at sensor index `sensor`; `index` is the signal-only verdict.
/// `references` are the machine's healthy references read at the population's reference
/// points, in order: the rigs that read like them weigh more.
pub fn assess(
    population: &Population,
    sensor: usize,
    spectrum: &crate::signal::Spectrum,
    index: &Verdict,
    references: &[LineReading],
) -> Verdict {
    let speeds_hz = population.speeds_rpm.map(|rpm| rpm / 60.0);
    assess_at(population, sensor, spectrum, index, references, speeds_hz)
}

/// As [`assess`], with the measurement's lines read at `speeds_hz` (N1, N2) rather than at
/// the population's speeds.
pub fn assess_at(
    population: &Population,
    sensor: usize,
    spectrum: &crate::signal::Spectrum,
    index: &Verdict,
    references: &[LineReading],
    [n1_hz, n2_hz]: [f64; 2],
) -> Verdict {
    let reading = LineReading::of(spectrum, n1_hz, n2_hz);
    let weights = super::references::rig_weights(population, sensor, references);
    Judge::train_weighted(population, sensor, &weights).verdict(&reading, n1_hz, n2_hz, index)
}
