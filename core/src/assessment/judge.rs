//! The classifier trained on a population, and the verdict it gives a measurement.
//!
//! - **Training**: every rig's healthy response is class 0; its rubbing response is class 1
//!   when the limiter was touched for at least [`MIN_CONTACT_FRACTION`] of the record (lighter
//!   grazes are left out of both classes). Features: the [`super::FEATURES`] of every
//!   sensor judged (levels and biphases, [`super::LineReading::features`]), side by side. The classifier is a support vector machine with a
//!   Gaussian kernel ([`super::KernelClassifier`]).
//! - **Calibration**: [`FOLDS`]-fold cross-validation over rigs (a rig's two responses stay in
//!   one fold) gives scores the classifier never saw. The false-alarm rate of a score is the
//!   larger of a fitted normal's tail and the healthy rigs' own share at or above it (the
//!   kernel's healthy scores bunch at the margin and trail upwards, a tail the normal alone
//!   makes too light), and a one-feature logistic fit on them (Platt scaling) gives its
//!   probability.
//! - **Decision**, from the healthy rigs' calibrated rates alone (a Neyman–Pearson test: the
//!   false-alarm rate fixed, the detection as high as the family allows): rub above the *rub
//!   threshold*, the score that at most [`MAX_FALSE_ALARM_RATE`] of healthy rigs exceed;
//!   healthy below the *healthy threshold*, the score that [`HEALTHY_MARGIN_RATE`] of them
//!   exceed; marginal between. The probability is reported, not decided on: it rests on the
//!   population's share of rubbing rigs, which is the declared family's, not the fleet's.
//!   A measurement unlike every rig of the family reads `unlike_model` ([`super::family`]).
//! - **Severity**: the rubbing rigs nearest the measurement in standardised line space give
//!   the contact fraction, clearance and peak normal force, median and range.

use super::classifier::{CALIBRATION_RIDGE, Logistic, median, normal_upper_tail};
use super::family::Family;
use super::features::{FEATURE_LINES, FEATURES, HALF_ORDER_LINES, LineReading, line_frequency};
use super::kernel::KernelClassifier;
use super::population::{Population, row_of};
use crate::diagnosis::{
    Basis, EVIDENCE_LINES, Evidence, Interval, PopulationSummary, Reading, RubEstimate,
    RubLocation, Verdict, Z_HEALTHY, Z_RUB,
};
use crate::signal::{combination_label, half_order_label};

/// Least contact fraction of a rubbing simulation that counts as rub.
pub const MIN_CONTACT_FRACTION: f64 = 0.005;
/// Largest false-alarm rate of a rub verdict.
pub const MAX_FALSE_ALARM_RATE: f64 = 0.01;
/// Share of healthy rigs scoring above the healthy threshold: at most this many healthy
/// records read marginal (or rub).
pub const HEALTHY_MARGIN_RATE: f64 = 0.05;
/// Fewest rubbing rigs a classifier is trained on.
const MIN_RUBBING: usize = 4;
/// Folds of the cross-validation.
pub const FOLDS: usize = 8;
const NEIGHBOURS: usize = 7;

/// Why a measurement could not be assessed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AssessmentError {
    /// The machine or the measurement does not allow a model-based verdict.
    #[error("{field}: {reason}")]
    Machine {
        /// JSON path of the value refused.
        field: String,
        /// Why, with the numbers.
        reason: String,
    },
    /// A rig's simulation failed or was cancelled.
    #[error("{0}")]
    Simulation(#[from] crate::simulation::SimulationError),
    /// The measurement's own diagnosis (speeds, spectrum) failed.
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
    touching_node: Option<u32>,
    contact_fraction: f64,
    clearance: f64,
    max_normal_force: f64,
}

/// A classifier trained on some sensors of a population.
#[derive(Debug, Clone)]
pub struct Judge {
    classifier: Option<KernelClassifier>,
    /// Cross-validated score to probability.
    calibration: Option<Logistic>,
    /// Cross-validated scores of the healthy rigs.
    healthy_scores: HealthyScores,
    rub_cases: Vec<RubCase>,
    /// Median log ratio of each feature over the healthy rigs.
    healthy_median: Vec<f64>,
    family: Family,
    summary: PopulationSummary,
}

