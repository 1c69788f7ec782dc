//! The job runner of one replica: jobs taken from the store's shared queue, a bounded number
//! at once, run on the blocking pool with progress and cancellation through the engine's
//! hooks, every state change in the store.
//!
//! Lifecycle: `submit` saves the job as queued and wakes the dispatcher. The dispatcher, with
//! a run permit free, claims the oldest claimable job from the store (any replica's), runs it
//! and ends it in the store (succeeded, failed with the error, or cancelled) if it still holds
//! the lease, which a heartbeat renews while it runs. On shutdown the running jobs are stopped
//! and released to the queue, so that another replica, or the next start, runs them again; a
//! job claimed as the shutdown began goes back without running, its attempt given back. A
//! replica that dies leaves its leases to run out; another claims the jobs then. A job started
//! [`RunnerConfig::max_attempts`] times without ending is failed with that reason instead.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, Weak};
use std::time::Duration;

use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore, watch};

use super::execute::{Budget, Controls, Failure, execute};
use super::failure::{FailureCode, JobFailure};
use super::request::JobRequest;
use super::store::{
    Attempt, CancelOutcome, Enqueued, JobEvent, JobRecord, JobState, JobStore, Lease, Retention,
};
use crate::assessment::PopulationCache;
use crate::store::{StoreError, now};

/// How often a running job's progress is stored (with its lease), at the longest.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(1);

/// Runner settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunnerConfig {
    /// Jobs running at once on this replica.
    pub max_running: usize,
    /// Jobs waiting to run, in the whole store, before submissions are refused.
    pub queue_capacity: usize,
    /// Starts after which an unfinished job (its replica stopped or died each time) is failed.
    pub max_attempts: u32,
    /// How long ended jobs are kept. The store is pruned as each job ends, and every minute.
    pub retention: Retention,
    /// Wall-clock time a job may run before it is stopped and failed.
    pub max_job_time: Duration,
    /// Largest result a job may keep, bytes of JSON, counted as it is written (waveforms are
    /// kept apart and do not count).
    pub max_result_bytes: usize,
    /// How long a claim holds a job without renewal; renewed every third of it. A dead
    /// replica's jobs run again elsewhere this long after its last renewal.
    pub lease: Duration,
    /// How often an idle replica looks for claimable jobs (and a waiting request for its
    /// job's end) when no event wakes it.
    pub poll_interval: Duration,
}

impl RunnerConfig {
    /// The defaults for lease and poll: 15 s and 1 s.
    pub const LEASE: Duration = Duration::from_secs(15);
    pub const POLL_INTERVAL: Duration = Duration::from_secs(1);
}

/// Why the runner refused or failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunnerError {
    #[error("the job queue is full ({capacity} jobs waiting)")]
    QueueFull { capacity: usize },
    #[error("no job with id {id}")]
    NotFound { id: String },
    #[error("job {id} has already ended ({state})", state = state.as_str())]
    AlreadyEnded { id: String, state: JobState },
    #[error("the service is shutting down")]
    ShuttingDown,
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("a job task failed: {0}")]
    Task(String),
}

/// A job running on this replica.
struct LiveJob {
    controls: Controls,
    /// Set by `delete`: the job's task writes nothing more.
    deleted: AtomicBool,
    /// Set when the job ran past the wall-clock limit (and `cancel` with it).
    timed_out: AtomicBool,
    /// Set when the lease was lost: another replica runs the job, or it was deleted.
    lost: AtomicBool,
    done: watch::Sender<bool>,
}

/// A job with its live progress.
#[derive(Debug, Clone, PartialEq)]
pub struct JobView {
    pub record: JobRecord,
    /// Fraction of simulated time done, 0 to 1 (1 once succeeded).
    pub progress: f64,
}

