//! Validation: from the JSON description to the simulation's internal form.
//!
//! [`Model::new`] checks every number and every reference of a [`RotorSystem`] and lays the
//! system out as degrees of freedom: each node and then each pedestal is a *body* with two
//! degrees of freedom, x at `2 b` and y at `2 b + 1`. Every error names the offending field by
//! its JSON path (`nodes[3].mass`, `bearings[1].outer`).

use std::collections::{HashMap, HashSet};

use super::error::ModelError;
use super::system::{BearingKind, ContactBody, RotorSystem, Support};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// A linear spring-damper between body `a` and body `b` (or ground when `b` is `None`): shaft
/// segments, linear bearings and pedestal supports.
#[derive(Debug, Clone, PartialEq)]
pub struct Spring {
    /// One end's body.
    pub a: usize,
    /// The other end's body; `None` is ground.
    pub b: Option<usize>,
    /// Stiffness, N/m.
    pub stiffness: f64,
    /// Damping, N·s/m.
    pub damping: f64,
}

/// A validated ball bearing.
#[derive(Debug, Clone, PartialEq)]
pub struct BallBearing {
    /// The bearing's id in the rotor system.
    pub id: String,
    /// Body of the inner race.
    pub inner: usize,
    /// Body of the outer race; `None` is ground.
    pub outer: Option<usize>,
    /// Hertzian contact stiffness of a ball, N/m^1.5.
    pub contact_stiffness: f64,
    /// Radial clearance, m.
    pub radial_clearance: f64,
    /// Number of balls.
    pub balls: u32,
    /// Rotor carrying the inner race.
    pub inner_rotor: usize,
    /// Rotor carrying the outer race; `None` for a pedestal or ground.
    pub outer_rotor: Option<usize>,
    /// Inner race radius R_i, m.
    pub inner_race_radius: f64,
    /// Outer race radius R_o, m.
    pub outer_race_radius: f64,
}

/// Cage speed (ω_in R_i + ω_out R_o) / (R_i + R_o) of a ball bearing whose races turn at
/// `inner` and `outer` (docs/model.md §2.1), in the speeds' unit.
pub fn cage_speed(inner: f64, outer: f64, inner_race_radius: f64, outer_race_radius: f64) -> f64 {
    (inner * inner_race_radius + outer * outer_race_radius)
        / (inner_race_radius + outer_race_radius)
}

impl BallBearing {
    /// Cage speed ω_c, rad/s, for rotor speeds in rad/s.
    pub fn cage_speed(&self, rotor_speeds: &[f64]) -> f64 {
        cage_speed(
            rotor_speeds[self.inner_rotor],
            self.outer_rotor.map_or(0.0, |r| rotor_speeds[r]),
            self.inner_race_radius,
            self.outer_race_radius,
        )
    }
}

/// A validated unbalance.
#[derive(Debug, Clone, PartialEq)]
pub struct UnbalanceLoad {
    /// The body it acts on.
    pub body: usize,
    /// The rotor whose speed turns it.
    pub rotor: usize,
    /// m e, kg·m.
    pub mass_eccentricity: f64,
    /// Its angle at t = 0, rad.
    pub phase: f64,
}

/// A validated rub limiter.
#[derive(Debug, Clone, PartialEq)]
pub struct Rub {
    /// The node's id in the rotor system.
    pub node: u32,
    /// The node's body.
    pub body: usize,
    /// The node's rotor.
    pub rotor: usize,
    /// Radial clearance to the limiter, m.
    pub clearance: f64,
    /// k_c, N/m^1.5.
    pub contact_stiffness: f64,
    /// Coefficient of restitution, dimensionless.
    pub restitution: f64,
    /// Coulomb friction coefficient, dimensionless.
    pub friction_coefficient: f64,
    /// Floor v_min on the impact speed, m/s.
    pub min_impact_speed: f64,
}

