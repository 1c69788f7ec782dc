//! A measured signal diagnosed against its machine: the labelled spectrum as any diagnosis
//! gives it, and the verdict from a population of the machine's family simulated at the
//! measured speeds.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use super::features::LineReading;
use super::judge::{AssessmentError, assess_at};
use super::population::{Population, PopulationSettings, ReferencePoint};
use super::references::{MAX_REFERENCES, Reference, speed_offset_reason};
use crate::diagnosis::{DiagnosisOptions, DiagnosisReport, diagnose};
use crate::model::{Model, RotorSystem};
use crate::signal::{BearingGeometry, Spectrum, Window};
use crate::simulation::{Channel, Progress, bearing_geometries};

/// Longest stretch of a measurement the verdict reads (its last seconds), s: each rig of the
/// population is simulated for as long.
pub const MAX_VERDICT_RECORD: f64 = 4.0;
/// Shortest measurement, in periods of the beat N2 − N1, that resolves the combination grid
/// (the Hann window's main lobe is 4 bins wide).
pub const MIN_BEAT_PERIODS: f64 = 4.0;
/// Highest sample rate a population is simulated at, Hz.
pub const MAX_POPULATION_RATE_HZ: f64 = 20_000.0;

/// A measurement to diagnose against its machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ModelDiagnosis {
    /// Displacement samples, m.
    pub samples: Vec<f64>,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Where on the machine the signal was measured.
    pub sensor: Channel,
    /// Nominal LP speed, rpm (refined on the spectrum); with `n2_rpm`, or neither.
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed, rpm.
    pub n2_rpm: Option<f64>,
    /// Refinement window of a nominal speed, as a fraction of it.
    pub speed_window: f64,
    /// Highest |m| and |n| of a label.
    pub max_order: u32,
    /// Healthy references of the machine, each at its own speeds (none: the family alone).
    #[serde(default)]
    pub references: Vec<Reference>,
}

impl ModelDiagnosis {
    /// The diagnosis options, checked.
    pub fn options(
        &self,
        bearings: Vec<BearingGeometry>,
    ) -> Result<DiagnosisOptions, AssessmentError> {
        DiagnosisOptions::checked(
            self.n1_rpm,
            self.n2_rpm,
            self.speed_window,
            self.max_order,
            bearings,
        )
        .map_err(AssessmentError::from)
    }

    /// Duration of the measurement, s.
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate_hz
    }

    /// Checks what can be checked before any work: the machine (two rotors, a rub limiter,
    /// the sensor's node) and, with nominal speeds, the length against the beat N2 − N1.
    pub fn check(&self, system: &RotorSystem) -> Result<Model, AssessmentError> {
        let model = Model::new(system).map_err(|e| AssessmentError::Machine {
            field: format!("system.{}", e.field()),
            reason: e.to_string(),
        })?;
        if model.rotor_ids.len() != 2 {
            return Err(AssessmentError::Machine {
                field: "system.rotors".to_owned(),
                reason: format!(
                    "a model-based verdict needs two rotors (N1 and N2), this system has {}",
                    model.rotor_ids.len()
                ),
            });
        }
        if model.rubs.is_empty() {
            return Err(AssessmentError::Machine {
                field: "system.rubs".to_owned(),
                reason: "a model-based verdict needs a rub limiter to simulate rubbing rigs; this system has none".to_owned(),
            });
        }
        if model.node_body(self.sensor.node).is_none() {
            return Err(AssessmentError::Machine {
                field: "node".to_owned(),
                reason: format!(
                    "there is no node with id {} in the system",
                    self.sensor.node
                ),
            });
        }
        if let (Some(n1), Some(n2)) = (self.n1_rpm, self.n2_rpm) {
            self.check_length(n1 / 60.0, n2 / 60.0)?;
        }
        self.check_references()?;
        Ok(model)
    }

    /// Checks the references' given speeds: in pairs, and within the allowed distance of the
    /// measurement's nominal speeds when both are given. (Estimated speeds are checked once
    /// they are known.)
    fn check_references(&self) -> Result<(), AssessmentError> {
        if self.references.len() > MAX_REFERENCES {
            return Err(AssessmentError::Machine {
                field: "references".to_owned(),
                reason: format!(
                    "{} references; a diagnosis takes at most {MAX_REFERENCES}",
                    self.references.len()
                ),
            });
        }
        for (index, reference) in self.references.iter().enumerate() {
            let field = |name: &str| format!("references[{index}].{name}");
            DiagnosisOptions::checked(
                reference.n1_rpm,
                reference.n2_rpm,
                self.speed_window,
                self.max_order,
                Vec::new(),
            )
            .map_err(|e| AssessmentError::Machine {
                field: field(e.field()),
                reason: e.to_string(),
            })?;
            if !(reference.sample_rate_hz.is_finite() && reference.sample_rate_hz > 0.0) {
                return Err(AssessmentError::Machine {
                    field: field("sample_rate_hz"),
                    reason: format!(
                        "must be a positive number of Hz, got {}",
                        reference.sample_rate_hz
                    ),
                });
            }
            let given = [self.n1_rpm, self.n2_rpm, reference.n1_rpm, reference.n2_rpm];
            if let [Some(n1), Some(n2), Some(r1), Some(r2)] = given
                && let Some(reason) = speed_offset_reason([r1, r2], [n1, n2])
            {
                return Err(AssessmentError::Machine {
                    field: field("n1_rpm"),
                    reason,
                });
            }
        }
        Ok(())
    }

    /// Refuses a record too short to resolve the beat N2 − N1.
    fn check_length(&self, n1_hz: f64, n2_hz: f64) -> Result<(), AssessmentError> {
        let beat = (n2_hz - n1_hz).abs();
        let needed = MIN_BEAT_PERIODS / beat.max(f64::MIN_POSITIVE);
        if self.duration() < needed {
            return Err(AssessmentError::Machine {
                field: "samples".to_owned(),
                reason: format!(
                    "the record lasts {:.3} s; resolving N2 − N1 = {beat:.3} Hz needs at least {needed:.3} s ({MIN_BEAT_PERIODS} beat periods)",
                    self.duration()
                ),
            });
        }
        Ok(())
    }
}