/// The healthy rigs' cross-validated scores: a normal fitted to them, and the scores
/// themselves, so that a tail heavier than the normal's is not missed.
#[derive(Debug, Clone, Default)]
struct HealthyScores {
    mean: f64,
    spread: f64,
    /// (score, weight), highest score first; the weights sum to 1.
    descending: Vec<(f64, f64)>,
}

impl HealthyScores {
    /// Fitted to `scores` (score, weight).
    fn of(mut scores: Vec<(f64, f64)>) -> Self {
        let (values, weights): (Vec<f64>, Vec<f64>) = scores.iter().copied().unzip();
        let (mean, spread) = mean_and_spread(&values, &weights);
        let total = weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        scores.sort_by(|a, b| b.0.total_cmp(&a.0));
        let descending = scores.into_iter().map(|(s, w)| (s, w / total)).collect();
        Self {
            mean,
            spread,
            descending,
        }
    }

    /// The share of healthy rigs scoring at least `score`: the larger of the normal's tail
    /// and the rigs' own share.
    fn exceeding(&self, score: f64) -> f64 {
        let counted: f64 = self
            .descending
            .iter()
            .take_while(|(s, _)| *s >= score)
            .map(|(_, w)| w)
            .sum();
        normal_upper_tail((score - self.mean) / self.spread).max(counted)
    }

    /// The lowest score that at most `rate` of healthy rigs exceed, by both counts: the
    /// normal's quantile at standard score `z` (its upper tail `rate`), raised to the first
    /// rig's score above which the rigs' own share stays within `rate`.
    fn threshold(&self, z: f64, rate: f64) -> f64 {
        let normal = self.mean + z * self.spread;
        let mut above = 0.0;
        for &(score, weight) in &self.descending {
            above += weight;
            if above > rate {
                return normal.max(score);
            }
        }
        normal
    }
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
    // A spread below 0.25 would claim more than tens of rigs can show.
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

/// How the rigs of a population weigh in a verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct RigWeights {
    /// In the classifier's fit: each rig's importance weight against the declared family, so
    /// that the direction it learns rests on every rig the family has.
    pub fit: Vec<f64>,
    /// For this machine: in the healthy scores' distribution (so the thresholds), the
    /// probability and the detection rate. The importance weights again without references;
    /// with them, the twin's posterior weights, which narrow what healthy reads like here.
    pub machine: Vec<f64>,
}

impl RigWeights {
    /// The declared family's weights, for both.
    pub fn family(population: &Population) -> Self {
        let fit: Vec<f64> = population.rigs.iter().map(|r| r.prior_weight).collect();
        Self {
            machine: fit.clone(),
            fit,
        }
    }
}

/// One labelled row of the training set: the rig it came from and its features.
type Row = (usize, Vec<f64>);

/// Rows, labels and weights of the rigs whose index satisfies `keep`.
fn training_set<'r>(
    healthy: &'r [Row],
    rubbing: &'r [Row],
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

/// The fold of rig `i`: rigs are dealt round the folds in their order.
fn fold_of(i: usize) -> usize {
    i % FOLDS
}

impl Judge {
    /// Trains on sensor `sensor` (an index into the population's sensors), against the
    /// declared family.
    pub fn train(population: &Population, sensor: usize) -> Self {
        Self::train_weighted(population, &[sensor], &RigWeights::family(population))
    }

