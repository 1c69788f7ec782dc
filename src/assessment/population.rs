//! A simulated population of one machine's family at fixed speeds: rigs drawn from its
//! declared uncertainty, each simulated healthy (its rub limiters removed) and rubbing (its
//! rub clearances drawn), recorded at the sensors with the family's sensor noise.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::features::LineReading;
use crate::model::{RigSampler, RotorSystem};
use crate::signal::{Spectrum, Window};
use crate::simulation::{Channel, Progress, SimulationError, SimulationRequest, simulate};

/// How a population is drawn and simulated.
#[derive(Debug, Clone, PartialEq)]
pub struct PopulationSettings {
    /// Rigs drawn; each is simulated twice.
    pub rigs: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Transient discarded before the record, s.
    pub transient_time: f64,
    /// Record length, s.
    pub record_time: f64,
    /// Sample rate of the record, Hz.
    pub sample_rate_hz: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Rigs in a default population: 32 rigs, 64 simulations.
pub const DEFAULT_RIGS: usize = 32;
/// Seed of the default population. The validation fleet draws with other seeds.
pub const DEFAULT_SEED: u64 = 0x5eed_f5a1;

impl Default for PopulationSettings {
    fn default() -> Self {
        Self {
            rigs: DEFAULT_RIGS,
            seed: DEFAULT_SEED,
            transient_time: 2.0,
            record_time: 2.0,
            sample_rate_hz: 2000.0,
            threads: std::thread::available_parallelism().map_or(2, |n| n.get().min(4)),
        }
    }
}

/// One simulation of a rig: each sensor's line reading and what its rub limiter saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    pub readings: Vec<LineReading>,
    /// Fraction of the record in contact (the first limiter's), 0 to 1.
    pub contact_fraction: f64,
    /// Largest normal force, N.
    pub max_normal_force: f64,
}

/// One rig of the family, healthy and rubbing.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub healthy: Response,
    pub rubbing: Response,
    /// Healthy at each of the population's reference points, in their order.
    pub references: Vec<Response>,
    /// The first rub limiter's drawn clearance, m.
    pub rub_clearance: f64,
}

/// Where a healthy reference of the machine was recorded: every rig is also simulated
/// healthy there, to be compared with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    /// LP and HP speed, rpm.
    pub speeds_rpm: [f64; 2],
    /// Record length, s.
    pub record_time: f64,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
}

/// A population at speeds `speeds_rpm` (LP, HP), recorded at `sensors`.
#[derive(Debug, Clone, PartialEq)]
pub struct Population {
    pub speeds_rpm: [f64; 2],
    pub sensors: Vec<Channel>,
    pub rigs: Vec<Rig>,
    /// Where each rig was also simulated healthy, to compare with the machine's references.
    pub references: Vec<ReferencePoint>,
    pub settings: PopulationSettings,
}

/// A record with white noise of `fraction` of its RMS, from `sampler`'s draws.
pub fn with_noise(mut samples: Vec<f64>, fraction: f64, sampler: &mut RigSampler) -> Vec<f64> {
    let count = samples.len().max(1) as f64;
    let mean = samples.iter().sum::<f64>() / count;
    let rms = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / count).sqrt();
    for x in &mut samples {
        // Box–Muller.
        let (u, v) = (1.0 - sampler.unit(), sampler.unit());
        *x += fraction * rms * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
    }
    samples
}

/// A simulation of `rig` at `speeds_rpm` (LP, HP) recording `sensors` for
/// `[transient, record]` seconds at `sample_rate_hz`, waveforms kept.
pub(super) fn recording_request(
    rig: &RotorSystem,
    [lp, hp]: [f64; 2],
    sensors: &[Channel],
    [transient, record]: [f64; 2],
    sample_rate_hz: f64,
) -> SimulationRequest {
    let speeds: BTreeMap<String, f64> = [
        (rig.rotors[0].id.clone(), lp),
        (rig.rotors[1].id.clone(), hp),
    ]
    .into();
    SimulationRequest {
        transient_time: transient,
        record_time: record,
        sample_rate_hz,
        channels: sensors.to_vec(),
        include_waveforms: true,
        ..SimulationRequest::at_speeds(speeds)
    }
}

/// The seed of work item `item`'s sensor noise.
fn noise_seed(seed: u64, item: usize) -> u64 {
    seed ^ 0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(item as u64 + 1)
}

