//! The job store and the runner, below the HTTP layer.

mod runner;
mod store;