/// A rotor system checked and laid out for simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Rotor ids in the order given; speeds are indexed alike.
    pub rotor_ids: Vec<String>,
    /// Node ids in the order given; node `k` is body `k`.
    pub node_ids: Vec<u32>,
    /// Rotor index of each node.
    pub node_rotor: Vec<usize>,
    /// Pedestal ids; pedestal `k` is body `node_ids.len() + k`.
    pub pedestal_ids: Vec<String>,
    /// Mass of each body, kg.
    pub mass: Vec<f64>,
    /// Absolute damping of each body (to the inertial frame), N·s/m.
    pub damping: Vec<f64>,
    /// Shaft segments, linear bearings and pedestal supports.
    pub springs: Vec<Spring>,
    /// Ball bearings.
    pub ball_bearings: Vec<BallBearing>,
    /// Unbalances.
    pub unbalances: Vec<UnbalanceLoad>,
    /// Rub limiters.
    pub rubs: Vec<Rub>,
    /// Whether gravity acts (in −y).
    pub gravity: bool,
}

struct Checker;

impl Checker {
    fn finite(field: impl Fn() -> String, value: f64) -> Result<f64, ModelError> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(ModelError::NotFinite {
                field: field(),
                value,
            })
        }
    }

    fn positive(field: impl Fn() -> String, value: f64) -> Result<f64, ModelError> {
        Self::finite(&field, value)?;
        if value > 0.0 {
            Ok(value)
        } else {
            Err(ModelError::NotPositive {
                field: field(),
                value,
            })
        }
    }

    fn non_negative(field: impl Fn() -> String, value: f64) -> Result<f64, ModelError> {
        Self::finite(&field, value)?;
        if value >= 0.0 {
            Ok(value)
        } else {
            Err(ModelError::Negative {
                field: field(),
                value,
            })
        }
    }

    fn within(
        field: impl Fn() -> String,
        value: f64,
        min: f64,
        max: f64,
    ) -> Result<f64, ModelError> {
        Self::finite(&field, value)?;
        if (min..=max).contains(&value) {
            Ok(value)
        } else {
            Err(ModelError::OutOfRange {
                field: field(),
                value,
                min,
                max,
            })
        }
    }

    fn contact_body(path: &str, body: &ContactBody) -> Result<(), ModelError> {
        Self::positive(|| format!("{path}.elastic_modulus"), body.elastic_modulus)?;
        // Poisson's ratio of a stable isotropic solid lies in (−1, 0.5].
        Self::within(
            || format!("{path}.poisson_ratio"),
            body.poisson_ratio,
            -1.0,
            0.5,
        )?;
        Self::positive(|| format!("{path}.radius"), body.radius)?;
        Ok(())
    }
}

/// Rotor and node lookup built once per validation.
struct Ids {
    rotors: HashMap<String, usize>,
    nodes: HashMap<u32, usize>,
    pedestals: HashMap<String, usize>,
}

impl Ids {
    fn node(&self, field: impl Fn() -> String, id: u32) -> Result<usize, ModelError> {
        self.nodes
            .get(&id)
            .copied()
            .ok_or_else(|| ModelError::UnknownId {
                field: field(),
                kind: "node",
                id: id.to_string(),
            })
    }
}

impl Model {
    /// Checks `system` and lays it out for simulation, element by element: rotors, nodes,
    /// pedestals, shaft segments, unbalances, bearings, rub limiters. The first fault found is
    /// the error, with its field.
    pub fn new(system: &RotorSystem) -> Result<Self, ModelError> {
        let mut layout = Layout::rotors(system)?;
        layout.nodes()?;
        layout.pedestals()?;
        layout.shaft_segments()?;
        let unbalances = layout.unbalances()?;
        let ball_bearings = layout.bearings()?;
        let rubs = layout.rubs()?;
        if let Some(uncertainty) = &system.uncertainty {
            uncertainty.check("uncertainty")?;
        }
        Ok(Self {
            rotor_ids: system.rotors.iter().map(|r| r.id.clone()).collect(),
            node_ids: system.nodes.iter().map(|n| n.id).collect(),
            pedestal_ids: system.pedestals.iter().map(|p| p.id.clone()).collect(),
            node_rotor: layout.node_rotor,
            mass: layout.mass,
            damping: layout.damping,
            springs: layout.springs,
            ball_bearings,
            unbalances,
            rubs,
            gravity: system.gravity,
        })
    }
}

