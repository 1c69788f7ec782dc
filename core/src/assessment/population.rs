//! A simulated population of one machine's family at fixed speeds: rigs drawn from its
//! declared uncertainty, each simulated healthy (its rub limiters removed) and rubbing (its
//! rub clearances drawn), recorded at the sensors with the family's sensor noise.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use super::features::LineReading;
use crate::model::{RigSampler, RotorSystem};
use crate::simulation::{
    Channel, Progress, RubResult, SimulationError, SimulationRequest, SolverSettings, Start,
    parallel_map, simulate,
};

/// How a population is drawn and simulated.
#[derive(Debug, Clone, PartialEq)]
pub struct PopulationSettings {
    /// Rigs drawn on a Latin hypercube; each is simulated twice.
    pub rigs: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Transient discarded before the record, s, from the static equilibrium.
    pub transient_time: f64,
    /// Record length, s.
    pub record_time: f64,
    /// Sample rate of the record, Hz.
    pub sample_rate_hz: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Rigs in a default population: 128 rigs, 256 simulations. Against 64, the same held-out
/// rigs at four operating points read rub falsely at node 5 in 0 of 224 healthy records
/// instead of 6, with as many rubs found (`examples/fixed_point_fleet`, docs/validation.md).
pub const DEFAULT_RIGS: usize = 128;
/// Seed of the default population. The validation fleet draws with other seeds.
pub const DEFAULT_SEED: u64 = 0x5eed_f5a1;
/// Transient of a population's simulation, s, started at the static equilibrium. The
/// preset's response is within 0.1% of its steady state after 0.41 s from there at the
/// paper's point (`cargo bench --bench transient`); what a shorter transient leaves is far
/// inside the family's spread of line ratios (docs/performance.md, "The population's
/// budget").
pub const POPULATION_TRANSIENT: f64 = 0.5;

impl Default for PopulationSettings {
    fn default() -> Self {
        Self {
            rigs: DEFAULT_RIGS,
            seed: DEFAULT_SEED,
            transient_time: POPULATION_TRANSIENT,
            record_time: 2.0,
            sample_rate_hz: 2000.0,
            threads: std::thread::available_parallelism().map_or(2, |n| n.get().min(4)),
        }
    }
}

/// One simulation of a rig: each sensor's line reading and what its rub limiter saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Each sensor's line reading, in the population's sensor order.
    pub readings: Vec<LineReading>,
    /// Fraction of the record in contact, 0 to 1: the limiter in contact longest.
    pub contact_fraction: f64,
    /// Largest normal force at that limiter, N.
    pub max_normal_force: f64,
    /// The node of that limiter; none when no limiter touched.
    pub touching_node: Option<u32>,
}

/// One rig of the family, healthy and rubbing.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The rig without its rub limiter.
    pub healthy: Response,
    /// The rig with its rub limiter.
    pub rubbing: Response,
    /// Healthy at each of the population's reference points, in their order.
    pub references: Vec<Response>,
    /// The first rub limiter's drawn clearance, m.
    pub rub_clearance: f64,
    /// Where the rig lies in the family: each factor's place in its range, 0 to 1, in the
    /// order of [`crate::model::Uncertainty::factors`].
    pub units: Vec<f64>,
    /// The rig's importance weight against the family's declared (uniform) uncertainty:
    /// 1 for a rig of the Latin hypercube, prior ÷ proposal for one drawn near references.
    pub prior_weight: f64,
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
    /// LP and HP speed the rigs were simulated at, rpm.
    pub speeds_rpm: [f64; 2],
    /// The sensors every response is read at.
    pub sensors: Vec<Channel>,
    /// The rigs, first the Latin hypercube's, then any drawn near references.
    pub rigs: Vec<Rig>,
    /// Where each rig was also simulated healthy, to compare with the machine's references.
    pub references: Vec<ReferencePoint>,
    /// How the population was drawn and simulated.
    pub settings: PopulationSettings,
    /// Simulations run: fewer than rigs × (2 + references) where a rubbing rig never touched
    /// its limiter and its run stood for its healthy one.
    pub simulations: usize,
}

/// A record with white noise of `fraction` of its RMS, from `sampler`'s draws.
pub fn with_noise(mut samples: Vec<f64>, fraction: f64, sampler: &mut RigSampler) -> Vec<f64> {
    let count = samples.len().max(1) as f64;
    let mean = samples.iter().sum::<f64>() / count;
    let rms = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / count).sqrt();
    for x in &mut samples {
        *x += fraction * rms * sampler.normal();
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
        start: Start::StaticEquilibrium,
        solver: population_solver(),
        ..SimulationRequest::at_speeds(speeds)
    }
}

/// The integrator's settings of a population's simulations: the engine's defaults with the
/// tolerances of the accuracy budget (docs/performance.md, "The population's budget").
pub fn population_solver() -> SolverSettings {
    SolverSettings {
        rtol: POPULATION_RTOL,
        atol_velocity: POPULATION_ATOL_VELOCITY,
        ..SolverSettings::default()
    }
}