/// Runs jobs; one per replica.
pub struct JobRunner {
    store: Arc<dyn JobStore>,
    config: RunnerConfig,
    /// This replica's name in the store: its claims and leases.
    replica: String,
    permits: Arc<Semaphore>,
    running: AtomicUsize,
    live: Mutex<HashMap<String, Arc<LiveJob>>>,
    shutting_down: AtomicBool,
    /// Seconds simulated by succeeded jobs since start, as f64 bits.
    simulated_seconds: AtomicU64,
    /// Job tasks not yet done.
    idle: watch::Sender<usize>,
    /// A job may be claimable: the dispatcher looks now rather than at its next poll.
    wake: Notify,
    /// Counts the job ends this replica has seen or heard of; waiters look again on a change.
    ended: watch::Sender<u64>,
    /// The populations and twins this replica's model-based verdicts were judged against
    /// lately, shared with the machines' measurements.
    populations: Arc<PopulationCache>,
}

/// Populations (and as many twins) kept for model-based verdicts, each a few hundred kB.
pub const POPULATIONS_KEPT: usize = 64;

/// Runs a store call on the blocking pool.
async fn blocking<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, StoreError> + Send + 'static,
) -> Result<T, RunnerError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| RunnerError::Task(e.to_string()))?
        .map_err(RunnerError::from)
}

impl JobRunner {
    /// A runner for the replica named `replica`: unique among the replicas sharing the store,
    /// and new at every start (see [`replica_name`]).
    pub fn new(store: Arc<dyn JobStore>, config: RunnerConfig, replica: String) -> Arc<Self> {
        Arc::new(Self {
            store,
            permits: Arc::new(Semaphore::new(config.max_running.max(1))),
            config,
            replica,
            running: AtomicUsize::new(0),
            live: Mutex::new(HashMap::new()),
            shutting_down: AtomicBool::new(false),
            simulated_seconds: AtomicU64::new(0f64.to_bits()),
            idle: watch::channel(0).0,
            wake: Notify::new(),
            ended: watch::channel(0).0,
            populations: Arc::new(PopulationCache::new(POPULATIONS_KEPT)),
        })
    }

    /// Starts taking jobs from the queue, and hearing what other replicas do.
    pub async fn start(self: &Arc<Self>) -> Result<(), RunnerError> {
        let runner = Arc::downgrade(self);
        let store = self.store.clone();
        blocking(move || store.listen(Arc::new(move |event| on_event(&runner, event)))).await?;
        tokio::spawn(self.clone().dispatch());
        Ok(())
    }

