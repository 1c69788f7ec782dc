//! Jobs: long computations run on the blocking pool, their queue, and the store that keeps
//! every accepted job across restarts.

mod runner;
mod store;

pub use runner::{JobRequest, JobRunner, JobView, RunnerConfig, RunnerError};
pub use store::{JobRecord, JobState, JobStore, Retention, SqliteStore, StoreError};
