//! A validation fleet: rigs drawn from a machine's family with seeds of their own, at random
//! operating points, each measured healthy and rubbing and diagnosed as a user's upload would
//! be. Its rates are the method's false-alarm and detection rates on data it never trained on.

use std::sync::atomic::AtomicBool;

use super::diagnose::{Judging, Twin, on_speed_grid, population_record, verdict_record};
use super::features::LineReading;
use super::population::{
    Population, PopulationSettings, ReferencePoint, recording_request, with_noise,
};
use crate::diagnosis::{
    DEFAULT_SPEED_WINDOW, DiagnosisOptions, SpeedSource, Verdict, diagnose_spectrum,
};
use crate::model::{RigSampler, RotorSystem};
use crate::signal::{Spectrum, Window};
use crate::simulation::{
    Channel, Progress, SimulationError, SimulationRequest, SolverSettings, Start, simulate,
};

/// What the fleet draws.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSettings {
    /// Rigs drawn (each measured healthy and with its rub limiter).
    pub rigs: usize,
    /// Seed of the fleet's rigs and speeds (not the population's).
    pub seed: u64,
    /// LP speed range, rpm.
    pub lp_rpm: (f64, f64),
    /// Speed ratio κ = N2/N1 range.
    pub kappa: (f64, f64),
    /// The sensors each measurement records.
    pub sensors: Vec<Channel>,
    /// The measurement's transient, record and sample rate.
    pub transient_time: f64,
    /// Length of the record after the transient, s.
    pub record_time: f64,
    /// Sample rate of the records, Hz.
    pub sample_rate_hz: f64,
    /// Healthy references of each rig, as factors of its measurement's LP speed (same κ);
    /// empty: no references.
    pub references: Vec<f64>,
    /// The sets of sensors judged together, as indices into `sensors`: `[[3], [1], [2, 3]]`
    /// judges the fourth sensor alone, the second alone, and the third and fourth together.
    pub channel_sets: Vec<Vec<usize>>,
}

/// One set of sensors' verdicts on one measurement: the model's and the signal-only index's
/// (of the set's first sensor).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorVerdicts {
    /// The sensors judged, as `7y`.
    pub channels: Vec<String>,
    /// The model-based verdict against the declared family.
    pub model: Verdict,
    /// The model's verdict calibrated on the rig's healthy references, when it has any.
    pub conditioned: Option<Verdict>,
    /// The signal-only index's verdict.
    pub index: Verdict,
}

/// One measurement of the fleet.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetMeasurement {
    /// The rig's place in the fleet.
    pub rig: usize,
    /// The rig's true LP and HP speeds, rpm.
    pub speeds_rpm: [f64; 2],
    /// Whether the rig's rub limiter was fitted.
    pub rub_fitted: bool,
    /// Fraction of the record in contact, 0 to 1.
    pub contact_fraction: f64,
    /// Each channel set's verdicts, in the order of [`FleetSettings::channel_sets`].
    pub sensors: Vec<SensorVerdicts>,
}

/// A measurement's records: each sensor's samples and their spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Records {
    /// Each sensor's displacement samples, m.
    pub samples: Vec<Vec<f64>>,
    /// Each sensor's Hann amplitude spectrum.
    pub spectra: Vec<Spectrum>,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
}

impl Records {
    /// Each sensor's samples at `sample_rate_hz`, with their Hann spectra.
    pub fn new(samples: Vec<Vec<f64>>, sample_rate_hz: f64) -> Self {
        let spectra = samples
            .iter()
            .map(|s| Spectrum::new(s, sample_rate_hz, Window::Hann))
            .collect();
        Self {
            samples,
            spectra,
            sample_rate_hz,
        }
    }

    /// Sensor `k`'s line reading at speeds `[n1_hz, n2_hz]`, over the whole record.
    pub fn reading(&self, k: usize, speeds_hz: [f64; 2]) -> LineReading {
        self.reading_last(k, speeds_hz, speeds_hz, f64::INFINITY)
    }

    /// Sensor `k`'s line reading at speeds `speeds_hz` on the record's last `seconds`, to be
    /// set beside rigs simulated at `population_hz` ([`LineReading::of_record_beside`]):
    /// where a population simulated a shorter record than the measurement
    /// ([`population_record`]), the service reads the measurement so.
    pub fn reading_last(
        &self,
        k: usize,
        speeds_hz: [f64; 2],
        population_hz: [f64; 2],
        seconds: f64,
    ) -> LineReading {
        let last = verdict_record(&self.samples[k], self.sample_rate_hz, seconds);
        LineReading::of_record_beside(last, self.sample_rate_hz, speeds_hz, population_hz)
    }
}