    /// Trains on `sensors` together, the rigs weighed by `weights`.
    pub fn train_weighted(
        population: &Population,
        sensors: &[usize],
        weights: &RigWeights,
    ) -> Self {
        // A rubbing rig that never touched in the record is a healthy one too.
        let healthy: Vec<Row> = population
            .rigs
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                let untouched = r.rubbing.contact_fraction == 0.0;
                std::iter::once(&r.healthy)
                    .chain(untouched.then_some(&r.rubbing))
                    .map(move |response| (i, row_of(response, sensors)))
            })
            .collect();
        let rubbing: Vec<Row> = population
            .rigs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.rubbing.contact_fraction >= MIN_CONTACT_FRACTION)
            .map(|(i, r)| (i, row_of(&r.rubbing, sensors)))
            .collect();
        let rub_cases = rubbing
            .iter()
            .map(|(i, row)| {
                let rig = &population.rigs[*i];
                RubCase {
                    row: row.clone(),
                    touching_node: rig.rubbing.touching_node,
                    contact_fraction: rig.rubbing.contact_fraction,
                    clearance: rig.rub_clearance,
                    max_normal_force: rig.rubbing.max_normal_force,
                }
            })
            .collect();
        let rubbing_rows: Vec<&[f64]> = rubbing.iter().map(|(_, row)| row.as_slice()).collect();
        let dims = FEATURES * sensors.len();
        let healthy_median = (0..dims)
            .map(|j| median(healthy.iter().map(|(_, r)| r[j])))
            .collect();
        let channels = sensors
            .iter()
            .map(|&s| population.sensors[s].to_string())
            .collect();
        let mut judge = Self {
            classifier: None,
            calibration: None,
            healthy_scores: HealthyScores::default(),
            rub_cases,
            healthy_median,
            family: Family::of(population, sensors, &rubbing_rows),
            summary: PopulationSummary {
                rigs: population.rigs.len(),
                rubbing: rubbing.len(),
                min_contact_fraction: MIN_CONTACT_FRACTION,
                speeds_rpm: population.speeds_rpm,
                seed: population.settings.seed,
                node: population.sensors[sensors[0]].node,
                detection_rate: 0.0,
                references: population.references.len(),
                effective_rigs: effective_count(&weights.machine),
                channels,
                rub_threshold: f64::INFINITY,
                healthy_threshold: f64::INFINITY,
                calibration: None,
                record_time: population.settings.record_time,
                record_basis: String::new(),
            },
        };
        if rubbing.len() >= MIN_RUBBING {
            judge.calibrate(&healthy, &rubbing, weights);
        }
        judge
    }

    /// Fits the classifier, and from cross-validated scores the healthy score distribution,
    /// the probability of a score, the thresholds and the detection rate.
    fn calibrate(&mut self, healthy: &[Row], rubbing: &[Row], weights: &RigWeights) {
        // Cross-validated scores with their rigs' weights for this machine.
        let (mut healthy_cv, mut rub_cv) = (Vec::new(), Vec::new());
        for fold in 0..FOLDS {
            let (rows, labels, fit) =
                training_set(healthy, rubbing, &weights.fit, |i| fold_of(i) != fold);
            if !labels.contains(&true) || !labels.contains(&false) {
                continue;
            }
            let model = KernelClassifier::fit(&rows, &labels, &fit);
            for (set, scores) in [(healthy, &mut healthy_cv), (rubbing, &mut rub_cv)] {
                for (i, row) in set.iter().filter(|(i, _)| fold_of(*i) == fold) {
                    scores.push((model.score(row), weights.machine[*i]));
                }
            }
        }
        let (rows, labels, weights) = training_set(healthy, rubbing, &weights.fit, |_| true);
        self.classifier = Some(KernelClassifier::fit(&rows, &labels, &weights));
        self.healthy_scores = HealthyScores::of(healthy_cv.clone());
        // Platt scaling: the probability of a score, fitted on scores the classifier never
        // saw, so that it means what it says.
        let cv: Vec<(f64, f64)> = healthy_cv.iter().chain(&rub_cv).copied().collect();
        let scores: Vec<[f64; 1]> = cv.iter().map(|&(s, _)| [s]).collect();
        let rows: Vec<&[f64]> = scores.iter().map(|s| s.as_slice()).collect();
        let labels: Vec<bool> = (0..scores.len()).map(|i| i >= healthy_cv.len()).collect();
        let weights: Vec<f64> = cv.iter().map(|&(_, w)| w).collect();
        self.calibration = Some(Logistic::fit(&rows, &labels, &weights, CALIBRATION_RIDGE));
        self.set_thresholds();
        let total: f64 = rub_cv.iter().map(|&(_, w)| w).sum();
        let detected: f64 = rub_cv
            .iter()
            .filter(|&&(s, _)| s >= self.summary.rub_threshold)
            .map(|&(_, w)| w)
            .sum();
        // 0 (never −0) when no rubbing rig was weighed.
        self.summary.detection_rate = if total > 0.0 { detected / total } else { 0.0 };
    }

    /// The rub and healthy thresholds from the healthy rigs' calibrated rates.
    fn set_thresholds(&mut self) {
        let healthy = &self.healthy_scores;
        self.summary.rub_threshold = healthy.threshold(Z_RUB, MAX_FALSE_ALARM_RATE);
        self.summary.healthy_threshold = healthy.threshold(Z_HEALTHY, HEALTHY_MARGIN_RATE);
    }

    /// The false-alarm rate of `score`: healthy rigs scoring at least as high.
    fn false_alarm_rate(&self, score: f64) -> f64 {
        self.healthy_scores.exceeding(score)
    }

    /// The calibrated probability that a rig scoring `score` rubs.
    fn probability(&self, score: f64) -> f64 {
        self.calibration
            .as_ref()
            .map_or_else(|| sigmoid(score), |c| sigmoid(c.log_odds(&[score])))
    }
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

