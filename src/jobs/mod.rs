//! Jobs: long computations run on the blocking pool, their queue, and the store that keeps
//! every accepted job across restarts.

mod failure;
mod runner;
mod store;

pub use failure::{FailureCode, JobFailure};
pub use runner::{JobRequest, JobRunner, JobView, RunnerConfig, RunnerError};
pub use store::{
    JobRecord, JobState, JobStore, Retention, SCHEMA_VERSION, SqliteStore, StoreError,
    waveform_bytes, waveform_samples,
};
