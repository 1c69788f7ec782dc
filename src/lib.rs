//! rotordiag: rub-impact fault diagnosis for dual-rotor machines, as a service and a command
//! line.
//!
//! The numerical core is the `rotordiag-core` crate: the dual-rotor model, its integrators,
//! spectra and their labels, the simulations and the model-based verdict. Its modules are
//! re-exported here under their own names ([`model`], [`solver`], [`signal`], [`diagnosis`],
//! [`simulation`], [`plot`], [`assessment`]), so that `rotordiag::model::…` and
//! `rotordiag_core::model::…` name one item.
//!
//! Above the core, low to high: `store`, then `jobs` and `machines`, then the use cases of
//! `app`, then the HTTP service `api` and the command line `cli`. Every arrow points down the
//! layers (`scripts/import-graph.py`, ARCHITECTURE.md).

pub use rotordiag_core::{assessment, diagnosis, model, plot, signal, simulation, solver};

pub mod api;
pub mod app;
pub mod cli;
pub mod jobs;
pub mod machines;
pub mod store;