/// A model being laid out: the ids seen so far, the bodies' masses and dampings (nodes, then
/// pedestals), each node's rotor, and the linear springs.
struct Layout<'s> {
    system: &'s RotorSystem,
    ids: Ids,
    mass: Vec<f64>,
    damping: Vec<f64>,
    node_rotor: Vec<usize>,
    springs: Vec<Spring>,
}

impl<'s> Layout<'s> {
    /// Starts a layout with the rotors: at least one, and at least one node.
    fn rotors(system: &'s RotorSystem) -> Result<Self, ModelError> {
        if system.rotors.is_empty() {
            return Err(ModelError::Empty {
                field: "rotors".into(),
                kind: "rotor",
            });
        }
        if system.nodes.is_empty() {
            return Err(ModelError::Empty {
                field: "nodes".into(),
                kind: "node",
            });
        }
        let mut ids = Ids {
            rotors: HashMap::new(),
            nodes: HashMap::new(),
            pedestals: HashMap::new(),
        };
        for (k, rotor) in system.rotors.iter().enumerate() {
            if ids.rotors.insert(rotor.id.clone(), k).is_some() {
                return Err(ModelError::DuplicateId {
                    field: format!("rotors[{k}].id"),
                    kind: "rotor",
                    id: rotor.id.clone(),
                });
            }
        }
        let bodies = system.nodes.len() + system.pedestals.len();
        Ok(Self {
            system,
            ids,
            mass: Vec::with_capacity(bodies),
            damping: Vec::with_capacity(bodies),
            node_rotor: Vec::with_capacity(system.nodes.len()),
            springs: Vec::new(),
        })
    }

    fn nodes(&mut self) -> Result<(), ModelError> {
        for (k, node) in self.system.nodes.iter().enumerate() {
            let path = format!("nodes[{k}]");
            if self.ids.nodes.insert(node.id, k).is_some() {
                return Err(ModelError::DuplicateId {
                    field: format!("{path}.id"),
                    kind: "node",
                    id: node.id.to_string(),
                });
            }
            let rotor = *self
                .ids
                .rotors
                .get(&node.rotor)
                .ok_or_else(|| ModelError::UnknownId {
                    field: format!("{path}.rotor"),
                    kind: "rotor",
                    id: node.rotor.clone(),
                })?;
            self.node_rotor.push(rotor);
            self.mass
                .push(Checker::positive(|| format!("{path}.mass"), node.mass)?);
            self.damping.push(Checker::non_negative(
                || format!("{path}.damping"),
                node.damping,
            )?);
        }
        Ok(())
    }

    fn pedestals(&mut self) -> Result<(), ModelError> {
        let n_nodes = self.system.nodes.len();
        for (k, pedestal) in self.system.pedestals.iter().enumerate() {
            let path = format!("pedestals[{k}]");
            let body = n_nodes + k;
            if self
                .ids
                .pedestals
                .insert(pedestal.id.clone(), body)
                .is_some()
            {
                return Err(ModelError::DuplicateId {
                    field: format!("{path}.id"),
                    kind: "pedestal",
                    id: pedestal.id.clone(),
                });
            }
            self.mass
                .push(Checker::positive(|| format!("{path}.mass"), pedestal.mass)?);
            // A pedestal's damper to ground acts on its absolute velocity.
            self.damping.push(Checker::non_negative(
                || format!("{path}.damping"),
                pedestal.damping,
            )?);
            self.springs.push(Spring {
                a: body,
                b: None,
                stiffness: Checker::non_negative(
                    || format!("{path}.stiffness"),
                    pedestal.stiffness,
                )?,
                damping: 0.0,
            });
        }
        Ok(())
    }