    fn live(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<LiveJob>>> {
        self.live
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// This replica's name, as jobs it runs carry it.
    pub fn replica(&self) -> &str {
        &self.replica
    }

    /// Jobs waiting to run, in the whole store.
    pub async fn queue_depth(&self) -> Result<u64, RunnerError> {
        let store = self.store.clone();
        blocking(move || queued(store.as_ref())).await
    }

    /// Jobs running now on this replica.
    pub fn running(&self) -> usize {
        self.running.load(Ordering::Relaxed)
    }

    /// Seconds of machine time simulated by jobs that succeeded here since the start.
    pub fn simulated_seconds(&self) -> f64 {
        f64::from_bits(self.simulated_seconds.load(Ordering::Relaxed))
    }

    pub fn store(&self) -> &Arc<dyn JobStore> {
        &self.store
    }

    /// The populations and twins kept for this replica's model-based verdicts.
    pub fn populations(&self) -> &Arc<PopulationCache> {
        &self.populations
    }

    /// Accepts a job: saves it as queued, unless the store already holds
    /// [`RunnerConfig::queue_capacity`] queued jobs, and wakes the dispatcher.
    pub async fn submit(self: &Arc<Self>, request: JobRequest) -> Result<JobRecord, RunnerError> {
        self.submit_as(uuid::Uuid::new_v4().to_string(), request)
            .await
    }

    /// Queues `request` as the job `id` (chosen by the caller, as an idempotency key names
    /// it); a second job with the same id is refused by the store.
    pub async fn submit_as(
        self: &Arc<Self>,
        id: String,
        request: JobRequest,
    ) -> Result<JobRecord, RunnerError> {
        if self.is_shutting_down() {
            return Err(RunnerError::ShuttingDown);
        }
        let capacity = self.config.queue_capacity;
        let record = JobRecord::queued(
            id,
            request.kind(),
            serde_json::to_value(&request).expect("job requests serialise"),
            now(),
        );
        let (store, saved) = (self.store.clone(), record.clone());
        let enqueued = blocking(move || store.enqueue(&saved, capacity as u64)).await?;
        if enqueued == Enqueued::Full {
            return Err(RunnerError::QueueFull { capacity });
        }
        self.wake.notify_one();
        Ok(record)
    }

    /// Claims and starts jobs while permits are free, until the shutdown.
    async fn dispatch(self: Arc<Self>) {
        loop {
            let Ok(permit) = self.permits.clone().acquire_owned().await else {
                return;
            };
            if self.is_shutting_down() {
                return;
            }
            let (store, replica) = (self.store.clone(), self.replica.clone());
            let (lease, attempts) = (self.config.lease.as_secs_f64(), self.config.max_attempts);
            match blocking(move || store.claim(&replica, lease, attempts)).await {
                Ok(Some(record)) => self.launch(record, permit),
                Ok(None) => {
                    drop(permit);
                    tokio::select! {
                        () = self.wake.notified() => {}
                        () = tokio::time::sleep(self.config.poll_interval) => {}
                    }
                }
                Err(error) => {
                    drop(permit);
                    tracing::warn!(%error, "claiming a job failed; trying again");
                    tokio::time::sleep(self.config.poll_interval).await;
                }
            }
        }
    }

    /// Runs a claimed job in its own task, with `permit` and as many more as its speeds can
    /// use and are free now.
    fn launch(self: &Arc<Self>, record: JobRecord, permit: OwnedSemaphorePermit) {
        if self.is_shutting_down() {
            // Claimed as the shutdown began (the claim was under way when it came): the job
            // goes back to the queue unstarted, its attempt given back.
            return self.hand_back(record.id, permit);
        }
        let request = serde_json::from_value::<JobRequest>(record.request.clone());
        let extra = request.as_ref().map_or(0, |r| {
            r.points().min(self.config.max_running).saturating_sub(1)
        });
        let permits: Vec<_> = std::iter::once(permit)
            .chain((0..extra).map_while(|_| self.permits.clone().try_acquire_owned().ok()))
            .collect();
        let live = Arc::new(LiveJob {
            controls: Controls {
                cancel: AtomicBool::new(false),
                progress: AtomicU64::new(0f64.to_bits()),
            },
            deleted: AtomicBool::new(false),
            timed_out: AtomicBool::new(false),
            lost: AtomicBool::new(false),
            done: watch::channel(false).0,
        });
        self.live().insert(record.id.clone(), live.clone());
        self.idle.send_modify(|n| *n += 1);
        self.running.fetch_add(1, Ordering::AcqRel);
        let runner = self.clone();
        tokio::spawn(async move {
            let id = record.id.clone();
            let heartbeat = tokio::spawn(runner.clone().heartbeat(id.clone(), live.clone()));
            let outcome = match request {
                Ok(request) => runner.run(record, request, &live, permits.len()).await,
                Err(error) => runner.unreadable(record, &error).await,
            };
            if let Err(e) = outcome {
                tracing::error!(job = %id, error = %e, "job could not be run");
            }
            heartbeat.abort();
            drop(permits);
            runner.running.fetch_sub(1, Ordering::AcqRel);
            live.done.send_replace(true);
            runner.live().remove(&id);
            runner.ended.send_modify(|n| *n = n.wrapping_add(1));
            runner.idle.send_modify(|n| *n -= 1);
        });
    }

    /// Puts a job claimed but not started back in the queue, with its attempt, in a task the
    /// shutdown waits for.
    fn hand_back(self: &Arc<Self>, id: String, permit: OwnedSemaphorePermit) {
        self.idle.send_modify(|n| *n += 1);
        let runner = self.clone();
        tokio::spawn(async move {
            let (store, replica) = (runner.store.clone(), runner.replica.clone());
            let released = blocking(move || store.release(&id, &replica, Attempt::Unused)).await;
            if let Err(error) = released {
                tracing::warn!(%error, "a job claimed at the shutdown could not be put back; its lease will run out");
            }
            drop(permit);
            runner.idle.send_modify(|n| *n -= 1);
        });
    }

    /// Renews a running job's lease every third of it, and at least every
    /// [`PROGRESS_INTERVAL`], with its progress; stops the job when a cancel is asked for or
    /// the lease is lost.
    async fn heartbeat(self: Arc<Self>, id: String, live: Arc<LiveJob>) {
        let every = (self.config.lease / 3).min(PROGRESS_INTERVAL);
        loop {
            tokio::time::sleep(every).await;
            let progress = f64::from_bits(live.controls.progress.load(Ordering::Relaxed));
            let (store, replica, key) = (self.store.clone(), self.replica.clone(), id.clone());
            let lease = self.config.lease.as_secs_f64();
            match blocking(move || store.renew(&key, &replica, lease, progress)).await {
                Ok(Lease::Held { cancel_requested }) => {
                    if cancel_requested {
                        live.controls.cancel.store(true, Ordering::SeqCst);
                    }
                }
                Ok(Lease::Lost) => {
                    tracing::warn!(job = %id, "lease lost: the job was deleted or another replica runs it; stopping here");
                    live.lost.store(true, Ordering::SeqCst);
                    live.controls.cancel.store(true, Ordering::SeqCst);
                    return;
                }
                Err(error) => {
                    tracing::warn!(job = %id, %error, "renewing the lease failed; trying again")
                }
            }
        }
    }

    /// Ends a claimed job whose stored request no longer reads.
    async fn unreadable(
        &self,
        mut record: JobRecord,
        error: &serde_json::Error,
    ) -> Result<(), RunnerError> {
        record.state = JobState::Failed;
        record.finished_at = Some(now());
        let detail = format!("the stored request cannot be read: {error}");
        record.error = Some(JobFailure::new(FailureCode::InvalidRequest, detail));
        self.finish(record, Vec::new()).await
    }

    async fn run(
        &self,
        mut record: JobRecord,
        request: JobRequest,
        live: &Arc<LiveJob>,
        threads: usize,
    ) -> Result<(), RunnerError> {
        let simulated = request.simulated_seconds();
        let worker = live.clone();
        let max_result_bytes = self.config.max_result_bytes;
        let populations = self.populations.clone();
        let mut task = tokio::task::spawn_blocking(move || {
            let budget = Budget {
                threads,
                max_result_bytes,
                populations: &populations,
            };
            execute(&request, &worker.controls, &budget)
        });
        let outcome = match tokio::time::timeout(self.config.max_job_time, &mut task).await {
            Ok(outcome) => outcome,
            Err(_) => {
                // The engine checks the flag between steps, so the task ends promptly.
                live.timed_out.store(true, Ordering::SeqCst);
                live.controls.cancel.store(true, Ordering::SeqCst);
                task.await
            }
        };
        if live.deleted.load(Ordering::SeqCst) || live.lost.load(Ordering::SeqCst) {
            return Ok(());
        }
        record.finished_at = Some(now());
        let mut waveforms = Vec::new();
        match outcome {
            Ok(Ok(computed)) => {
                waveforms = computed.waveforms;
                self.succeeded(&mut record, computed.result, simulated);
            }
            Ok(Err(Failure::Cancelled)) if live.timed_out.load(Ordering::SeqCst) => {
                record.state = JobState::Failed;
                let limit = self.config.max_job_time.as_secs_f64();
                record.error = Some(JobFailure::new(
                    FailureCode::TimeLimit,
                    format!(
                        "the job ran past this service's limit of {limit} s of wall-clock time per job (--max-job-seconds)"
                    ),
                ));
            }
            Ok(Err(Failure::Cancelled)) if self.is_shutting_down() => {
                // Stopped by the shutdown, not by a user: another replica, or the next
                // start, runs it again.
                let (store, replica, id) = (self.store.clone(), self.replica.clone(), record.id);
                blocking(move || store.release(&id, &replica, Attempt::Spent)).await?;
                return Ok(());
            }
            Ok(Err(Failure::Cancelled)) => record.state = JobState::Cancelled,
            Ok(Err(Failure::Error(reason))) => {
                record.state = JobState::Failed;
                record.error = Some(reason);
            }
            Err(panic) => {
                tracing::error!(job = %record.id, error = %panic, "job panicked");
                record.state = JobState::Failed;
                let detail = "internal error while simulating; the failure is logged";
                record.error = Some(JobFailure::new(FailureCode::Internal, detail));
            }
        }
        self.finish(record, waveforms).await?;
        self.prune().await.map(|_| ())
    }

    /// Marks a job succeeded with its result and counts its simulated seconds.
    fn succeeded(&self, record: &mut JobRecord, result: serde_json::Value, simulated: f64) {
        record.state = JobState::Succeeded;
        record.result = Some(result);
        record.progress = 1.0;
        let _ = self
            .simulated_seconds
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |bits| {
                Some((f64::from_bits(bits) + simulated).to_bits())
            });
    }

    /// Ends a job in the store; when the store refuses it (a full disk refuses a large result
    /// first), ends it as failed with the reason instead, so that it does not stay running.
    async fn finish(&self, record: JobRecord, waveforms: Vec<Vec<f64>>) -> Result<(), RunnerError> {
        let (store, replica, attempt) = (self.store.clone(), self.replica.clone(), record.clone());
        let ended = match blocking(move || store.finish(&attempt, &replica, &waveforms)).await {
            Ok(ended) => ended,
            Err(error) => {
                tracing::error!(job = %record.id, %error, "the job's end could not be saved");
                let failed = JobRecord {
                    state: JobState::Failed,
                    result: None,
                    error: Some(JobFailure::new(
                        FailureCode::ResultNotSaved,
                        format!("the result could not be saved: {error}"),
                    )),
                    ..record.clone()
                };
                let (store, replica) = (self.store.clone(), self.replica.clone());
                blocking(move || store.finish(&failed, &replica, &[])).await?
            }
        };
        if !ended {
            tracing::warn!(job = %record.id, "the lease was lost before the job ended: it was deleted, or another replica runs it; this run's end is dropped");
        }
        Ok(())
    }

    /// Removes the ended jobs past the retention.
    pub async fn prune(&self) -> Result<u64, RunnerError> {
        let store = self.store.clone();
        let Retention { max_age, max_count } = self.config.retention;
        let removed = blocking(move || store.prune(now() - max_age, max_count)).await?;
        if removed > 0 {
            tracing::info!(removed, "ended jobs past the retention removed");
        }
        Ok(removed)
    }

    /// Whether the runner has stopped taking jobs.
    pub fn is_shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::SeqCst)
    }

    /// A record with its progress: 1 once succeeded, else what its replica last stored (at
    /// most [`PROGRESS_INTERVAL`] old), so that every replica answers the same.
    fn view(&self, record: JobRecord) -> JobView {
        let progress = match record.state {
            JobState::Succeeded => 1.0,
            _ => record.progress,
        };
        JobView { record, progress }
    }

    /// A job with its progress.
    pub async fn get(&self, id: &str) -> Result<Option<JobView>, RunnerError> {
        let store = self.store.clone();
        let key = id.to_owned();
        let record = blocking(move || store.get(&key)).await?;
        Ok(record.map(|r| self.view(r)))
    }

    /// Jobs newest first (without requests and results), and the total.
    pub async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobView>, u64), RunnerError> {
        let store = self.store.clone();
        let (records, total) = blocking(move || store.list(offset, limit)).await?;
        Ok((records.into_iter().map(|r| self.view(r)).collect(), total))
    }

    /// Cancels a queued or running job, wherever it runs. A queued job ends as cancelled at
    /// once; a running one stops at its next step.
    pub async fn cancel(&self, id: &str) -> Result<(), RunnerError> {
        let (store, key) = (self.store.clone(), id.to_owned());
        match blocking(move || store.request_cancel(&key, now())).await? {
            CancelOutcome::NotFound => Err(RunnerError::NotFound { id: id.to_owned() }),
            CancelOutcome::AlreadyEnded(state) => Err(RunnerError::AlreadyEnded {
                id: id.to_owned(),
                state,
            }),
            CancelOutcome::Cancelled => {
                self.ended.send_modify(|n| *n = n.wrapping_add(1));
                Ok(())
            }
            CancelOutcome::Requested => {
                // Here at once; elsewhere by the store's event or the next lease renewal.
                self.stop_here(id);
                Ok(())
            }
        }
    }

    /// Stops a job if it runs on this replica.
    fn stop_here(&self, id: &str) {
        if let Some(live) = self.live().get(id) {
            live.controls.cancel.store(true, Ordering::SeqCst);
        }
    }

    /// Removes a job and its result, stopping it first if it runs; whether there was one. A
    /// job running here is waited for up to `grace` to stop, and writes nothing after this; one
    /// running elsewhere loses its lease and its replica stops it.
    pub async fn delete(&self, id: &str, grace: Duration) -> Result<bool, RunnerError> {
        let live = self.live().get(id).cloned();
        let running = live.is_some();
        if let Some(live) = live {
            live.deleted.store(true, Ordering::SeqCst);
            live.controls.cancel.store(true, Ordering::SeqCst);
            let mut done = live.done.subscribe();
            let _ = tokio::time::timeout(grace, done.wait_for(|d| *d)).await;
        }
        let store = self.store.clone();
        let key = id.to_owned();
        let existed = blocking(move || store.delete(&key)).await?;
        self.ended.send_modify(|n| *n = n.wrapping_add(1));
        Ok(existed || running)
    }

    /// Waits up to `timeout` for a job to end, wherever it runs; whether it did (a job that
    /// is gone has ended). Woken by ends this replica sees or hears of, and looks again every
    /// poll interval.
    pub async fn wait(&self, id: &str, timeout: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut ended = self.ended.subscribe();
        loop {
            match self.get(id).await {
                Ok(Some(view)) if !view.record.state.is_final() => {}
                Ok(_) => return true,
                Err(error) => tracing::warn!(job = %id, %error, "reading a waited-for job failed"),
            }
            let now = tokio::time::Instant::now();
            if now >= deadline {
                return false;
            }
            let poll = self.config.poll_interval.min(deadline - now);
            tokio::select! {
                changed = ended.changed() => {
                    if changed.is_err() {
                        tokio::time::sleep(poll).await;
                    }
                }
                () = tokio::time::sleep(poll) => {}
            }
        }
    }

    /// Stops taking jobs, stops the running ones and waits up to `grace` for their tasks to
    /// release them to the queue.
    pub async fn shutdown(&self, grace: Duration) {
        self.shutting_down.store(true, Ordering::SeqCst);
        for live in self.live().values() {
            live.controls.cancel.store(true, Ordering::Relaxed);
        }
        self.permits.close();
        self.wake.notify_one();
        let mut idle = self.idle.subscribe();
        let _ = tokio::time::timeout(grace, idle.wait_for(|n| *n == 0)).await;
    }
}

/// Jobs queued in the store.
fn queued(store: &dyn JobStore) -> Result<u64, StoreError> {
    Ok(store
        .count_by_state()?
        .into_iter()
        .find(|(state, _)| *state == JobState::Queued)
        .map_or(0, |(_, n)| n))
}

/// What the runner does when another replica acts.
fn on_event(runner: &Weak<JobRunner>, event: JobEvent) {
    let Some(runner) = runner.upgrade() else {
        return;
    };
    match event {
        JobEvent::Queued => runner.wake.notify_one(),
        JobEvent::Ended(_) => runner.ended.send_modify(|n| *n = n.wrapping_add(1)),
        JobEvent::Cancel(id) => runner.stop_here(&id),
    }
}

/// A replica name, unique to this start: `base` (the host's name when none is given) and a
/// random suffix, so that a replica restarted under the same name never holds the leases of
/// its previous life.
pub fn replica_name(base: Option<&str>) -> String {
    let host = base.map(str::to_owned).unwrap_or_else(|| {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_owned())
            .ok()
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "rotordiag".to_owned())
    });
    let suffix = uuid::Uuid::new_v4().simple().to_string();
    format!("{host}-{}", &suffix[..8])
}
