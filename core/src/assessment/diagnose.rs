//! A measured signal diagnosed against its machine: the labelled spectrum as any diagnosis
//! gives it, and the verdict from a population of the machine's family simulated at the
//! measured speeds.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use super::features::LineReading;
use super::judge::{AssessmentError, assess};
use super::population::{Population, PopulationSettings, ReferencePoint};
use super::record::SensorRecord;
use super::references::{
    MAX_REFERENCES, Reference, calibrate, speed_offset_reason, verdict_weights,
};
use crate::diagnosis::{
    Calibration, ChannelVerdict, DiagnosisOptions, DiagnosisReport, Reading, Verdict, WarningCode,
    diagnose,
};
use crate::model::{Model, RotorSystem};
use crate::signal::BearingGeometry;
use crate::simulation::{Channel, Progress, SimulationError, bearing_geometries};

/// Longest stretch of a measurement the verdict reads (its last seconds), s: each rig of the
/// population is simulated for as long.
pub const MAX_VERDICT_RECORD: f64 = 4.0;
/// Shortest measurement, in periods of the beat N2 − N1, that resolves the combination grid
/// (the Hann window's main lobe is 4 bins wide).
pub const MIN_BEAT_PERIODS: f64 = 4.0;
/// Highest sample rate a population is simulated at, Hz.
pub const MAX_POPULATION_RATE_HZ: f64 = 20_000.0;
/// Hann bins between two lines at which they read as two peaks: the main lobe's half-width.
pub const LINE_SEPARATION_BINS: f64 = 2.0;

/// How long a population's records are, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordChoice {
    /// Record length after the transient, s.
    pub record_time: f64,
    /// What set it, as a sentence for the report.
    pub basis: String,
}