    fn shaft_segments(&mut self) -> Result<(), ModelError> {
        for (k, segment) in self.system.shaft_segments.iter().enumerate() {
            let path = format!("shaft_segments[{k}]");
            let [first, second] = segment.nodes;
            let a = self.ids.node(|| format!("{path}.nodes[0]"), first)?;
            let b = self.ids.node(|| format!("{path}.nodes[1]"), second)?;
            if a == b {
                return Err(ModelError::SegmentJoinsNodeToItself {
                    field: format!("{path}.nodes"),
                    node: first,
                });
            }
            if self.node_rotor[a] != self.node_rotor[b] {
                return Err(ModelError::SegmentJoinsRotors {
                    field: format!("{path}.nodes"),
                    first: self.system.rotors[self.node_rotor[a]].id.clone(),
                    second: self.system.rotors[self.node_rotor[b]].id.clone(),
                });
            }
            self.springs.push(Spring {
                a,
                b: Some(b),
                stiffness: Checker::non_negative(
                    || format!("{path}.stiffness"),
                    segment.stiffness,
                )?,
                damping: 0.0,
            });
        }
        Ok(())
    }

    fn unbalances(&self) -> Result<Vec<UnbalanceLoad>, ModelError> {
        let mut unbalances = Vec::with_capacity(self.system.unbalances.len());
        for (k, unbalance) in self.system.unbalances.iter().enumerate() {
            let path = format!("unbalances[{k}]");
            let body = self.ids.node(|| format!("{path}.node"), unbalance.node)?;
            let eccentricity =
                Checker::non_negative(|| format!("{path}.eccentricity"), unbalance.eccentricity)?;
            unbalances.push(UnbalanceLoad {
                body,
                rotor: self.node_rotor[body],
                mass_eccentricity: self.mass[body] * eccentricity,
                phase: Checker::finite(|| format!("{path}.phase"), unbalance.phase)?,
            });
        }
        Ok(unbalances)
    }

    /// The bearings: linear ones join the springs, ball bearings are returned.
    fn bearings(&mut self) -> Result<Vec<BallBearing>, ModelError> {
        let mut ball_bearings = Vec::new();
        let mut bearing_ids = HashSet::new();
        for (k, bearing) in self.system.bearings.iter().enumerate() {
            let path = format!("bearings[{k}]");
            if !bearing_ids.insert(bearing.id.as_str()) {
                return Err(ModelError::DuplicateId {
                    field: format!("{path}.id"),
                    kind: "bearing",
                    id: bearing.id.clone(),
                });
            }
            let inner = self.ids.node(|| format!("{path}.inner"), bearing.inner)?;
            let (outer, outer_rotor) = self.outer_race(&path, &bearing.outer, inner)?;
            match &bearing.kind {
                BearingKind::Linear { stiffness, damping } => self.springs.push(Spring {
                    a: inner,
                    b: outer,
                    stiffness: Checker::non_negative(|| format!("{path}.stiffness"), *stiffness)?,
                    damping: Checker::non_negative(|| format!("{path}.damping"), *damping)?,
                }),
                BearingKind::Ball { .. } => ball_bearings.push(self.ball_bearing(
                    &path,
                    bearing,
                    [inner, self.node_rotor[inner]],
                    (outer, outer_rotor),
                )?),
            }
        }
        Ok(ball_bearings)
    }

    /// The body carrying a bearing's outer race (none for ground) and its rotor (none for a
    /// pedestal or ground).
    fn outer_race(
        &self,
        path: &str,
        support: &Support,
        inner: usize,
    ) -> Result<(Option<usize>, Option<usize>), ModelError> {
        match support {
            Support::Ground => Ok((None, None)),
            Support::Node(id) => {
                let body = self.ids.node(|| format!("{path}.outer.node"), *id)?;
                let inner_rotor = self.node_rotor[inner];
                if self.node_rotor[body] == inner_rotor {
                    return Err(ModelError::RacesOnSameRotor {
                        field: format!("{path}.outer"),
                        rotor: self.system.rotors[inner_rotor].id.clone(),
                    });
                }
                Ok((Some(body), Some(self.node_rotor[body])))
            }
            Support::Pedestal(id) => {
                let body = *self
                    .ids
                    .pedestals
                    .get(id)
                    .ok_or_else(|| ModelError::UnknownId {
                        field: format!("{path}.outer.pedestal"),
                        kind: "pedestal",
                        id: id.clone(),
                    })?;
                Ok((Some(body), None))
            }
        }
    }

