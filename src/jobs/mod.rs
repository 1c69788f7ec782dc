//! Jobs: long computations run on the blocking pool, their queue, and the store that keeps
//! every accepted job across restarts.

mod execute;
mod failure;
mod postgres;
mod request;
mod runner;
mod sqlite;
mod store;

pub use failure::{FailureCode, JobFailure};
pub use request::JobRequest;
pub use runner::{JobRunner, JobView, RunnerConfig, RunnerError, replica_name};
pub use store::{
    Attempt, CancelOutcome, Enqueued, EventSink, JobEvent, JobRecord, JobState, JobStore, Lease,
    Retention,
};
