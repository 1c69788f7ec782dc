//! The rotor system: its JSON description, validation into the simulation's internal form,
//! presets, and the equations of motion.

#![warn(missing_docs)]

mod dynamics;
mod equilibrium;
mod error;
mod presets;
mod rigs;
mod system;
pub mod trig;
mod uncertainty;
mod validate;

pub use dynamics::{RotorDynamics, RubStatistics};
pub use equilibrium::{Equilibrium, EquilibriumError, static_equilibrium};
pub use error::ModelError;
pub use presets::{PRESET_NAMES, preset, preset_json};
pub use rigs::RigSampler;
pub use system::{
    Bearing, BearingKind, ContactBody, Node, Pedestal, Rotor, RotorSystem, RubLimiter,
    ShaftSegment, Support, Unbalance,
};
pub use uncertainty::{FactorRange, Uncertainty};
pub use validate::{BallBearing, GRAVITY, Model, Rub, Spring, UnbalanceLoad, cage_speed};