/// Relative tolerance of a population's simulations.
pub const POPULATION_RTOL: f64 = 1e-6;
/// Absolute tolerance on velocities of a population's simulations, m/s: ten times the
/// engine's default, the loosest that keeps the accuracy budget (docs/performance.md, "The
/// population's budget": every line within 0.05% of RK4 at 2 µs, the contact fraction within
/// 2%, at the points `tests/it/engine/budget.rs` checks).
pub const POPULATION_ATOL_VELOCITY: f64 = 3e-8;

/// The seed of work item `item`'s sensor noise.
fn noise_seed(seed: u64, item: usize) -> u64 {
    seed ^ 0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(item as u64 + 1)
}

/// A rig's simulated record at one point: each sensor's samples, and its limiters' results.
struct Recorded {
    samples: Vec<Vec<f64>>,
    rub: Vec<RubResult>,
}

impl Recorded {
    /// Whether any limiter was touched, the transient included: if not, the run was the rig's
    /// run without its limiters, step for step.
    fn touched(&self) -> bool {
        self.rub.iter().any(|r| r.first_contact_time.is_some())
    }

    /// The record read at `point` with the family's sensor noise drawn from `noise_seed`.
    fn response(&self, rig: &RotorSystem, point: &ReferencePoint, noise_seed: u64) -> Response {
        let mut sampler = RigSampler::new(noise_seed);
        let [n1, n2] = point.speeds_rpm.map(|rpm| rpm / 60.0);
        let noise = rig.uncertainty().noise;
        let readings = self
            .samples
            .iter()
            .map(|samples| {
                let samples = with_noise(samples.clone(), noise, &mut sampler);
                LineReading::of_record(&samples, point.sample_rate_hz, n1, n2)
            })
            .collect();
        let rub = self
            .rub
            .iter()
            .max_by(|a, b| a.contact_fraction.total_cmp(&b.contact_fraction));
        Response {
            readings,
            contact_fraction: rub.map_or(0.0, |r| r.contact_fraction),
            max_normal_force: rub.map_or(0.0, |r| r.max_normal_force),
            touching_node: rub.filter(|r| r.contact_fraction > 0.0).map(|r| r.node),
        }
    }
}

/// Simulates `rig` at `point` after the population's transient.
fn record_at(
    rig: &RotorSystem,
    point: &ReferencePoint,
    population: &Population,
    cancel: &AtomicBool,
) -> Result<Recorded, SimulationError> {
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
    let samples = result
        .channels
        .into_iter()
        .map(|c| c.samples.unwrap_or_default())
        .collect();
    Ok(Recorded {
        samples,
        rub: result.rub,
    })
}

/// `rig` without its rub limiters.
fn without_limiters(rig: &RotorSystem) -> RotorSystem {
    RotorSystem {
        rubs: Vec::new(),
        ..rig.clone()
    }
}

/// What one worker simulates for one rig: at the measured point rubbing, then healthy (the
/// rubbing run's own record when its limiters were never touched, with fresh noise); or
/// healthy at one reference point.
enum WorkItem<'p> {
    Measured {
        rig: &'p RotorSystem,
        point: &'p ReferencePoint,
    },
    Reference {
        rig: &'p RotorSystem,
        point: &'p ReferencePoint,
    },
}

/// Simulates `item`: its responses, each with its own noise, and the simulations run. `first`
/// numbers the first response's noise seed, the next ones count on (healthy, then rubbing).
fn simulate_item(
    item: &WorkItem<'_>,
    population: &Population,
    first: u64,
    cancel: &AtomicBool,
) -> Result<(Vec<Response>, usize), SimulationError> {
    let seed = |slot: usize| noise_seed(population.settings.seed, first as usize + slot);
    match *item {
        WorkItem::Measured { rig, point } => {
            let rubbing = record_at(rig, point, population, cancel)?;
            let healthy_rig = without_limiters(rig);
            let (healthy, runs) = if rubbing.touched() {
                (record_at(&healthy_rig, point, population, cancel)?, 2)
            } else {
                let untouched = Recorded {
                    samples: rubbing.samples.clone(),
                    rub: Vec::new(),
                };
                (untouched, 1)
            };
            let responses = vec![
                healthy.response(&healthy_rig, point, seed(0)),
                rubbing.response(rig, point, seed(1)),
            ];
            Ok((responses, runs))
        }
        WorkItem::Reference { rig, point } => {
            let healthy_rig = without_limiters(rig);
            let healthy = record_at(&healthy_rig, point, population, cancel)?;
            Ok((vec![healthy.response(&healthy_rig, point, seed(0))], 1))
        }
    }
}