impl Judge {
    /// The verdict on a measurement's line `readings` (one per judged sensor, in order) at
    /// speeds `n1_hz`, `n2_hz`; the signal-only `index` verdict lends its line ratios.
    pub fn verdict(
        &self,
        readings: &[&LineReading],
        [n1_hz, n2_hz]: [f64; 2],
        index: &Verdict,
    ) -> Verdict {
        let row: Vec<f64> = readings
            .iter()
            .flat_map(|r| r.features.iter().copied())
            .collect();
        let Some(classifier) = &self.classifier else {
            return self.without_rub_class(readings, &row, [n1_hz, n2_hz], index);
        };
        let score = classifier.score(&row);
        let probability = self.probability(score);
        let false_alarm_rate = self.false_alarm_rate(score);
        let reads_rub = score >= self.summary.rub_threshold;
        let unlike = self.family.unlike(readings, &row, reads_rub);
        let reading = match (&unlike, reads_rub) {
            (Some(_), _) => Reading::UnlikeModel,
            (None, true) => Reading::Rub,
            (None, false) if score < self.summary.healthy_threshold => Reading::Healthy,
            (None, false) => Reading::Marginal,
        };
        let contributions = classifier.contributions(&row);
        let threshold = self.summary.rub_threshold;
        let (estimate, location) = matches!(reading, Reading::Rub | Reading::Marginal)
            .then(|| self.estimate(classifier, &row))
            .flatten()
            .map_or((None, None), |(e, l)| (Some(e), l));
        Verdict {
            rub_impact: reading == Reading::Rub,
            marginal: reading == Reading::Marginal,
            reading,
            probability: Some(probability),
            false_alarm_rate: Some(false_alarm_rate),
            estimate,
            location,
            population: Some(self.summary.clone()),
            note: unlike,
            // The standard score over the rub threshold's: 1 at the rub threshold whatever the
            // sign of the kernel's scores, below 1 short of it.
            severity: self
                .summary
                .standard_score(score)
                .map_or(0.0, |z| z / Z_RUB),
            basis: Basis::Model,
            indicator: score,
            threshold,
            evidence: self.evidence(readings, [n1_hz, n2_hz], &contributions),
            ..index.clone()
        }
    }

    /// A verdict where no rig of the family rubbed at these speeds: healthy, unless the
    /// measurement reads unlike every rig.
    fn without_rub_class(
        &self,
        readings: &[&LineReading],
        row: &[f64],
        speeds_hz: [f64; 2],
        index: &Verdict,
    ) -> Verdict {
        let unlike = self.family.unlike(readings, row, false);
        let note = match &unlike {
            Some(why) => format!("{NO_RUB_NOTE} {why}"),
            None => NO_RUB_NOTE.to_owned(),
        };
        let deviations: Vec<f64> = row
            .iter()
            .zip(&self.healthy_median)
            .map(|(x, m)| x - m)
            .collect();
        let reading = if unlike.is_some() {
            Reading::UnlikeModel
        } else {
            Reading::Healthy
        };
        Verdict {
            rub_impact: false,
            marginal: false,
            reading,
            probability: None,
            false_alarm_rate: None,
            estimate: None,
            location: None,
            population: Some(self.summary.clone()),
            note: Some(note),
            severity: 0.0,
            basis: Basis::Model,
            indicator: 0.0,
            threshold: self.summary.rub_threshold,
            evidence: self.evidence(readings, speeds_hz, &deviations),
            ..index.clone()
        }
    }