/// The record a population simulates to judge a measurement of `duration` s at speeds
/// `n1_hz`, `n2_hz`: the measurement's own, up to [`MAX_VERDICT_RECORD`], so that the rigs are
/// read at the measurement's resolution (its noise floor per bin, which lines it tells apart).
/// Reading a 2 s record on its last 1–1.3 s, the least that puts its closest feature lines
/// [`LINE_SEPARATION_BINS`] apart, cost a tenth of the rubs found (docs/performance.md, "The
/// record's length"). The basis says how far apart the closest lines stand at this length.
pub fn population_record(n1_hz: f64, n2_hz: f64, duration: f64) -> RecordChoice {
    let record_time = duration.min(MAX_VERDICT_RECORD);
    let beat = (n2_hz - n1_hz).abs();
    let resolution = 1.0 / record_time;
    let which = if duration <= MAX_VERDICT_RECORD {
        format!("the measurement's whole {duration:.3} s")
    } else {
        format!(
            "the last {MAX_VERDICT_RECORD} s of the measurement's {duration:.3} s, the longest a population simulates"
        )
    };
    let lines = match super::features::closest_feature_lines(n1_hz, n2_hz) {
        Some((apart, [a, b])) => format!(
            "; its closest feature lines, {a} and {b}, stand {apart:.3} Hz apart, {:.2} bins{}",
            apart / resolution,
            if apart / resolution < LINE_SEPARATION_BINS {
                ", too close to read as two peaks"
            } else {
                ""
            }
        ),
        None => String::new(),
    };
    RecordChoice {
        record_time,
        basis: format!(
            "{which}: its resolution, {resolution:.3} Hz, holds {:.1} periods of the beat N2 − N1 = {beat:.3} Hz{lines}",
            beat * record_time
        ),
    }
}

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
    /// The record's other sensors, each as long as `samples` at the same rate: judged
    /// together with `sensor` in one verdict, and each alone.
    #[serde(default, rename = "channels")]
    pub other_channels: Vec<SensorRecord>,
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

    /// Every sensor of the record: `sensor`, then the other channels'.
    pub fn sensors(&self) -> Vec<Channel> {
        std::iter::once(self.sensor)
            .chain(self.other_channels.iter().map(SensorRecord::channel))
            .collect()
    }

    /// Every sensor's samples, in the order of [`ModelDiagnosis::sensors`].
    fn channel_samples(&self) -> Vec<&[f64]> {
        std::iter::once(self.samples.as_slice())
            .chain(self.other_channels.iter().map(|c| c.samples.as_slice()))
            .collect()
    }

    /// Checks the other channels: nodes of the system, as long as the first, each sensor once.
    fn check_channels(&self, model: &Model) -> Result<(), AssessmentError> {
        let sensors = self.sensors();
        for (k, record) in self.other_channels.iter().enumerate() {
            let field = |name: &str| format!("channels[{}].{name}", k + 1);
            let refuse = |field: String, reason: String| AssessmentError::Machine { field, reason };
            if model.node_body(record.node).is_none() {
                return Err(refuse(
                    field("node"),
                    format!("there is no node with id {} in the system", record.node),
                ));
            }
            if record.samples.len() != self.samples.len() {
                return Err(refuse(
                    field("samples"),
                    format!(
                        "{} samples; every channel of a record has as many as the first ({})",
                        record.samples.len(),
                        self.samples.len()
                    ),
                ));
            }
            if sensors[..k + 1].contains(&record.channel()) {
                return Err(refuse(
                    field("node"),
                    format!("the sensor {} is given twice", record.channel()),
                ));
            }
        }
        for (r, reference) in self.references.iter().enumerate() {
            let theirs: Vec<Channel> = reference
                .other_channels
                .iter()
                .map(SensorRecord::channel)
                .collect();
            if theirs != sensors[1..] {
                return Err(AssessmentError::Machine {
                    field: format!("references[{r}].channels"),
                    reason: format!(
                        "a reference carries the measurement's sensors ({}), in its order; it has {}",
                        names(&sensors),
                        names(&[&[self.sensor][..], &theirs].concat())
                    ),
                });
            }
            if let Some(c) = reference
                .other_channels
                .iter()
                .find(|c| c.samples.len() != reference.samples.len())
            {
                return Err(AssessmentError::Machine {
                    field: format!("references[{r}].channels"),
                    reason: format!(
                        "the channel {} has {} samples, the reference's first {}",
                        c.channel(),
                        c.samples.len(),
                        reference.samples.len()
                    ),
                });
            }
        }
        Ok(())
    }

    /// Duration of the measurement, s.
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate_hz
    }

    /// Seconds of machine time its verdict simulates with `rigs` rigs: each rig healthy and
    /// rubbing at the measurement and healthy at each reference, after the transient, over
    /// the record [`population_record`] chooses (the record's own, up to its last
    /// [`MAX_VERDICT_RECORD`] s); with references, the calibration's round of
    /// [`super::references::ROUND_RIGS`] as many rigs again.
    pub fn simulated_seconds(&self, rigs: usize, transient_time: f64) -> f64 {
        let simulated = |duration: f64| transient_time + duration.min(MAX_VERDICT_RECORD);
        let measured = 2.0 * simulated(self.duration());
        let references: f64 = self
            .references
            .iter()
            .map(|r| simulated(r.samples.len() as f64 / r.sample_rate_hz))
            .sum();
        let rounds = if self.references.is_empty() {
            1.0
        } else {
            1.0 + super::references::ROUNDS as f64 * super::references::ROUND_RIGS
        };
        rounds * rigs as f64 * (measured + references)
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
        self.check_channels(&model)?;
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

/// Sensors as `7y, 7x`.
fn names(sensors: &[Channel]) -> String {
    sensors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The last `record_time` seconds of a record.
pub(super) fn verdict_record(samples: &[f64], rate: f64, record_time: f64) -> &[f64] {
    let tail = ((record_time * rate).round() as usize).min(samples.len());
    &samples[samples.len() - tail..]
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
    /// One line reading per sensor, in the measurement's order.
    readings: Vec<LineReading>,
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
        let record = population_record(speeds_hz[0], speeds_hz[1], duration);
        let readings = std::iter::once(reference.samples.as_slice())
            .chain(
                reference
                    .other_channels
                    .iter()
                    .map(|c| c.samples.as_slice()),
            )
            .map(|samples| {
                let tail = verdict_record(samples, rate, record.record_time);
                LineReading::of_record(tail, rate, speeds_hz[0], speeds_hz[1])
            })
            .collect();
        Ok(ReadReference {
            point: ReferencePoint {
                speeds_rpm: [speeds_hz[0] * 60.0, speeds_hz[1] * 60.0],
                record_time: record.record_time,
                sample_rate_hz: rate.min(MAX_POPULATION_RATE_HZ),
            },
            readings,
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
/// speeds are the refined ones snapped to a grid of [`POPULATION_SPEED_STEP`] (0.2%): far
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
    let record = population_record(measured_hz[0], measured_hz[1], measurement.duration());
    let record_time = record.record_time;
    let key = PopulationKey {
        system: serde_json::to_string(system).expect("a rotor system serialises"),
        sensors: measurement.sensors(),
        speeds_rpm: measured_hz.map(|f| f * 60.0),
        references: references.iter().map(|r| r.point).collect(),
        settings: PopulationSettings {
            record_time,
            sample_rate_hz: rate.min(MAX_POPULATION_RATE_HZ),
            ..settings
        },
    };
    let Progress {
        report: tell,
        cancel,
    } = progress;
    // With references the calibration's round adds half as many rigs again: the first
    // round is two thirds of the work.
    let first_share = if references.is_empty() {
        1.0
    } else {
        2.0 / 3.0
    };
    let mut first = |f: f64| tell(first_share * f);
    let round_one = Progress {
        report: &mut first,
        cancel,
    };
    // Cached populations sit on the speed grid; one simulated for this measurement alone is
    // at its own speeds.
    let key = if cache.is_some() { key.snapped() } else { key };
    let population = match cache {
        Some(cache) => cache.population(&key, system, round_one)?,
        None => Arc::new(key.simulate(system, round_one)?),
    };
    let population_hz = population.speeds_rpm.map(|rpm| rpm / 60.0);
    let measured: Vec<LineReading> = measurement
        .channel_samples()
        .into_iter()
        .map(|samples| {
            let tail = verdict_record(samples, rate, record_time);
            LineReading::of_record_beside(tail, rate, measured_hz, population_hz)
        })
        .collect();
    let mut later = |f: f64| tell(first_share + (1.0 - first_share) * f);
    let calibration_progress = Progress {
        report: &mut later,
        cancel,
    };
    let readings: Vec<Vec<LineReading>> = references.into_iter().map(|r| r.readings).collect();
    let twin = match (readings.is_empty(), cache) {
        (true, _) => None,
        (false, Some(cache)) => {
            Some(cache.twin(&key, &readings, system, &population, calibration_progress)?)
        }
        (false, None) => Some(Arc::new(Twin::calibrated(
            system,
            &population,
            &readings,
            calibration_progress,
        )?)),
    };
    let judging = Judging {
        measured: &measured,
        references: &readings,
        calibration: twin.as_deref().map(|t| &t.calibration),
        index: &report.verdict,
        speeds_hz: measured_hz,
    };
    let judged = twin.as_deref().map_or(&*population, |t| &t.population);
    let (verdict, channel_verdicts) = judging.verdicts(judged);
    report.verdict = verdict;
    report.channel_verdicts = channel_verdicts;
    let verdicts = std::iter::once(&mut report.verdict)
        .chain(report.channel_verdicts.iter_mut().map(|c| &mut c.verdict));
    for summary in verdicts.filter_map(|v| v.population.as_mut()) {
        summary.record_basis.clone_from(&record.basis);
    }
    if let Some(swapped) = report
        .warnings
        .iter()
        .find(|w| w.code == WarningCode::SpeedsSwapped)
    {
        let note = format!(
            "The speeds read unlike the machine's family: {} The population was simulated at the speeds given, so its lines fall where the record's do, and it cannot tell.",
            swapped.message
        );
        let verdicts = std::iter::once(&mut report.verdict)
            .chain(report.channel_verdicts.iter_mut().map(|c| &mut c.verdict));
        for verdict in verdicts {
            read_unlike_model(verdict, &note);
        }
    }
    Ok(report)
}

/// `verdict` read as `unlike_model`, neither rub nor healthy, with `note` saying why.
fn read_unlike_model(verdict: &mut Verdict, note: &str) {
    verdict.reading = Reading::UnlikeModel;
    verdict.rub_impact = false;
    verdict.marginal = false;
    verdict.note = Some(note.to_owned());
}

/// The population a measurement is judged against once references calibrated it: the rigs
/// of the first round and those drawn near the references, and the fit.
pub struct Twin {
    /// The first round's rigs and the rounds drawn near the references, importance-weighted.
    pub population: Population,
    /// What the fit found: each factor's interval, the references and rigs behind it.
    pub calibration: Calibration,
}

impl Twin {
    /// `population` calibrated on the references' `readings` (`readings[r][k]`: reference r
    /// at sensor k, every sensor of the population).
    pub fn calibrated(
        system: &RotorSystem,
        population: &Population,
        readings: &[Vec<LineReading>],
        progress: Progress<'_>,
    ) -> Result<Self, SimulationError> {
        let all: Vec<usize> = (0..population.sensors.len()).collect();
        let mut twin = population.clone();
        let calibration = calibrate(system, &mut twin, &all, readings, progress)?;
        Ok(Self {
            population: twin,
            calibration,
        })
    }
}

/// What a set of sensors is judged on: the measurement's and the references' line readings
/// (one per population sensor), the twin's calibration if there are references, the
/// signal-only verdict and the measured speeds.
pub struct Judging<'a> {
    pub measured: &'a [LineReading],
    /// `references[r][k]`: reference r at sensor k.
    pub references: &'a [Vec<LineReading>],
    pub calibration: Option<&'a Calibration>,
    pub index: &'a crate::diagnosis::Verdict,
    pub speeds_hz: [f64; 2],
}

impl Judging<'_> {
    /// The verdict of every sensor of `population` together and, with several sensors, each
    /// sensor's own.
    pub fn verdicts(
        &self,
        population: &Population,
    ) -> (crate::diagnosis::Verdict, Vec<ChannelVerdict>) {
        let all: Vec<usize> = (0..self.measured.len()).collect();
        let channel_verdicts = if self.measured.len() > 1 {
            all.iter()
                .map(|&k| ChannelVerdict {
                    channel: population.sensors[k].to_string(),
                    verdict: self.verdict(population, &[k]),
                })
                .collect()
        } else {
            Vec::new()
        };
        (self.verdict(population, &all), channel_verdicts)
    }

    /// The verdict of sensors `set` (indices into `population`'s) together: the rigs weighed
    /// by the references at those sensors, the twin's calibration reported.
    pub fn verdict(&self, population: &Population, set: &[usize]) -> crate::diagnosis::Verdict {
        let sub = population.channels(set);
        let local: Vec<usize> = (0..set.len()).collect();
        let pick = |readings: &[LineReading]| -> Vec<LineReading> {
            set.iter().map(|&k| readings[k].clone()).collect()
        };
        let references: Vec<Vec<LineReading>> = self.references.iter().map(|r| pick(r)).collect();
        let weights = verdict_weights(&sub, &local, &references);
        let chosen = pick(self.measured);
        let mut verdict = assess(&sub, &local, &chosen, self.index, &weights, self.speeds_hz);
        if let Some(summary) = &mut verdict.population {
            summary.calibration = self.calibration.cloned();
        }
        verdict
    }
}

/// Ratio between neighbouring speeds of a cached population's grid: a measurement is at most
/// 0.1% off its population's speeds. At 0.25% off (the former 0.5% grid's worst) node 7 read
/// 19% of healthy records `unlike_model`; at 0.1%, none (`examples/fixed_point_fleet` with
/// `OFFSET`, docs/validation.md).
pub const POPULATION_SPEED_STEP: f64 = 1.002;

/// `speeds_rpm` on the grid of [`POPULATION_SPEED_STEP`], each to its nearest point.
pub fn on_speed_grid(speeds_rpm: [f64; 2]) -> [f64; 2] {
    let step = POPULATION_SPEED_STEP.ln();
    speeds_rpm.map(|rpm| ((rpm.ln() / step).round() * step).exp())
}

/// What a population is simulated from: the machine (as its JSON), the sensor, the speeds,
/// the references' points and the settings.
#[derive(Debug, Clone, PartialEq)]
struct PopulationKey {
    system: String,
    sensors: Vec<Channel>,
    speeds_rpm: [f64; 2],
    references: Vec<ReferencePoint>,
    settings: PopulationSettings,
}

impl PopulationKey {
    /// The key with its speeds on the grid of [`POPULATION_SPEED_STEP`].
    fn snapped(mut self) -> Self {
        self.speeds_rpm = on_speed_grid(self.speeds_rpm);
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
            self.sensors.clone(),
            self.settings.clone(),
            self.references.clone(),
            progress,
        )?)
    }
}