/// Simulates `rig` at `point` after the population's transient: each sensor's reading with
/// noise.
fn respond(
    rig: &RotorSystem,
    point: &ReferencePoint,
    population: &Population,
    noise_seed: u64,
    cancel: &AtomicBool,
) -> Result<Response, SimulationError> {
    let [lp, hp] = point.speeds_rpm;
    let request = recording_request(
        rig,
        point.speeds_rpm,
        &population.sensors,
        [population.settings.transient_time, point.record_time],
        point.sample_rate_hz,
    );
    let result = simulate(
        rig,
        &request,
        Progress {
            report: &mut |_| {},
            cancel,
        },
    )?;
    let mut sampler = RigSampler::new(noise_seed);
    let (n1, n2) = (lp / 60.0, hp / 60.0);
    let noise = rig.uncertainty().noise;
    let readings = result
        .channels
        .into_iter()
        .map(|c| {
            let samples = with_noise(c.samples.unwrap_or_default(), noise, &mut sampler);
            let spectrum = Spectrum::new(&samples, point.sample_rate_hz, Window::Hann);
            LineReading::of(&spectrum, n1, n2)
        })
        .collect();
    let rub = result.rub.first();
    Ok(Response {
        readings,
        contact_fraction: rub.map_or(0.0, |r| r.contact_fraction),
        max_normal_force: rub.map_or(0.0, |r| r.max_normal_force),
    })
}

impl Population {
    /// Draws and simulates the population of `system`'s family (its declared uncertainty) at
    /// `speeds_rpm`, on `settings.threads` threads, reporting the fraction done.
    pub fn simulate(
        system: &RotorSystem,
        speeds_rpm: [f64; 2],
        sensors: Vec<Channel>,
        settings: PopulationSettings,
        progress: Progress<'_>,
    ) -> Result<Self, SimulationError> {
        Self::simulate_with_references(system, speeds_rpm, sensors, settings, Vec::new(), progress)
    }

    /// [`Population::simulate`], each rig also simulated healthy at every reference point.
    pub fn simulate_with_references(
        system: &RotorSystem,
        speeds_rpm: [f64; 2],
        sensors: Vec<Channel>,
        settings: PopulationSettings,
        references: Vec<ReferencePoint>,
        progress: Progress<'_>,
    ) -> Result<Self, SimulationError> {
        let uncertainty = system.uncertainty();
        let mut sampler = RigSampler::new(settings.seed);
        let rubbing = sampler.latin_rigs(system, &uncertainty, settings.rigs);
        let measured = ReferencePoint {
            speeds_rpm,
            record_time: settings.record_time,
            sample_rate_hz: settings.sample_rate_hz,
        };
        let mut population = Self {
            speeds_rpm,
            sensors,
            rigs: Vec::new(),
            references,
            settings,
        };
        // Rig k's work items are k·per (healthy), k·per + 1 (rubbing) and then healthy at each
        // reference point. Workers take the next item; this thread reports each one done.
        let per = 2 + population.references.len();
        let items = per * rubbing.len();
        let next = AtomicUsize::new(0);
        let results = Mutex::new(vec![None; items]);
        let (finished, done) = std::sync::mpsc::channel::<()>();
        std::thread::scope(|scope| {
            for _ in 0..population.settings.threads.max(1) {
                let finished = finished.clone();
                let (next, results, rubbing, population) = (&next, &results, &rubbing, &population);
                let measured = &measured;
                scope.spawn(move || {
                    loop {
                        let item = next.fetch_add(1, Ordering::Relaxed);
                        if item >= items {
                            break;
                        }
                        let (k, slot) = (item / per, item % per);
                        let mut rig = rubbing[k].clone();
                        if slot != 1 {
                            rig.rubs.clear();
                        }
                        let point = match slot {
                            0 | 1 => measured,
                            r => &population.references[r - 2],
                        };
                        let seed = noise_seed(population.settings.seed, item);
                        let response = respond(&rig, point, population, seed, progress.cancel);
                        results.lock().expect("no worker panics")[item] = Some(response);
                        let _ = finished.send(());
                    }
                });
            }
            drop(finished);
            for (count, ()) in done.iter().enumerate() {
                (progress.report)((count + 1) as f64 / items as f64);
            }
        });
        let mut responses = results.into_inner().expect("no worker panics").into_iter();
        for rig in &rubbing {
            let mut next = || responses.next().flatten().expect("every item ran");
            let healthy = next()?;
            let rubbing = next()?;
            let references = (2..per).map(|_| next()).collect::<Result<_, _>>()?;
            let rub_clearance = rig.rubs.first().map_or(f64::NAN, |r| r.clearance);
            population.rigs.push(Rig {
                healthy,
                rubbing,
                references,
                rub_clearance,
            });
        }
        Ok(population)
    }
}