/// Simulates one measurement of `rig` at `speeds_rpm` as a rig would record it (from rest,
/// the engine's default tolerances, none of a population's shortcuts): each sensor's noisy
/// record (the family's noise, seeded by `noise_seed`), and the record's contact fraction (at
/// the limiter in contact longest).
pub fn measure(
    rig: &RotorSystem,
    speeds_rpm: [f64; 2],
    settings: &FleetSettings,
    noise_seed: u64,
) -> Result<(Records, f64), SimulationError> {
    let request = SimulationRequest {
        start: Start::Rest,
        solver: SolverSettings::default(),
        ..recording_request(
            rig,
            speeds_rpm,
            &settings.sensors,
            [settings.transient_time, settings.record_time],
            settings.sample_rate_hz,
        )
    };
    let cancel = AtomicBool::new(false);
    let result = simulate(
        rig,
        &request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )?;
    let mut sampler = RigSampler::new(noise_seed);
    let noise = rig.uncertainty().noise;
    let samples = result
        .channels
        .into_iter()
        .map(|c| with_noise(c.samples.unwrap_or_default(), noise, &mut sampler))
        .collect();
    Ok((
        Records::new(samples, settings.sample_rate_hz),
        result
            .rub
            .iter()
            .map(|r| r.contact_fraction)
            .fold(0.0, f64::max),
    ))
}

/// A healthy reference measurement: each sensor's record, and its nominal speeds, rpm.
pub struct FleetReference {
    /// Each sensor's healthy record.
    pub records: Records,
    /// The speeds a rig engineer would give for it, rpm (off the true ones).
    pub nominal_rpm: [f64; 2],
}

/// Each spectrum diagnosed with the speeds refined from nominal ones.
fn reports_at(
    spectra: &[Spectrum],
    nominal_rpm: [f64; 2],
) -> Result<Vec<crate::diagnosis::DiagnosisReport>, SimulationError> {
    let options = DiagnosisOptions {
        speeds: SpeedSource::Nominal {
            n1_hz: nominal_rpm[0] / 60.0,
            n2_hz: nominal_rpm[1] / 60.0,
            window: DEFAULT_SPEED_WINDOW,
        },
        ..DiagnosisOptions::default()
    };
    Ok(spectra
        .iter()
        .map(|s| diagnose_spectrum(s, None, &options))
        .collect::<Result<Vec<_>, _>>()?)
}

/// The speeds a diagnosis refines from nominal ones on the first sensor's spectrum, and
/// each sensor's report at them.
fn refined(
    spectra: &[Spectrum],
    nominal_rpm: [f64; 2],
) -> Result<(Vec<crate::diagnosis::DiagnosisReport>, [f64; 2]), SimulationError> {
    let reports = reports_at(spectra, nominal_rpm)?;
    let speeds = &reports[0].speeds;
    let speeds_hz = [speeds.n1_hz, speeds.n2_hz];
    Ok((reports, speeds_hz))
}