/// The last [`MAX_VERDICT_RECORD`] seconds of a record, as a spectrum, and their length, s.
fn verdict_spectrum(samples: &[f64], rate: f64) -> (Spectrum, f64) {
    let record_time = (samples.len() as f64 / rate).min(MAX_VERDICT_RECORD);
    let tail = ((record_time * rate).round() as usize).min(samples.len());
    let spectrum = Spectrum::new(&samples[samples.len() - tail..], rate, Window::Hann);
    (spectrum, record_time)
}

/// A diagnosis error about reference `index`, its field under `references[index]`.
fn in_reference(index: usize, error: &crate::diagnosis::DiagnosisError) -> AssessmentError {
    let text = error.to_string();
    let reason = text
        .strip_prefix(&format!("{}: ", error.field()))
        .unwrap_or(&text);
    AssessmentError::Machine {
        field: format!("references[{index}].{}", error.field()),
        reason: reason.to_owned(),
    }
}

/// A reference read: where the population is simulated to compare with it, and its lines.
struct ReadReference {
    point: ReferencePoint,
    spectrum: Spectrum,
}

impl ModelDiagnosis {
    /// Reads reference `index`: its speeds refined (or estimated) on its spectrum, within the
    /// allowed distance of the measured speeds, its record long enough for its beat.
    fn read_reference(
        &self,
        index: usize,
        bearings: &[BearingGeometry],
        measured_hz: [f64; 2],
    ) -> Result<ReadReference, AssessmentError> {
        let reference = &self.references[index];
        let field = |name: &str| format!("references[{index}].{name}");
        let options = DiagnosisOptions::checked(
            reference.n1_rpm,
            reference.n2_rpm,
            self.speed_window,
            self.max_order,
            bearings.to_vec(),
        )
        .map_err(|e| in_reference(index, &e))?;
        let rate = reference.sample_rate_hz;
        let report = diagnose(&reference.samples, rate, None, &options)
            .map_err(|e| in_reference(index, &e))?;
        let speeds_hz = [report.speeds.n1_hz, report.speeds.n2_hz];
        let rpm = |[a, b]: [f64; 2]| [a * 60.0, b * 60.0];
        if let Some(reason) = speed_offset_reason(rpm(speeds_hz), rpm(measured_hz)) {
            return Err(AssessmentError::Machine {
                field: field("n1_rpm"),
                reason,
            });
        }
        let beat = (speeds_hz[1] - speeds_hz[0]).abs();
        let duration = reference.samples.len() as f64 / rate;
        if duration * beat < MIN_BEAT_PERIODS {
            return Err(AssessmentError::Machine {
                field: field("samples"),
                reason: format!(
                    "the reference lasts {duration:.3} s; resolving its N2 − N1 = {beat:.3} Hz needs {:.3} s",
                    MIN_BEAT_PERIODS / beat
                ),
            });
        }
        let (spectrum, record_time) = verdict_spectrum(&reference.samples, rate);
        Ok(ReadReference {
            point: ReferencePoint {
                speeds_rpm: [speeds_hz[0] * 60.0, speeds_hz[1] * 60.0],
                record_time,
                sample_rate_hz: rate.min(MAX_POPULATION_RATE_HZ),
            },
            spectrum,
        })
    }
}

/// Diagnoses `measurement` against `system`: labels from the whole record, the verdict from
/// its last [`MAX_VERDICT_RECORD`] seconds against a population of the family at the refined
/// speeds, conditioned on the machine's healthy references when it has any. Progress is the
/// population's.
pub fn diagnose_against_model(
    system: &RotorSystem,
    measurement: &ModelDiagnosis,
    settings: PopulationSettings,
    progress: Progress<'_>,
) -> Result<DiagnosisReport, AssessmentError> {
    diagnose_with(system, measurement, settings, progress, None)
}

