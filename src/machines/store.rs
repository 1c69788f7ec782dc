//! Machines and their measurements in the same store as the jobs: [`MachineStore`], and what
//! its two implementations (`sqlite.rs`, `postgres.rs`, on the stores of [`crate::store`])
//! share: versions as columns, readings as text, a verdict's figures.

use serde::{Deserialize, Serialize};

use super::Machine;
use super::measurement::{ReferenceMark, StoredMeasurement};
use crate::diagnosis::{DiagnosisReport, Reading};
use crate::store::StoreError;

/// A page of a machine's measurements: taken in `[since, until)`, newest first, at most
/// `limit`. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementQuery {
    pub since: Option<f64>,
    pub until: Option<f64>,
    pub limit: u64,
}

/// A measurement in a list: what it read, without its samples or report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct MeasurementSummary {
    pub id: String,
    pub sensor: String,
    /// When it was taken, s since the Unix epoch.
    pub taken_at: f64,
    /// `rub`, `marginal` or `healthy`.
    pub reading: Reading,
    /// The model-based probability that the machine is rubbing, 0 to 1.
    pub probability: Option<f64>,
    /// The estimated fraction of time in contact, 0 to 1 (0 when it reads healthy).
    pub contact_fraction: Option<f64>,
    /// Whether it is one of the machine's healthy references.
    pub reference: bool,
    /// Model basis: the verdict's score as a standard score, standard deviations of the
    /// family's healthy scores above their mean (what the sequential test reads).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standard_score: Option<f64>,
    /// Model basis: the speeds its population was simulated at (LP, HP), rpm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population_speeds_rpm: Option<[f64; 2]>,
}

impl MeasurementSummary {
    /// The measurement as a look of the sequential test: none for a reference, a verdict
    /// that is not model-based, or one that reads unlike the model (evidence of neither).
    pub fn look(&self) -> Option<crate::assessment::Look> {
        if self.reference || self.reading == Reading::UnlikeModel {
            return None;
        }
        Some(crate::assessment::Look {
            standard_score: self.standard_score?,
            speeds_rpm: self.population_speeds_rpm?,
        })
    }
}

/// Measurements a sensor's evidence over time looks back through for the latest operating
/// point's window.
pub const EVIDENCE_LOOKBACK: u64 = 50;

/// A sensor's evidence over time: the sequential test ([`crate::assessment::SequentialTest`])
/// over its latest measurements at the latest's operating point; none before the first
/// model-based measurement.
pub fn sensor_evidence(
    store: &dyn MachineStore,
    machine_id: &str,
    sensor: &str,
) -> Result<Option<crate::assessment::SequentialReading>, StoreError> {
    let points = store.trend(machine_id, sensor, EVIDENCE_LOOKBACK)?;
    Ok(evidence_of(&points))
}

/// The sequential test over a sensor's trend `points` (oldest first, the latest
/// [`EVIDENCE_LOOKBACK`] or more).
pub fn evidence_of(points: &[TrendPoint]) -> Option<crate::assessment::SequentialReading> {
    let looks: Vec<_> = points.iter().filter_map(MeasurementSummary::look).collect();
    crate::assessment::SequentialTest::shared().judge(&looks)
}

/// The standard score and population speeds from the report's figures as the stores read
/// them: the indicator, the rub and healthy thresholds, and the LP and HP speeds.
pub(crate) fn model_figures(figures: [Option<f64>; 5]) -> (Option<f64>, Option<[f64; 2]>) {
    let [indicator, rub, healthy, lp, hp] = figures;
    let score = indicator
        .zip(rub.zip(healthy))
        .and_then(|(i, (r, h))| crate::diagnosis::standard_score(i, r, h));
    (score, lp.zip(hp).map(|(lp, hp)| [lp, hp]))
}

/// One point of a sensor's health trend.
pub type TrendPoint = MeasurementSummary;

/// What a write conditional on a machine's version found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// Written: an update moved the machine to the next version; a delete removed it.
    Done,
    /// There is no such machine.
    Missing,
    /// The machine is no longer at the version the write named: nothing was written.
    Stale,
}

/// What [`MachineStore::add_measurement`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Added {
    /// The measurement is stored.
    Stored,
    /// Its machine is gone (deleted, or never there): nothing was stored.
    MachineGone,
    /// Its machine holds its limit of measurements already: nothing was stored.
    Full,
}