/// The population a measurement at `speeds_hz` is judged against, simulated at the speeds
/// on the service's grid ([`super::POPULATION_SPEED_STEP`]) so that a rig's healthy and
/// rubbing measurements share it, as a machine's stream of measurements does in the service.
pub fn fleet_population(
    system: &RotorSystem,
    speeds_hz: [f64; 2],
    settings: &FleetSettings,
    population: &PopulationSettings,
    references: &[ReferencePoint],
) -> Result<Population, SimulationError> {
    let snapped = on_speed_grid(speeds_hz.map(|f| f * 60.0));
    let cancel = AtomicBool::new(false);
    Population::simulate_with_references(
        system,
        snapped,
        settings.sensors.clone(),
        PopulationSettings {
            record_time: population_record(speeds_hz[0], speeds_hz[1], settings.record_time)
                .record_time,
            sample_rate_hz: settings.sample_rate_hz,
            ..population.clone()
        },
        references.to_vec(),
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
}

/// Where the references' records were made: their speeds refined from the nominal ones.
pub fn reference_points(
    references: &[FleetReference],
    settings: &FleetSettings,
) -> Result<Vec<ReferencePoint>, SimulationError> {
    references
        .iter()
        .map(|reference| {
            let (_, hz) = refined(&reference.records.spectra[..1], reference.nominal_rpm)?;
            Ok(ReferencePoint {
                speeds_rpm: hz.map(|f| f * 60.0),
                record_time: population_record(hz[0], hz[1], settings.record_time).record_time,
                sample_rate_hz: settings.sample_rate_hz,
            })
        })
        .collect()
}

/// A population calibrated on a rig's references, and the references' readings.
pub struct FleetTwin {
    /// The family with the rounds drawn near the references, importance-weighted, and what
    /// the fit found.
    pub twin: Twin,
    /// The references' line readings, `[r][k]`: reference r at sensor k.
    pub readings: Vec<Vec<LineReading>>,
}

/// Calibrates `population` on `references` (at `points`), every sensor together.
pub fn fleet_twin(
    system: &RotorSystem,
    population: &Population,
    references: &[FleetReference],
    points: &[ReferencePoint],
) -> Result<FleetTwin, SimulationError> {
    let readings: Vec<Vec<LineReading>> = references
        .iter()
        .zip(points)
        .map(|(r, p)| {
            let hz = p.speeds_rpm.map(|rpm| rpm / 60.0);
            (0..r.records.samples.len())
                .map(|k| r.records.reading_last(k, hz, hz, p.record_time))
                .collect()
        })
        .collect();
    let cancel = AtomicBool::new(false);
    let progress = Progress {
        report: &mut |_| {},
        cancel: &cancel,
    };
    let twin = Twin::calibrated(system, population, &readings, progress)?;
    Ok(FleetTwin { twin, readings })
}

/// Diagnoses each sensor's spectrum with the nominal speeds, then every channel set against
/// `population`, and against the rig's `twin` when it has references.
pub fn diagnose_measurement(
    records: &Records,
    nominal_rpm: [f64; 2],
    settings: &FleetSettings,
    population: &Population,
    twin: Option<&FleetTwin>,
) -> Result<Vec<SensorVerdicts>, SimulationError> {
    let (reports, speeds_hz) = refined(&records.spectra, nominal_rpm)?;
    let seconds = population.settings.record_time;
    let population_hz = population.speeds_rpm.map(|rpm| rpm / 60.0);
    let measured: Vec<LineReading> = (0..records.samples.len())
        .map(|k| records.reading_last(k, speeds_hz, population_hz, seconds))
        .collect();
    let mut verdicts = Vec::new();
    for set in &settings.channel_sets {
        let index = &reports[set[0]].verdict;
        let family = Judging {
            measured: &measured,
            references: &[],
            calibration: None,
            index,
            speeds_hz,
        };
        let conditioned = twin.map(|twin| {
            let judging = Judging {
                references: &twin.readings,
                calibration: Some(&twin.twin.calibration),
                ..family
            };
            judging.verdict(&twin.twin.population, set)
        });
        verdicts.push(SensorVerdicts {
            channels: set
                .iter()
                .map(|&k| settings.sensors[k].to_string())
                .collect(),
            model: family.verdict(population, set),
            conditioned,
            index: index.clone(),
        });
    }
    Ok(verdicts)
}

/// Runs the fleet on `system`'s family: each rig measured without and with its rub limiter.
pub fn run_fleet(
    system: &RotorSystem,
    settings: &FleetSettings,
    population: &PopulationSettings,
    mut on_measurement: impl FnMut(&FleetMeasurement),
) -> Result<Vec<FleetMeasurement>, SimulationError> {
    let uncertainty = system.uncertainty();
    let mut sampler = RigSampler::new(settings.seed);
    let mut measurements = Vec::new();
    for k in 0..settings.rigs {
        let rubbing = sampler.rig(system, &uncertainty);
        let lp = settings.lp_rpm.0 + (settings.lp_rpm.1 - settings.lp_rpm.0) * sampler.unit();
        let kappa = settings.kappa.0 + (settings.kappa.1 - settings.kappa.0) * sampler.unit();
        let speeds_rpm = [lp, lp * kappa];
        let mut healthy = rubbing.clone();
        healthy.rubs.clear();
        let references = settings
            .references
            .iter()
            .enumerate()
            .map(|(r, factor)| {
                let nominal_rpm = [lp * factor, lp * factor * kappa];
                let noise_seed = settings.seed ^ ((k as u64 + 1) << 40) ^ (r as u64 + 1);
                let (records, _) = measure(&healthy, nominal_rpm, settings, noise_seed)?;
                Ok(FleetReference {
                    records,
                    nominal_rpm,
                })
            })
            .collect::<Result<Vec<_>, SimulationError>>()?;
        let points = reference_points(&references, settings)?;
        let mut shared: Option<([f64; 2], Population, Option<FleetTwin>)> = None;
        for (rub_fitted, rig) in [(false, &healthy), (true, &rubbing)] {
            let noise_seed = settings.seed ^ ((2 * k + usize::from(rub_fitted)) as u64 + 1) << 20;
            let (records, contact_fraction) = measure(rig, speeds_rpm, settings, noise_seed)?;
            let (_, speeds_hz) = refined(&records.spectra, speeds_rpm)?;
            let grid = on_speed_grid(speeds_hz.map(|f| f * 60.0));
            if shared.as_ref().is_none_or(|(g, _, _)| *g != grid) {
                let fresh = fleet_population(system, speeds_hz, settings, population, &points)?;
                let twin = (!references.is_empty())
                    .then(|| fleet_twin(system, &fresh, &references, &points))
                    .transpose()?;
                shared = Some((grid, fresh, twin));
            }
            let (_, judged, twin) = shared.as_ref().expect("simulated above");
            let sensors =
                diagnose_measurement(&records, speeds_rpm, settings, judged, twin.as_ref())?;
            let measurement = FleetMeasurement {
                rig: k,
                speeds_rpm,
                rub_fitted,
                contact_fraction,
                sensors,
            };
            on_measurement(&measurement);
            measurements.push(measurement);
        }
    }
    Ok(measurements)
}
