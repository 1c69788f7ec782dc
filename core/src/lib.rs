//! rotordiag-core: the numerical core of rotordiag, rub-impact fault diagnosis for dual-rotor
//! machines.
//!
//! The crate simulates the dual-rotor model of `docs/model.md` (lumped masses, Hertzian ball
//! bearings with clearance, an inter-shaft bearing, unbalance, gravity, a Lankarani–Nikravesh
//! rub-impact contact with Coulomb friction) and turns responses into amplitude spectra.
//! It knows no HTTP, store or async runtime: the service and the command line (the
//! `rotordiag` crate) are built on it.
//!
//! Conventions:
//! - SI units inside a rotor system (m, kg, s, N, N/m, N·s/m, Pa, rad); operating speeds and
//!   frequencies carry their unit in the field name (`speeds_rpm`, `frequency_hz`).
//! - x is horizontal, y vertical and up; gravity acts in −y. Positive speed is counter-clockwise
//!   seen from the front.
//! - N1 and N2 are the rotation frequencies (Hz) of the first (LP) and second (HP) rotor.
//!
//! The layers, low to high: [`model`], [`solver`] and [`signal`]; above them [`diagnosis`],
//! [`simulation`] and [`plot`]; above those [`assessment`]. Every arrow points down the layers
//! (`scripts/import-graph.py`, ARCHITECTURE.md).
//!
//! With the `openapi` feature the request and result types also derive utoipa's `ToSchema`,
//! which the service's OpenAPI document is made of.

#![warn(missing_docs)]

pub mod assessment;
pub mod diagnosis;
pub mod model;
pub mod plot;
pub mod signal;
pub mod simulation;
pub mod solver;