/// As [`diagnose_against_model`], with the population taken from `cache` when one was
/// simulated for the same machine, sensor, references and speeds. For that the population's
/// speeds are the refined ones snapped to a grid of [`POPULATION_SPEED_STEP`] (0.5%): far
/// inside a family's spread of natural frequencies, so that the verdict reads the same, while
/// a stream of measurements at one operating point simulates its population once. The
/// measurement's lines are still read at its own refined speeds.
pub fn diagnose_against_model_cached(
    system: &RotorSystem,
    measurement: &ModelDiagnosis,
    settings: PopulationSettings,
    progress: Progress<'_>,
    cache: &PopulationCache,
) -> Result<DiagnosisReport, AssessmentError> {
    diagnose_with(system, measurement, settings, progress, Some(cache))
}

fn diagnose_with(
    system: &RotorSystem,
    measurement: &ModelDiagnosis,
    settings: PopulationSettings,
    progress: Progress<'_>,
    cache: Option<&PopulationCache>,
) -> Result<DiagnosisReport, AssessmentError> {
    let model = measurement.check(system)?;
    let bearings = bearing_geometries(&model);
    let options = measurement.options(bearings.clone())?;
    let rate = measurement.sample_rate_hz;
    let mut report = diagnose(&measurement.samples, rate, None, &options)?;
    let measured_hz = [report.speeds.n1_hz, report.speeds.n2_hz];
    measurement.check_length(measured_hz[0], measured_hz[1])?;
    let references = (0..measurement.references.len())
        .map(|i| measurement.read_reference(i, &bearings, measured_hz))
        .collect::<Result<Vec<_>, _>>()?;
    let (spectrum, record_time) = verdict_spectrum(&measurement.samples, rate);
    let key = PopulationKey {
        system: serde_json::to_string(system).expect("a rotor system serialises"),
        sensor: measurement.sensor,
        speeds_rpm: measured_hz.map(|f| f * 60.0),
        references: references.iter().map(|r| r.point).collect(),
        settings: PopulationSettings {
            record_time,
            sample_rate_hz: rate.min(MAX_POPULATION_RATE_HZ),
            ..settings
        },
    };
    let population = match cache {
        Some(cache) => cache.population(key.snapped(), system, progress)?,
        None => Arc::new(key.simulate(system, progress)?),
    };
    let readings: Vec<LineReading> = references
        .iter()
        .map(|r| {
            let [lp, hp] = r.point.speeds_rpm;
            LineReading::of(&r.spectrum, lp / 60.0, hp / 60.0)
        })
        .collect();
    report.verdict = assess_at(
        &population,
        0,
        &spectrum,
        &report.verdict,
        &readings,
        measured_hz,
    );
    Ok(report)
}

/// Ratio between neighbouring speeds of a cached population's grid.
pub const POPULATION_SPEED_STEP: f64 = 1.005;

/// What a population is simulated from: the machine (as its JSON), the sensor, the speeds,
/// the references' points and the settings.
#[derive(Debug, Clone, PartialEq)]
struct PopulationKey {
    system: String,
    sensor: Channel,
    speeds_rpm: [f64; 2],
    references: Vec<ReferencePoint>,
    settings: PopulationSettings,
}

impl PopulationKey {
    /// The key with its speeds on the grid of [`POPULATION_SPEED_STEP`].
    fn snapped(mut self) -> Self {
        let step = POPULATION_SPEED_STEP.ln();
        self.speeds_rpm = self
            .speeds_rpm
            .map(|rpm| ((rpm.ln() / step).round() * step).exp());
        self
    }

    fn simulate(
        &self,
        system: &RotorSystem,
        progress: Progress<'_>,
    ) -> Result<Population, AssessmentError> {
        Ok(Population::simulate_with_references(
            system,
            self.speeds_rpm,
            vec![self.sensor],
            self.settings.clone(),
            self.references.clone(),
            progress,
        )?)
    }
}

/// The populations simulated last, most recent first, at most `capacity` of them.
pub struct PopulationCache {
    capacity: usize,
    entries: Mutex<VecDeque<(PopulationKey, Arc<Population>)>>,
}

impl PopulationCache {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: Mutex::new(VecDeque::new()),
        }
    }

    /// How many populations it holds.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<(PopulationKey, Arc<Population>)>> {
        self.entries
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// The population of `key`, simulated when it is not held. Two callers that miss at once
    /// both simulate it (the same population: the draws are seeded); the lock is never held
    /// while simulating.
    fn population(
        &self,
        key: PopulationKey,
        system: &RotorSystem,
        progress: Progress<'_>,
    ) -> Result<Arc<Population>, AssessmentError> {
        {
            let mut entries = self.lock();
            if let Some(at) = entries.iter().position(|(k, _)| *k == key) {
                let entry = entries.remove(at).expect("found");
                let population = entry.1.clone();
                entries.push_front(entry);
                return Ok(population);
            }
        }
        let population = Arc::new(key.simulate(system, progress)?);
        let mut entries = self.lock();
        entries.push_front((key, population.clone()));
        entries.truncate(self.capacity);
        Ok(population)
    }
}
