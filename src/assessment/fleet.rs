//! A validation fleet: rigs drawn from a machine's family with seeds of their own, at random
//! operating points, each measured healthy and rubbing and diagnosed as a user's upload would
//! be. Its rates are the method's false-alarm and detection rates on data it never trained on.

use std::sync::atomic::AtomicBool;

use super::features::LineReading;
use super::judge::assess;
use super::population::{
    Population, PopulationSettings, ReferencePoint, recording_request, with_noise,
};
use crate::diagnosis::{
    DEFAULT_SPEED_WINDOW, DiagnosisOptions, SpeedSource, Verdict, diagnose_spectrum,
};
use crate::model::{RigSampler, RotorSystem};
use crate::signal::{Spectrum, Window};
use crate::simulation::{Channel, Progress, SimulationError, simulate};

/// What the fleet draws.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSettings {
    pub rigs: usize,
    /// Seed of the fleet's rigs and speeds (not the population's).
    pub seed: u64,
    /// LP speed range, rpm.
    pub lp_rpm: (f64, f64),
    /// Speed ratio κ = N2/N1 range.
    pub kappa: (f64, f64),
    pub sensors: Vec<Channel>,
    /// The measurement's transient, record and sample rate.
    pub transient_time: f64,
    pub record_time: f64,
    pub sample_rate_hz: f64,
    /// Healthy references of each rig, as factors of its measurement's LP speed (same κ);
    /// empty: no references.
    pub references: Vec<f64>,
}

/// One sensor's verdicts on one measurement: the model's and the signal-only index's.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorVerdicts {
    pub node: u32,
    pub model: Verdict,
    /// The model's verdict conditioned on the rig's healthy references, when it has any.
    pub conditioned: Option<Verdict>,
    pub index: Verdict,
}

/// One measurement of the fleet.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetMeasurement {
    pub rig: usize,
    pub speeds_rpm: [f64; 2],
    /// Whether the rig's rub limiter was fitted.
    pub rub_fitted: bool,
    /// Fraction of the record in contact, 0 to 1.
    pub contact_fraction: f64,
    pub sensors: Vec<SensorVerdicts>,
}

/// Simulates one measurement of `rig` at `speeds_rpm`: each sensor's noisy record (the
/// family's noise, seeded by `noise_seed`) as a spectrum, and the record's contact fraction.
pub fn measure(
    rig: &RotorSystem,
    speeds_rpm: [f64; 2],
    settings: &FleetSettings,
    noise_seed: u64,
) -> Result<(Vec<Spectrum>, f64), SimulationError> {
    let request = recording_request(
        rig,
        speeds_rpm,
        &settings.sensors,
        [settings.transient_time, settings.record_time],
        settings.sample_rate_hz,
    );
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
    let spectra = result
        .channels
        .into_iter()
        .map(|c| {
            let samples = with_noise(c.samples.unwrap_or_default(), noise, &mut sampler);
            Spectrum::new(&samples, settings.sample_rate_hz, Window::Hann)
        })
        .collect();
    Ok((
        spectra,
        result.rub.first().map_or(0.0, |r| r.contact_fraction),
    ))
}

/// A healthy reference measurement: each sensor's spectrum, and its nominal speeds, rpm.
pub struct FleetReference {
    pub spectra: Vec<Spectrum>,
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

/// Diagnoses each sensor's spectrum with the nominal speeds, then against a population at
/// the refined speeds of the first sensor: alone, and conditioned on `references`.
pub fn diagnose_measurement(
    system: &RotorSystem,
    spectra: &[Spectrum],
    nominal_rpm: [f64; 2],
    settings: &FleetSettings,
    population: &PopulationSettings,
    references: &[FleetReference],
) -> Result<Vec<SensorVerdicts>, SimulationError> {
    let reports = reports_at(spectra, nominal_rpm)?;
    let speeds = &reports[0].speeds;
    let mut points = Vec::new();
    for reference in references {
        let refined = &reports_at(&reference.spectra[..1], reference.nominal_rpm)?[0].speeds;
        points.push(ReferencePoint {
            speeds_rpm: [refined.n1_hz * 60.0, refined.n2_hz * 60.0],
            record_time: settings.record_time,
            sample_rate_hz: settings.sample_rate_hz,
        });
    }
    let cancel = AtomicBool::new(false);
    let population = Population::simulate_with_references(
        system,
        [speeds.n1_hz * 60.0, speeds.n2_hz * 60.0],
        settings.sensors.clone(),
        population.clone(),
        points.clone(),
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )?;
    Ok(reports
        .into_iter()
        .zip(spectra)
        .enumerate()
        .map(|(k, (report, spectrum))| {
            let readings: Vec<LineReading> = references
                .iter()
                .zip(&points)
                .map(|(r, p)| {
                    LineReading::of(
                        &r.spectra[k],
                        p.speeds_rpm[0] / 60.0,
                        p.speeds_rpm[1] / 60.0,
                    )
                })
                .collect();
            SensorVerdicts {
                node: settings.sensors[k].node,
                model: assess(&population, k, spectrum, &report.verdict, &[]),
                conditioned: (!readings.is_empty())
                    .then(|| assess(&population, k, spectrum, &report.verdict, &readings)),
                index: report.verdict,
            }
        })
        .collect())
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
                let (spectra, _) = measure(&healthy, nominal_rpm, settings, noise_seed)?;
                Ok(FleetReference {
                    spectra,
                    nominal_rpm,
                })
            })
            .collect::<Result<Vec<_>, SimulationError>>()?;
        for (rub_fitted, rig) in [(false, &healthy), (true, &rubbing)] {
            let noise_seed = settings.seed ^ ((2 * k + usize::from(rub_fitted)) as u64 + 1) << 20;
            let (spectra, contact_fraction) = measure(rig, speeds_rpm, settings, noise_seed)?;
            let sensors = diagnose_measurement(
                system,
                &spectra,
                speeds_rpm,
                settings,
                population,
                &references,
            )?;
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
