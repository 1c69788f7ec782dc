//! The job store: every accepted job, its request, state, timings and result, and the queue
//! the runners of every replica take jobs from.
//!
//! [`JobStore`] has two implementations, on the stores of [`crate::store`]: SQLite, the
//! embedded default for one replica (`sqlite.rs`), and PostgreSQL, shared by replicas
//! (`postgres.rs`). Calls are blocking; the runner makes them on the blocking pool.
//!
//! The queue: a replica *claims* the oldest queued job and holds a *lease* on it that it
//! renews while the job runs. A job whose lease has run out (its replica died) is claimable
//! again; every claim counts an attempt. Ending, renewing and releasing a job are fenced by the
//! lease: a replica that has lost it writes nothing.

use serde::{Deserialize, Serialize};

use super::failure::JobFailure;
use crate::store::StoreError;

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobState {
    pub const ALL: [Self; 5] = [
        Self::Queued,
        Self::Running,
        Self::Succeeded,
        Self::Failed,
        Self::Cancelled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
        }
    }

    pub(crate) fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// Whether the job has ended.
    pub fn is_final(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Cancelled)
    }
}

/// A job as the store keeps it. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: String,
    /// What the job does (`simulation`).
    pub kind: String,
    pub state: JobState,
    /// The request, as JSON, with everything needed to run it again.
    pub request: serde_json::Value,
    pub created_at: f64,
    pub started_at: Option<f64>,
    pub finished_at: Option<f64>,
    /// How many times it has been started.
    pub attempts: u32,
    pub result: Option<serde_json::Value>,
    /// Why it failed.
    pub error: Option<JobFailure>,
    /// The replica that holds it (running) or held it last.
    pub replica: Option<String>,
    /// Fraction done as its replica last reported it, 0 to 1.
    pub progress: f64,
}

impl JobRecord {
    /// A job just accepted: queued, never started.
    pub fn queued(id: String, kind: &str, request: serde_json::Value, created_at: f64) -> Self {
        Self {
            id,
            kind: kind.to_owned(),
            state: JobState::Queued,
            request,
            created_at,
            started_at: None,
            finished_at: None,
            attempts: 0,
            result: None,
            error: None,
            replica: None,
            progress: 0.0,
        }
    }
}

/// What cancelling found, as [`JobStore::request_cancel`] reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CancelOutcome {
    /// No such job.
    NotFound,
    /// It was queued and is now cancelled.
    Cancelled,
    /// It is running; its replica is asked to stop it.
    Requested,
    /// It had already ended.
    AlreadyEnded(JobState),
}

/// What a running job's replica learns when it renews the lease.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lease {
    /// Still held; whether a cancel has been asked for.
    Held { cancel_requested: bool },
    /// Lost: the job was deleted, or its lease ran out and another replica claimed it.
    Lost,
}

/// What a release does with the attempt its claim counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attempt {
    /// The job ran and was stopped (a shutdown): the attempt stays counted.
    Spent,
    /// The job was claimed but never started, because the shutdown came first: the attempt is
    /// given back, and a job never started before is as it was when queued.
    Unused,
}

impl Attempt {
    /// How many attempts the release takes back.
    pub(crate) fn returned(self) -> i32 {
        match self {
            Self::Spent => 0,
            Self::Unused => 1,
        }
    }
}

/// Something another replica did that this one may wait on (see [`JobStore::listen`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobEvent {
    /// A job was queued: a replica with room may claim it.
    Queued,
    /// A job ended or was deleted.
    Ended(String),
    /// A running job is to be stopped (cancelled or deleted).
    Cancel(String),
}

/// A callback for [`JobEvent`]s.
pub type EventSink = std::sync::Arc<dyn Fn(JobEvent) + Send + Sync>;

/// What [`JobStore::enqueue`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Enqueued {
    /// The job is stored, queued.
    Queued,
    /// The queue held its capacity already: nothing was stored.
    Full,
    /// A job with the id was stored already (a retried request's): it is left as it is.
    Exists,
}

