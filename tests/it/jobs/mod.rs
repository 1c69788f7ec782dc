//! The job store and the runner, below the HTTP layer.

pub mod conformance;
mod runner;
mod store;
