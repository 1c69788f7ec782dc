//! rotordiag: rub-impact fault diagnosis for dual-rotor machines.
//!
//! The crate simulates the dual-rotor model of `docs/model.md` (lumped masses, Hertzian ball
//! bearings with clearance, an inter-shaft bearing, unbalance, gravity, a Lankarani–Nikravesh
//! rub-impact contact with Coulomb friction) and turns responses into amplitude spectra.
//!
//! Conventions:
//! - SI units inside a rotor system (m, kg, s, N, N/m, N·s/m, Pa, rad); operating speeds and
//!   frequencies carry their unit in the field name (`speeds_rpm`, `frequency_hz`).
//! - x is horizontal, y vertical and up; gravity acts in −y. Positive speed is counter-clockwise
//!   seen from the front.
//! - N1 and N2 are the rotation frequencies (Hz) of the first (LP) and second (HP) rotor.
//!
//! Data flows one way: [`cli`] → [`assessment`] → [`simulation`] → [`diagnosis`] →
//! [`signal`]; [`simulation`] → [`model`] + [`solver`].

#[cfg(feature = "openapi")]
pub mod api;
pub mod app;
pub mod assessment;
#[cfg(feature = "openapi")]
pub mod cli;
pub mod diagnosis;
pub mod jobs;
pub mod machines;
pub mod model;
pub mod plot;
pub mod signal;
pub mod simulation;
pub mod solver;
pub mod store;
