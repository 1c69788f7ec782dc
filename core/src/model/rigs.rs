//! The rigs of a machine's family: a declared system with each factor of its [`Uncertainty`]
//! applied, drawn at random ([`RigSampler`]) or at given points of the unit cube
//! ([`Uncertainty::rig_at`]).

use std::f64::consts::TAU;

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::system::{BearingKind, RotorSystem};
use super::uncertainty::{FactorRange, Uncertainty};

/// A uniform draw in [0, 1).
fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A seeded source of the family's draws: the same seed gives the same rigs.
pub struct RigSampler {
    rng: Xoshiro256PlusPlus,
}

impl RigSampler {
    /// A sampler seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// A uniform draw in [0, 1).
    pub fn unit(&mut self) -> f64 {
        unit(&mut self.rng)
    }

    /// One rig of `system`'s family under `uncertainty`: every factor drawn once. The rub
    /// limiters are kept (with their clearances drawn); remove them for a healthy rig.
    pub fn rig(&mut self, system: &RotorSystem, uncertainty: &Uncertainty) -> RotorSystem {
        let rng = &mut self.rng;
        uncertainty.apply(system, &mut || unit(rng))
    }

    /// `count` points of the unit cube of `dimensions` factors on a Latin hypercube: each
    /// factor's range cut into `count` equal strata and every stratum drawn once, in a random
    /// order per factor, so that a small population reaches both ends of every range.
    pub fn latin_units(&mut self, dimensions: usize, count: usize) -> Vec<Vec<f64>> {
        let rng = &mut self.rng;
        let strata: Vec<Vec<usize>> = (0..dimensions)
            .map(|_| {
                // Fisher–Yates.
                let mut order: Vec<usize> = (0..count).collect();
                for k in (1..count).rev() {
                    order.swap(k, (unit(rng) * (k + 1) as f64) as usize % (k + 1));
                }
                order
            })
            .collect();
        (0..count)
            .map(|i| {
                strata
                    .iter()
                    .map(|order| (order[i] as f64 + unit(rng)) / count as f64)
                    .collect()
            })
            .collect()
    }

    /// A standard normal draw (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (1.0 - self.unit(), self.unit());
        (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
    }
}
impl Uncertainty {
    /// The rig of `system`'s family at `units`: one value in [0, 1] per factor, in the order
    /// of [`Uncertainty::factors`]; 0 is a factor's low end, 1 its high end.
    pub fn rig_at(&self, system: &RotorSystem, units: &[f64]) -> RotorSystem {
        let mut next = units.iter();
        self.apply(system, &mut || *next.next().unwrap_or(&0.5))
    }

    /// Each factor, in the order [`Uncertainty::rig_at`] reads them: its name (the element's
    /// path in the rotor system and the uncertain quantity, `unbalances[0].eccentricity`,
    /// `bearings[B1].radial_clearance`) and its range (of the multiplier, or of the added
    /// angle for a phase, rad).
    pub fn factors(&self, system: &RotorSystem) -> Vec<(String, FactorRange)> {
        let mut factors = Vec::new();
        for i in 0..system.unbalances.len() {
            factors.push((format!("unbalances[{i}].eccentricity"), self.eccentricity));
            let phase = FactorRange::new(0.0, self.phase_spread);
            factors.push((format!("unbalances[{i}].phase"), phase));
        }
        for n in &system.nodes {
            factors.push((format!("nodes[{}].damping", n.id), self.damping));
        }
        for i in 0..system.shaft_segments.len() {
            factors.push((
                format!("shaft_segments[{i}].stiffness"),
                self.shaft_stiffness,
            ));
        }
        for p in &system.pedestals {
            factors.push((
                format!("pedestals[{}].stiffness", p.id),
                self.pedestal_stiffness,
            ));
        }
        for b in &system.bearings {
            if matches!(b.kind, BearingKind::Ball { .. }) {
                let id = &b.id;
                factors.push((
                    format!("bearings[{id}].contact_stiffness"),
                    self.bearing_contact_stiffness,
                ));
                factors.push((
                    format!("bearings[{id}].radial_clearance"),
                    self.bearing_clearance,
                ));
            }
        }
        for i in 0..system.rubs.len() {
            factors.push((format!("rubs[{i}].clearance"), self.rub_clearance));
        }
        factors
    }

    /// `system` with every factor applied, each from one draw of `unit` (uniform in [0, 1)),
    /// in a fixed order.
    fn apply(&self, system: &RotorSystem, unit: &mut dyn FnMut() -> f64) -> RotorSystem {
        let mut rig = system.clone();
        let mut draw = |range: &FactorRange| range.low + (range.high - range.low) * unit();
        for u in &mut rig.unbalances {
            u.eccentricity *= draw(&self.eccentricity);
            u.phase = (u.phase + draw(&FactorRange::new(0.0, self.phase_spread))) % TAU;
        }
        for n in &mut rig.nodes {
            n.damping *= draw(&self.damping);
        }
        for s in &mut rig.shaft_segments {
            s.stiffness *= draw(&self.shaft_stiffness);
        }
        for p in &mut rig.pedestals {
            p.stiffness *= draw(&self.pedestal_stiffness);
        }
        for b in &mut rig.bearings {
            if let BearingKind::Ball {
                contact_stiffness,
                radial_clearance,
                ..
            } = &mut b.kind
            {
                *contact_stiffness *= draw(&self.bearing_contact_stiffness);
                *radial_clearance *= draw(&self.bearing_clearance);
            }
        }
        for r in &mut rig.rubs {
            r.clearance *= draw(&self.rub_clearance);
        }
        rig
    }
}
