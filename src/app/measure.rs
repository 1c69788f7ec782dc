//! A machine's measurements: each diagnosed against the machine's model and its healthy
//! references at nearby speeds, and kept with its report; diagnosed again when the machine
//! or its references change; marked as, or unmarked from, the machine's healthy references.

use crate::assessment::{PopulationCache, PopulationSettings};
use crate::diagnosis::{DiagnosisReport, Reading};
use crate::machines::{
    Added, Machine, MachineStore, MeasurementInput, ReferenceMark, StoredMeasurement,
    diagnose_against_machine, rfc3339,
};
use crate::simulation::Progress;
use crate::store::now;

use super::AppError;

/// Above this probability of rub a record is more likely rubbing than not: no healthy
/// reference without force.
pub const MAX_REFERENCE_PROBABILITY: f64 = 0.5;

/// Longest reason a reference mark keeps, characters.
pub const MAX_REASON_LENGTH: usize = 500;

/// Where measurements are judged and kept: the store, the populations judged against lately,
/// and the population's settings (rigs, threads).
pub struct Bench<'a> {
    pub store: &'a dyn MachineStore,
    pub populations: &'a PopulationCache,
    pub settings: PopulationSettings,
    /// Measurements a machine keeps at most (`--max-measurements-per-machine`).
    pub max_measurements: u64,
}

/// A request to mark a measurement as a healthy reference.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkRequest {
    /// Why it is healthy.
    pub reason: String,
    /// Mark it even though it reads like rub.
    pub force: bool,
}

impl MarkRequest {
    /// A mark that says why it is healthy (a blank reason is refused).
    pub fn new(reason: String, force: bool) -> Result<Self, AppError> {
        if reason.trim().is_empty() {
            return Err(AppError::refused("reason", "say why it is healthy"));
        }
        Ok(Self { reason, force })
    }
}

/// A measurement as it arrives, its samples in metres, and whether to mark it a reference.
#[derive(Debug, Clone, PartialEq)]
pub struct NewMeasurement {
    pub input: MeasurementInput,
    pub mark: Option<MarkRequest>,
}

/// Whether a report reads too much like rub to be a healthy reference: a rub reading, or a
/// probability of rub above [`MAX_REFERENCE_PROBABILITY`] (a marginal reading can be a
/// healthy machine unlike its model, which is what a first reference teaches the verdict).
fn reads_rubbing(report: &DiagnosisReport) -> bool {
    matches!(report.verdict.reading, Reading::Rub | Reading::UnlikeModel)
        || report
            .verdict
            .probability
            .is_some_and(|p| p > MAX_REFERENCE_PROBABILITY)
}

/// A reference mark for `report`, refused when it reads like rub unless forced.
fn mark_for(report: &DiagnosisReport, request: MarkRequest) -> Result<ReferenceMark, AppError> {
    let rubbing = reads_rubbing(report);
    if rubbing && !request.force {
        return Err(AppError::TooLikeRub {
            reading: report.verdict.reading,
            probability: report.verdict.probability,
        });
    }
    if request.reason.chars().count() > MAX_REASON_LENGTH {
        return Err(AppError::refused(
            "reason",
            format!("at most {MAX_REASON_LENGTH} characters"),
        ));
    }
    Ok(ReferenceMark {
        reason: request.reason,
        marked_at: rfc3339(now()),
        forced: request.force && rubbing,
    })
}