/// Persistence of machines and their measurements.
///
/// Every rule that concurrent requests could break is kept inside the store's write: the
/// version a change was read at, the number of machines, and that a measurement's machine
/// exists (a foreign key, with `ON DELETE CASCADE`).
pub trait MachineStore: Send + Sync {
    /// Adds a machine (at version 1) unless `max_machines` are stored already: false, and
    /// nothing written, then; the count and the insert are one transaction.
    /// [`StoreError::Conflict`] when its name is taken.
    fn create_machine(&self, machine: &Machine, max_machines: u64) -> Result<bool, StoreError>;
    /// Replaces a machine's spec and `updated_at` if it is still at `machine.version`, the
    /// version it was read at, which then goes one up; [`Written::Stale`] and nothing written
    /// if another write came first. [`StoreError::Conflict`] when its new name is taken.
    fn update_machine(&self, machine: &Machine) -> Result<Written, StoreError>;
    fn machine(&self, id: &str) -> Result<Option<Machine>, StoreError>;
    /// Every machine, by name.
    fn machines(&self) -> Result<Vec<Machine>, StoreError>;
    /// Removes a machine and all its measurements, if it is at `version` when one is given.
    fn delete_machine(&self, id: &str, version: Option<u64>) -> Result<Written, StoreError>;
    /// Adds a new measurement if its machine exists and holds fewer than `max_per_machine`
    /// measurements, both checked in the same transaction as the insert: nothing is written
    /// otherwise.
    fn add_measurement(
        &self,
        measurement: &StoredMeasurement,
        max_per_machine: u64,
    ) -> Result<Added, StoreError>;
    /// Replaces a stored measurement's report and the references it was judged with (nothing
    /// else of it); false when it is gone.
    fn update_report(&self, measurement: &StoredMeasurement) -> Result<bool, StoreError>;
    /// Sets or clears a stored measurement's reference mark (nothing else of it); false when
    /// it is gone.
    fn set_reference(
        &self,
        machine_id: &str,
        id: &str,
        mark: Option<&ReferenceMark>,
    ) -> Result<bool, StoreError>;
    fn measurement(
        &self,
        machine_id: &str,
        id: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError>;
    /// A page of a machine's measurements, newest first.
    fn measurements(
        &self,
        machine_id: &str,
        query: &MeasurementQuery,
    ) -> Result<Vec<MeasurementSummary>, StoreError>;
    /// The marked references of one sensor, with their samples.
    fn references(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Vec<StoredMeasurement>, StoreError>;
    /// The newest `limit` measurements of one sensor, oldest first.
    fn trend(
        &self,
        machine_id: &str,
        sensor: &str,
        limit: u64,
    ) -> Result<Vec<TrendPoint>, StoreError>;
    /// The newest measurement of one sensor, without its samples.
    fn latest(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError>;
    /// The newest run-up measurement (one whose report has `runup`) of one sensor, without
    /// its samples.
    fn latest_runup(
        &self,
        machine_id: &str,
        sensor: &str,
    ) -> Result<Option<StoredMeasurement>, StoreError>;
    /// The newest measurement of every machine's every sensor, without samples, in one query
    /// (what `/metrics` exports).
    fn latest_everywhere(&self) -> Result<Vec<StoredMeasurement>, StoreError>;
    /// Drops the samples of measurements stored before `stored_before` (references keep
    /// theirs); returns how many.
    fn expire_samples(&self, stored_before: f64) -> Result<u64, StoreError>;
}

/// A version as the database's signed integer, and back.
pub(super) fn version_column(version: u64) -> i64 {
    i64::try_from(version).unwrap_or(i64::MAX)
}

pub(super) fn version_from(column: i64) -> u64 {
    u64::try_from(column).unwrap_or(0)
}

/// The probability and contact fraction a report's verdict gives.
pub fn verdict_figures(report: &DiagnosisReport) -> (Option<f64>, Option<f64>) {
    let verdict = &report.verdict;
    let contact = match (&verdict.estimate, verdict.reading) {
        (Some(estimate), _) => Some(estimate.contact_fraction.value),
        (None, Reading::Healthy) => Some(0.0),
        (None, _) => None,
    };
    (verdict.probability, contact)
}

pub(crate) fn reading_text(reading: Reading) -> &'static str {
    reading.as_str()
}

/// A stored reading back; anything else reads healthy, as [`reading_text`] never writes it.
pub(crate) fn reading_from_text(text: &str) -> Reading {
    match text {
        "rub" => Reading::Rub,
        "marginal" => Reading::Marginal,
        "unlike_model" => Reading::UnlikeModel,
        _ => Reading::Healthy,
    }
}