    /// The lines with the largest share of the decision, strongest first.
    fn evidence(
        &self,
        readings: &[&LineReading],
        [n1_hz, n2_hz]: [f64; 2],
        weights: &[f64],
    ) -> Vec<Evidence> {
        let lines = FEATURE_LINES.len() + HALF_ORDER_LINES.len();
        let mut order: Vec<usize> = (0..weights.len())
            .filter(|j| j % FEATURES < lines)
            .collect();
        order.sort_by(|&a, &b| weights[b].abs().total_cmp(&weights[a].abs()));
        order
            .into_iter()
            .take(EVIDENCE_LINES)
            .map(|j| {
                let (sensor, line) = (j / FEATURES, j % FEATURES);
                let reading = readings[sensor];
                let (half, (m, n)) = match FEATURE_LINES.get(line) {
                    Some(&l) => (false, l),
                    None => (true, HALF_ORDER_LINES[line - FEATURE_LINES.len()]),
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
                    amplitude: reading.fundamental * 10f64.powf(reading.features[line]),
                    baseline_amplitude: Some(
                        reading.fundamental * 10f64.powf(self.healthy_median[j]),
                    ),
                    log_odds: Some(weights[j]),
                    channel: (self.summary.channels.len() > 1)
                        .then(|| self.summary.channels[sensor].clone()),
                }
            })
            .collect()
    }

    /// The rub's severity from the rubbing rigs nearest `row`.
    /// The rub's severity and location from the rubbing rigs nearest `row` in the
    /// classifier's standardised feature space.
    fn estimate(
        &self,
        classifier: &KernelClassifier,
        row: &[f64],
    ) -> Option<(RubEstimate, Option<RubLocation>)> {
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
        let estimate = RubEstimate {
            contact_fraction: interval(&|c| c.contact_fraction),
            clearance_m: interval(&|c| c.clearance),
            max_normal_force_n: interval(&|c| c.max_normal_force),
            neighbours: near.len(),
        };
        let nodes: Vec<u32> = near.iter().filter_map(|(_, c)| c.touching_node).collect();
        Some((estimate, location(&nodes)))
    }
}

/// The node most of `nodes` touched at, with its share; none when none touched.
fn location(nodes: &[u32]) -> Option<RubLocation> {
    let mut counts: Vec<(u32, usize)> = Vec::new();
    for &node in nodes {
        match counts.iter_mut().find(|(n, _)| *n == node) {
            Some((_, count)) => *count += 1,
            None => counts.push((node, 1)),
        }
    }
    let &(node, count) = counts.iter().max_by_key(|&&(_, count)| count)?;
    Some(RubLocation {
        node,
        share: count as f64 / nodes.len() as f64,
        neighbours: nodes.len(),
    })
}

const NO_RUB_NOTE: &str = "No rig of the machine's family touches its rub limiter at these speeds, so the model gives no rub class to compare with.";

/// Assesses a measurement's `readings` (one per sensor in `sensors`, indices into the
/// population's sensors) at speeds `speeds_hz` (N1, N2) against a population already
/// simulated, with rigs weighed by `weights`; `index` is the signal-only verdict.
pub fn assess(
    population: &Population,
    sensors: &[usize],
    readings: &[LineReading],
    index: &Verdict,
    weights: &RigWeights,
    speeds_hz: [f64; 2],
) -> Verdict {
    let refs: Vec<&LineReading> = readings.iter().collect();
    Judge::train_weighted(population, sensors, weights).verdict(&refs, speeds_hz, index)
}