impl Bench<'_> {
    /// Diagnoses `input` against `machine` with its references (never `excluding` itself):
    /// the report and the ids of the references used.
    fn judge(
        &self,
        machine: &Machine,
        input: &MeasurementInput,
        excluding: Option<&str>,
    ) -> Result<(DiagnosisReport, Vec<String>), AppError> {
        let references = self.store.references(&machine.id, &input.sensor)?;
        let cancel = std::sync::atomic::AtomicBool::new(false);
        let progress = Progress {
            report: &mut |_| {},
            cancel: &cancel,
        };
        Ok(diagnose_against_machine(
            machine,
            input,
            &references,
            excluding,
            self.settings.clone(),
            self.populations,
            progress,
        )?)
    }

    /// Diagnoses and stores a new measurement of `machine` as `id`, marked as a reference if
    /// asked and its report allows. Nothing is stored when it is refused, when the machine was
    /// deleted meanwhile, or when `commit` says no right before the write (the request that
    /// asked was abandoned: [`AppError::Abandoned`]).
    pub fn measure(
        &self,
        machine: &Machine,
        arrival: NewMeasurement,
        id: String,
        commit: &dyn Fn() -> bool,
    ) -> Result<StoredMeasurement, AppError> {
        let NewMeasurement { input, mark } = arrival;
        let (report, references_used) = self.judge(machine, &input, None)?;
        let reference = mark.map(|m| mark_for(&report, m)).transpose()?;
        let stored = StoredMeasurement {
            id,
            machine_id: machine.id.clone(),
            sensor: input.sensor,
            taken_at: input.taken_at,
            created_at: now(),
            sample_rate_hz: input.sample_rate_hz,
            n1_rpm: input.n1_rpm,
            n2_rpm: input.n2_rpm,
            sample_count: input.samples.len(),
            samples: Some(input.samples),
            report,
            reference,
            references_used,
        };
        if !commit() {
            return Err(AppError::Abandoned);
        }
        match self.store.add_measurement(&stored, self.max_measurements)? {
            Added::Stored => Ok(stored),
            Added::MachineGone => Err(AppError::NotFound(format!(
                "the machine {:?} was deleted while the measurement was diagnosed; nothing was stored",
                machine.id
            ))),
            Added::Full => Err(AppError::refused(
                "id",
                format!(
                    "the machine keeps at most {} measurements (--max-measurements-per-machine); nothing was stored",
                    self.max_measurements
                ),
            )),
        }
    }

    /// Diagnoses a stored measurement again, with the machine and its references as they
    /// are now (never itself), and stores its new report if `commit` says yes right before
    /// the write. A reference keeps its mark.
    pub fn rediagnose(
        &self,
        machine: &Machine,
        mut measurement: StoredMeasurement,
        commit: &dyn Fn() -> bool,
    ) -> Result<StoredMeasurement, AppError> {
        let input = MeasurementInput {
            sensor: measurement.sensor.clone(),
            samples: kept_samples(&measurement)?.to_vec(),
            sample_rate_hz: measurement.sample_rate_hz,
            n1_rpm: measurement.n1_rpm,
            n2_rpm: measurement.n2_rpm,
            taken_at: measurement.taken_at,
            // A run-up again, its speeds tracked from the spectrum (the tach channels are not
            // kept).
            runup: measurement.report.runup.is_some(),
            tach: None,
        };
        let (report, used) = self.judge(machine, &input, Some(&measurement.id))?;
        measurement.report = report;
        measurement.references_used = used;
        if !commit() {
            return Err(AppError::Abandoned);
        }
        if !self.store.update_report(&measurement)? {
            return Err(measurement_gone(&measurement.id));
        }
        Ok(measurement)
    }
}

/// A measurement's raw samples, while they are kept.
pub fn kept_samples(measurement: &StoredMeasurement) -> Result<&[f64], AppError> {
    measurement
        .samples
        .as_deref()
        .ok_or(AppError::SamplesExpired)
}

/// Marks a stored measurement as a healthy reference of its machine, refused when it reads
/// like rub unless forced, or when its raw samples are gone.
pub fn mark_reference(
    store: &dyn MachineStore,
    mut measurement: StoredMeasurement,
    request: MarkRequest,
) -> Result<StoredMeasurement, AppError> {
    kept_samples(&measurement)?;
    measurement.reference = Some(mark_for(&measurement.report, request)?);
    let (machine, id) = (&measurement.machine_id, &measurement.id);
    if !store.set_reference(machine, id, measurement.reference.as_ref())? {
        return Err(measurement_gone(id));
    }
    Ok(measurement)
}

/// Unmarks a reference: later diagnoses no longer use it.
pub fn unmark_reference(
    store: &dyn MachineStore,
    mut measurement: StoredMeasurement,
) -> Result<StoredMeasurement, AppError> {
    measurement.reference = None;
    if !store.set_reference(&measurement.machine_id, &measurement.id, None)? {
        return Err(measurement_gone(&measurement.id));
    }
    Ok(measurement)
}

/// A measurement that went (with its machine) while a request changed it.
fn measurement_gone(id: &str) -> AppError {
    AppError::NotFound(format!(
        "the measurement {id:?} was deleted, with its machine, while the request changed it"
    ))
}