/// Runs `items` on the population's threads ([`parallel_map`]), reporting the share done;
/// results in the items' order. Item `k`'s first noise seed is `seeds[k]`.
fn run_items(
    items: &[WorkItem<'_>],
    seeds: &[u64],
    population: &Population,
    progress: Progress<'_>,
) -> Vec<Result<(Vec<Response>, usize), SimulationError>> {
    let Progress { report, cancel } = progress;
    let numbered: Vec<(&WorkItem<'_>, u64)> = items.iter().zip(seeds.iter().copied()).collect();
    let total = items.len().max(1) as f64;
    let work =
        |&(item, first): &(&WorkItem<'_>, u64)| simulate_item(item, population, first, cancel);
    let arrived = |done: usize, _: &Result<(Vec<Response>, usize), SimulationError>| {
        report(done as f64 / total);
        true
    };
    parallel_map(&numbered, population.settings.threads, work, arrived)
        .into_iter()
        .map(|r| r.expect("every item runs: the map is never stopped"))
        .collect()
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
        let dimensions = uncertainty.factors(system).len();
        let units = RigSampler::new(settings.seed).latin_units(dimensions, settings.rigs);
        let mut population = Self {
            speeds_rpm,
            sensors,
            rigs: Vec::new(),
            references,
            settings,
            simulations: 0,
        };
        population.add_rigs(
            system,
            units.into_iter().map(|u| (u, 1.0)).collect(),
            progress,
        )?;
        Ok(population)
    }

    /// The population recorded at sensors `set` only (indices into its sensors, in that
    /// order): the same rigs and simulations.
    pub fn channels(&self, set: &[usize]) -> Self {
        let pick = |r: &Response| Response {
            readings: set.iter().map(|&k| r.readings[k].clone()).collect(),
            ..r.clone()
        };
        Self {
            sensors: set.iter().map(|&k| self.sensors[k]).collect(),
            rigs: self
                .rigs
                .iter()
                .map(|rig| Rig {
                    healthy: pick(&rig.healthy),
                    rubbing: pick(&rig.rubbing),
                    references: rig.references.iter().map(pick).collect(),
                    ..rig.clone()
                })
                .collect(),
            ..self.clone()
        }
    }

    /// The measurement's own point: the population's speeds, record and rate.
    fn measured_point(&self) -> ReferencePoint {
        ReferencePoint {
            speeds_rpm: self.speeds_rpm,
            record_time: self.settings.record_time,
            sample_rate_hz: self.settings.sample_rate_hz,
        }
    }

    /// Simulates the rigs at `draws` (each a point of the unit cube of the family's factors
    /// and its importance weight) healthy and rubbing at the population's speeds and healthy
    /// at every reference point, and adds them.
    pub fn add_rigs(
        &mut self,
        system: &RotorSystem,
        draws: Vec<(Vec<f64>, f64)>,
        progress: Progress<'_>,
    ) -> Result<(), SimulationError> {
        let uncertainty = system.uncertainty();
        let rigs: Vec<RotorSystem> = draws
            .iter()
            .map(|(units, _)| uncertainty.rig_at(system, units))
            .collect();
        let measured = self.measured_point();
        // Rig k's items: at the measured point (its healthy and rubbing responses), then
        // healthy at each reference point. Its responses' noise seeds count on from
        // `per × k`, healthy first, as they always have.
        let per = 2 + self.references.len();
        let offset = self.rigs.len() * per;
        let mut items = Vec::new();
        let mut seeds = Vec::new();
        for (k, rig) in rigs.iter().enumerate() {
            let first = offset + k * per;
            items.push(WorkItem::Measured {
                rig,
                point: &measured,
            });
            seeds.push(first as u64);
            for (r, point) in self.references.iter().enumerate() {
                items.push(WorkItem::Reference { rig, point });
                seeds.push((first + 2 + r) as u64);
            }
        }
        let answers = run_items(&items, &seeds, self, progress);
        let simulated: usize = answers.iter().flatten().map(|(_, runs)| runs).sum();
        let mut responses = answers
            .into_iter()
            .map(|a| a.map(|(responses, _)| responses));
        let mut added = Vec::new();
        for (rig, (units, prior_weight)) in rigs.iter().zip(draws) {
            let mut pair = responses.next().expect("every item ran")?.into_iter();
            let healthy = pair.next().expect("a measured item answers healthy");
            let rubbing = pair.next().expect("and rubbing");
            let references = (0..self.references.len())
                .map(|_| {
                    let answer = responses.next().expect("every item ran")?;
                    Ok(answer.into_iter().next().expect("a reference item answers"))
                })
                .collect::<Result<_, SimulationError>>()?;
            added.push(Rig {
                healthy,
                rubbing,
                references,
                rub_clearance: rig.rubs.first().map_or(f64::NAN, |r| r.clearance),
                units,
                prior_weight,
            });
        }
        self.rigs.extend(added);
        self.simulations += simulated;
        Ok(())
    }
}

/// The features of `response` at `sensors`, side by side.
pub(super) fn row_of(response: &Response, sensors: &[usize]) -> Vec<f64> {
    sensors
        .iter()
        .flat_map(|&s| response.readings[s].features.iter().copied())
        .collect()
}