    /// A ball bearing, its numbers checked; `[inner, inner_rotor]` and `(outer, outer_rotor)`
    /// are where its races sit.
    fn ball_bearing(
        &self,
        path: &str,
        bearing: &crate::model::Bearing,
        [inner, inner_rotor]: [usize; 2],
        (outer, outer_rotor): (Option<usize>, Option<usize>),
    ) -> Result<BallBearing, ModelError> {
        let BearingKind::Ball {
            contact_stiffness,
            radial_clearance,
            balls,
            inner_race_radius,
            outer_race_radius,
        } = &bearing.kind
        else {
            unreachable!("called for ball bearings only");
        };
        if *balls == 0 {
            return Err(ModelError::ZeroBalls {
                field: format!("{path}.balls"),
            });
        }
        let field = |name: &'static str| move || format!("{path}.{name}");
        Ok(BallBearing {
            id: bearing.id.clone(),
            inner,
            outer,
            contact_stiffness: Checker::non_negative(
                field("contact_stiffness"),
                *contact_stiffness,
            )?,
            radial_clearance: Checker::non_negative(field("radial_clearance"), *radial_clearance)?,
            balls: *balls,
            inner_rotor,
            outer_rotor,
            inner_race_radius: Checker::positive(field("inner_race_radius"), *inner_race_radius)?,
            outer_race_radius: Checker::positive(field("outer_race_radius"), *outer_race_radius)?,
        })
    }

    fn rubs(&self) -> Result<Vec<Rub>, ModelError> {
        let mut rubs = Vec::with_capacity(self.system.rubs.len());
        for (k, rub) in self.system.rubs.iter().enumerate() {
            let path = format!("rubs[{k}]");
            let body = self.ids.node(|| format!("{path}.node"), rub.node)?;
            Checker::contact_body(&format!("{path}.disk"), &rub.disk)?;
            Checker::contact_body(&format!("{path}.limiter"), &rub.limiter)?;
            let field = |name: &'static str| {
                let path = path.clone();
                move || format!("{path}.{name}")
            };
            rubs.push(Rub {
                node: rub.node,
                body,
                rotor: self.node_rotor[body],
                clearance: Checker::non_negative(field("clearance"), rub.clearance)?,
                contact_stiffness: rub.contact_stiffness(),
                restitution: Checker::within(field("restitution"), rub.restitution, 0.0, 1.0)?,
                friction_coefficient: Checker::non_negative(
                    field("friction_coefficient"),
                    rub.friction_coefficient,
                )?,
                min_impact_speed: Checker::positive(
                    field("min_impact_speed"),
                    rub.min_impact_speed,
                )?,
            });
        }
        Ok(rubs)
    }
}

impl Model {
    /// Number of bodies (nodes, then pedestals), each with two degrees of freedom.
    pub fn bodies(&self) -> usize {
        self.mass.len()
    }

    /// Body index of a node id.
    pub fn node_body(&self, id: u32) -> Option<usize> {
        self.node_ids.iter().position(|&n| n == id)
    }

    /// Rotor speeds in rad/s, in the order of `rotor_ids`, from a map of rotor id to rpm.
    /// Every rotor needs a finite speed and every speed a rotor.
    pub fn rotor_speeds(
        &self,
        speeds_rpm: &std::collections::BTreeMap<String, f64>,
    ) -> Result<Vec<f64>, ModelError> {
        if let Some(rotor) = speeds_rpm.keys().find(|id| !self.rotor_ids.contains(id)) {
            return Err(ModelError::UnknownRotorSpeed {
                rotor: rotor.clone(),
            });
        }
        self.rotor_ids
            .iter()
            .map(|id| {
                let rpm = *speeds_rpm
                    .get(id)
                    .ok_or_else(|| ModelError::MissingSpeed { rotor: id.clone() })?;
                Checker::finite(|| format!("speeds_rpm.{id}"), rpm)?;
                Ok(rpm * std::f64::consts::TAU / 60.0)
            })
            .collect()
    }
}