/// Persistence of jobs, and their queue.
pub trait JobStore: Send + Sync {
    /// Writes a job, new or changed (a new job is queued with it).
    fn save(&self, job: &JobRecord) -> Result<(), StoreError>;
    /// Stores the new, queued `job` unless `capacity` jobs are queued already or its id is
    /// taken: the count and the insert in one transaction, so that concurrent submissions, on
    /// any replica, never queue more than `capacity`.
    fn enqueue(&self, job: &JobRecord, capacity: u64) -> Result<Enqueued, StoreError>;
    /// Claims the oldest claimable job for `replica`: a queued one, or a running one whose
    /// lease has run out. It becomes running, with one more attempt and a lease of
    /// `lease_seconds`. A claimable job with `max_attempts` starts already is failed
    /// (`interrupted`) instead, and one whose cancel was asked for is cancelled; the next is
    /// looked at.
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError>;
    /// Extends the lease on a job `replica` holds to `lease_seconds` from now, and keeps its
    /// progress (0 to 1).
    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError>;
    /// Ends a job `replica` holds: its final state, result or error and its waveforms (one per
    /// channel), in one transaction. False, and nothing written, when the lease is lost.
    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError>;
    /// Puts a job `replica` holds back in the queue (a shutdown), its attempt counted or given
    /// back as `attempt` says.
    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError>;
    /// Cancels a queued job at once (ended at `now`), or asks a running job's replica to stop.
    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError>;
    /// Calls `sink` with what other replicas do, as long as the store lives. A store only one
    /// replica uses has nothing to tell (the default).
    fn listen(&self, sink: EventSink) -> Result<(), StoreError> {
        let _ = sink;
        Ok(())
    }
    /// One job by id.
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError>;
    /// Jobs newest first, without their requests and results, and the total count.
    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError>;
    /// How many jobs are in each state.
    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError>;
    /// Whether the store answers.
    fn ping(&self) -> Result<(), StoreError>;
    /// Removes a job and its result; whether there was one.
    fn delete(&self, id: &str) -> Result<bool, StoreError>;
    /// Removes the ended jobs that are past the retention: those that ended before
    /// `ended_before` (s since the Unix epoch) and those beyond the newest `keep` ended jobs.
    /// Returns how many went. Queued and running jobs are never removed.
    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError>;
    /// One channel's waveform of a job, when it was kept (see [`JobStore::finish`]).
    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError>;
}

/// How long ended jobs are kept, by age and by count; the older go first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retention {
    /// Seconds after its end that a job is kept.
    pub max_age: f64,
    /// Ended jobs kept at most.
    pub max_count: u64,
}

impl Retention {
    /// The defaults: 30 days and 10 000 jobs.
    pub const DEFAULT: Self = Self {
        max_age: 30.0 * 86_400.0,
        max_count: 10_000,
    };
}

/// Counts by state name as a count for every state (0 for those missing).
pub(crate) fn every_state(counts: &[(String, i64)]) -> Vec<(JobState, u64)> {
    JobState::ALL
        .into_iter()
        .map(|state| {
            let count = counts
                .iter()
                .find(|(s, _)| s == state.as_str())
                .map_or(0, |(_, n)| n.unsigned_abs());
            (state, count)
        })
        .collect()
}

/// What a claim does with a claimable job: the job as it is to be written, and whether it
/// runs (false: it ended, cancelled or out of attempts).
pub(crate) fn on_claim(
    mut job: JobRecord,
    cancel_requested: bool,
    replica: &str,
    max_attempts: u32,
    now: f64,
) -> (JobRecord, bool) {
    if cancel_requested {
        job.state = JobState::Cancelled;
        job.finished_at = Some(now);
        return (job, false);
    }
    if job.attempts >= max_attempts {
        job.state = JobState::Failed;
        job.finished_at = Some(now);
        job.error = Some(JobFailure::new(
            super::FailureCode::Interrupted,
            format!(
                "started {} times without finishing (its replica stopped or died each time)",
                job.attempts
            ),
        ));
        return (job, false);
    }
    job.state = JobState::Running;
    job.started_at = Some(now);
    job.attempts += 1;
    job.replica = Some(replica.to_owned());
    job.progress = 0.0;
    (job, true)
}
