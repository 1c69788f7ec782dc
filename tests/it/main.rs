//! The integration tests, in one binary so that the crate is linked once: a module per area.
//! Run one area with `cargo test --test it engine::`, one test by its path.

mod api;
mod cli;
mod deploy;
mod diagnosis;
mod engine;
mod jobs;
mod pg;
mod plots;
mod readme;
mod replicas;
mod signal;
mod store;
mod web;