/// The populations simulated last and the twins calibrated from them, most recent first, at
/// most `capacity` of each. A machine's stream of measurements at one operating point, with
/// the same references, simulates its population and calibrates its twin once.
pub struct PopulationCache {
    populations: Recent<PopulationKey, Population>,
    twins: Recent<(PopulationKey, Vec<Vec<LineReading>>), Twin>,
}

impl PopulationCache {
    /// A cache of at most `capacity` populations and as many twins (at least one each), the
    /// least recently used dropped first.
    pub fn new(capacity: usize) -> Self {
        Self {
            populations: Recent::new(capacity),
            twins: Recent::new(capacity),
        }
    }

    /// How many populations it holds (twins not counted).
    pub fn len(&self) -> usize {
        self.populations.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many calibrated twins it holds.
    pub fn twins(&self) -> usize {
        self.twins.len()
    }

    /// The population of `key`, simulated when it is not held.
    fn population(
        &self,
        key: &PopulationKey,
        system: &RotorSystem,
        progress: Progress<'_>,
    ) -> Result<Arc<Population>, AssessmentError> {
        self.populations
            .get_or_make(key, || key.simulate(system, progress))
    }

    /// The twin of `population` (simulated from `key`) calibrated on the references'
    /// `readings`, calibrated when it is not held.
    fn twin(
        &self,
        key: &PopulationKey,
        readings: &[Vec<LineReading>],
        system: &RotorSystem,
        population: &Population,
        progress: Progress<'_>,
    ) -> Result<Arc<Twin>, AssessmentError> {
        let twin_key = (key.clone(), readings.to_vec());
        self.twins.get_or_make(&twin_key, || {
            Ok(Twin::calibrated(system, population, readings, progress)?)
        })
    }
}

/// The values made last, most recent first, at most `capacity` of them.
struct Recent<K, V> {
    capacity: usize,
    entries: Mutex<VecDeque<(K, Arc<V>)>>,
}

impl<K: PartialEq + Clone, V> Recent<K, V> {
    fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: Mutex::new(VecDeque::new()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<(K, Arc<V>)>> {
        self.entries
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn len(&self) -> usize {
        self.lock().len()
    }

    /// The value of `key`, made by `make` when it is not held. Two callers that miss at once
    /// both make it (the same value: the draws are seeded); the lock is never held while
    /// making.
    fn get_or_make(
        &self,
        key: &K,
        make: impl FnOnce() -> Result<V, AssessmentError>,
    ) -> Result<Arc<V>, AssessmentError> {
        {
            let mut entries = self.lock();
            if let Some(at) = entries.iter().position(|(k, _)| k == key) {
                let entry = entries.remove(at).expect("found");
                let value = entry.1.clone();
                entries.push_front(entry);
                return Ok(value);
            }
        }
        let value = Arc::new(make()?);
        let mut entries = self.lock();
        entries.push_front((key.clone(), value.clone()));
        entries.truncate(self.capacity);
        Ok(value)
    }
}
