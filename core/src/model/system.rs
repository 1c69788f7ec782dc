//! The JSON form of a rotor system (docs/model.md §2).
//!
//! These types are what a user writes and reads back: every number is in SI units (m, kg, s,
//! N, N/m, N·s/m, Pa, rad). They are not checked here; [`crate::model::Model::new`] validates
//! them and builds the simulation's internal form.

use serde::{Deserialize, Serialize};

use super::uncertainty::Uncertainty;

/// A complete rotor system: rotors, their lumped-mass nodes, the shafts joining them, the
/// bearings and pedestals holding them, unbalances and rub limiters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RotorSystem {
    /// Free text naming the system.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The rotors. The first is the LP rotor, whose speed is N1; the second, if any, is the HP
    /// rotor, whose speed is N2. At least one.
    #[cfg_attr(feature = "openapi", schema(min_items = 1))]
    pub rotors: Vec<Rotor>,
    /// Lumped-mass nodes, two degrees of freedom (x, y) each. At least one.
    #[cfg_attr(feature = "openapi", schema(min_items = 1))]
    pub nodes: Vec<Node>,
    /// Linear shaft segments joining two nodes of the same rotor.
    #[serde(default)]
    pub shaft_segments: Vec<ShaftSegment>,
    /// Bearing pedestals: a mass on a spring and damper to ground.
    #[serde(default)]
    pub pedestals: Vec<Pedestal>,
    /// Mass unbalances, each rotating with its node's rotor.
    #[serde(default)]
    pub unbalances: Vec<Unbalance>,
    /// Bearings: ball bearings with clearance, or linear spring-dampers.
    #[serde(default)]
    pub bearings: Vec<Bearing>,
    /// Rub limiters. An empty list is a healthy machine.
    #[serde(default)]
    pub rubs: Vec<RubLimiter>,
    /// Whether every mass carries its weight, acting in −y with g = 9.81 m/s².
    #[serde(default)]
    pub gravity: bool,
    /// How a real machine of this design may differ from this model: the family a
    /// model-based verdict judges against. Absent: the documented default family.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<Uncertainty>,
}

impl RotorSystem {
    /// The declared uncertainty, or the documented default family.
    pub fn uncertainty(&self) -> Uncertainty {
        self.uncertainty.clone().unwrap_or_default()
    }
}

/// A rotor: a shaft turning at one speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Rotor {
    /// The rotor's id, used in `speeds_rpm` and by nodes (for example `lp`, `hp`).
    pub id: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

/// A lumped mass on a rotor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Node {
    /// The node's id (the paper numbers its nodes 1 to 9).
    pub id: u32,
    /// Id of the rotor this node belongs to.
    pub rotor: String,
    /// Mass, kg; must be positive.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub mass: f64,
    /// Absolute viscous damping to the inertial frame, N·s/m.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub damping: f64,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

/// A massless linear shaft segment between two nodes of one rotor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ShaftSegment {
    /// The two node ids it joins.
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 2))]
    pub nodes: [u32; 2],
    /// Lateral stiffness, N/m, the same in x and y.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub stiffness: f64,
}

/// A bearing pedestal: mass on a spring and damper to ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Pedestal {
    /// The pedestal's id (the paper calls its two `w` and `b`).
    pub id: String,
    /// Mass, kg; must be positive.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub mass: f64,
    /// Stiffness to ground, N/m.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub stiffness: f64,
    /// Damping to ground, N·s/m.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub damping: f64,
}

/// A mass unbalance: force m e ω² at angle ω t + φ on its node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Unbalance {
    /// The node carrying the unbalance; its mass is the m in m e ω².
    pub node: u32,
    /// Mass eccentricity e, m.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub eccentricity: f64,
    /// Phase φ at t = 0, rad.
    #[serde(default)]
    pub phase: f64,
}

/// Where a bearing's outer race sits.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// On a node of another rotor (an inter-shaft bearing): `{"node": 6}`.
    Node(u32),
    /// On a pedestal: `{"pedestal": "w"}`.
    Pedestal(String),
    /// Fixed to ground, zero displacement: `"ground"`.
    Ground,
}

/// A bearing between an inner-race node and its outer support.
// `deny_unknown_fields` lives on the flattened `BearingKind`, which sees every field the
// bearing itself does not take.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Bearing {
    /// The bearing's id (for example `B1`).
    pub id: String,
    /// The node carrying the inner race.
    pub inner: u32,
    /// What carries the outer race.
    pub outer: Support,
    /// The bearing's force law.
    #[serde(flatten)]
    pub kind: BearingKind,
}

/// A bearing's force law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum BearingKind {
    /// Deep-groove ball bearing: Hertzian ball contacts with radial clearance (docs/model.md §2.1).
    Ball {
        /// Hertzian contact stiffness C_b, N/m^1.5.
        #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
        contact_stiffness: f64,
        /// Radial clearance γ0, m.
        #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
        radial_clearance: f64,
        /// Number of balls N_b; at least one.
        #[cfg_attr(feature = "openapi", schema(minimum = 1))]
        balls: u32,
        /// Inner race radius R_i, m.
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        inner_race_radius: f64,
        /// Outer race radius R_o, m.
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        outer_race_radius: f64,
    },
    /// Linear spring and damper between the races.
    Linear {
        /// Stiffness, N/m.
        #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
        stiffness: f64,
        /// Damping, N·s/m.
        #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
        damping: f64,
    },
}

/// Elastic properties of one body in a Hertzian contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ContactBody {
    /// Young's modulus E, Pa.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub elastic_modulus: f64,
    /// Poisson's ratio ν, between −1 and 0.5.
    #[cfg_attr(feature = "openapi", schema(minimum = -1.0, maximum = 0.5))]
    pub poisson_ratio: f64,
    /// Radius of curvature R, m.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub radius: f64,
}

/// A fixed rub limiter centred on the undeflected axis of a node (docs/model.md §2.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RubLimiter {
    /// The node that rubs.
    pub node: u32,
    /// Radial clearance δ between the disk and the limiter, m.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub clearance: f64,
    /// The rotating disk: E1, ν1, R1.
    pub disk: ContactBody,
    /// The fixed limiter: E2, ν2, R2.
    pub limiter: ContactBody,
    /// Coefficient of restitution c_e, between 0 and 1.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 1.0))]
    pub restitution: f64,
    /// Coulomb friction coefficient f.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub friction_coefficient: f64,
    /// Floor v_min on the impact speed ṙ⁻, m/s (default 1e-4).
    #[serde(default = "default_min_impact_speed")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
    pub min_impact_speed: f64,
}

fn default_min_impact_speed() -> f64 {
    1e-4
}

impl RubLimiter {
    /// The Hertzian contact stiffness k_c of docs/model.md §2.2, N/m^1.5.
    pub fn contact_stiffness(&self) -> f64 {
        let (d, l) = (&self.disk, &self.limiter);
        let compliance = (1.0 - d.poisson_ratio.powi(2)) / d.elastic_modulus
            + (1.0 - l.poisson_ratio.powi(2)) / l.elastic_modulus;
        4.0 / (3.0 * compliance) * (d.radius * l.radius / (d.radius + l.radius)).sqrt()
    }
}
