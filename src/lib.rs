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
//! The numerical core (always built): [`model`], [`solver`] and [`signal`]; above them
//! [`diagnosis`], [`simulation`] and [`plot`]; above those [`assessment`]. With the `service`
//! feature (the default), above the core: `store`, then `jobs` and `machines`, then the use
//! cases of `app`, then the HTTP service `api` and the command line `cli`. Every arrow points
//! down the layers (`scripts/import-graph.py`, ARCHITECTURE.md).

pub mod assessment;
pub mod diagnosis;
pub mod model;
pub mod plot;
pub mod signal;
pub mod simulation;
pub mod solver;

#[cfg(feature = "service")]
pub mod api;
#[cfg(feature = "service")]
pub mod app;
#[cfg(feature = "service")]
pub mod cli;
#[cfg(feature = "service")]
pub mod jobs;
#[cfg(feature = "service")]
pub mod machines;
#[cfg(feature = "service")]
pub mod store;
