//! The job runner: simulations as jobs on the blocking pool, a bounded number at once, a
//! bounded queue, progress and cancellation through the engine's hooks, every state change in
//! the store.
//!
//! Lifecycle: `submit` saves the job as queued and starts a task that waits for a run permit,
//! saves it as running, simulates on the blocking pool and saves the result (succeeded,
//! failed with the error, or cancelled). On shutdown the running jobs are stopped and saved
//! back as queued, so that the next start runs them again; a job started
//! [`RunnerConfig::max_attempts`] times without ending is failed with that reason instead.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use tokio::sync::{Semaphore, watch};

use super::failure::{FailureCode, JobFailure};
use super::store::{JobRecord, JobState, JobStore, Retention, StoreError};
use crate::assessment::{
    AssessmentError, DEFAULT_RIGS, MAX_VERDICT_RECORD, ModelDiagnosis, PopulationSettings,
    diagnose_against_model,
};
use crate::model::RotorSystem;
use crate::simulation::{
    CascadeError, CascadeRequest, Progress, SimulationError, SimulationRequest, cascade, simulate,
};

/// What a job does, as stored: everything needed to run it again after a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JobRequest {
    /// One simulation at fixed speeds.
    Simulation {
        system: RotorSystem,
        simulation: SimulationRequest,
    },
    /// A spectrum cascade: one simulation per speed, run in parallel.
    Cascade {
        system: RotorSystem,
        cascade: CascadeRequest,
    },
    /// A measured signal diagnosed against its machine's simulated family.
    Diagnosis {
        system: RotorSystem,
        diagnosis: ModelDiagnosis,
    },
}

impl JobRequest {
    fn kind(&self) -> &'static str {
        match self {
            Self::Simulation { .. } => "simulation",
            Self::Cascade { .. } => "cascade",
            Self::Diagnosis { .. } => "diagnosis",
        }
    }

    /// Speeds simulated one after another or side by side: 1, or a cascade's points.
    fn points(&self) -> usize {
        match self {
            Self::Simulation { .. } | Self::Diagnosis { .. } => 1,
            Self::Cascade { system, cascade } => cascade.points(system).map_or(1, |p| p.len()),
        }
    }

    /// Seconds of machine time the job simulates.
    pub fn simulated_seconds(&self) -> f64 {
        match self {
            Self::Simulation { simulation, .. } => {
                simulation.transient_time + simulation.record_time
            }
            Self::Cascade { cascade, .. } => {
                self.points() as f64 * (cascade.transient_time + cascade.record_time)
            }
            Self::Diagnosis { diagnosis, .. } => {
                let per_rig = PopulationSettings::default().transient_time
                    + diagnosis.duration().min(MAX_VERDICT_RECORD);
                2.0 * DEFAULT_RIGS as f64 * per_rig
            }
        }
    }
}

/// Runner settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunnerConfig {
    /// Jobs running at once.
    pub max_running: usize,
    /// Jobs waiting to run before submissions are refused.
    pub queue_capacity: usize,
    /// Starts after which an unfinished job (interrupted by restarts) is failed.
    pub max_attempts: u32,
    /// How long ended jobs are kept. The store is pruned as each job ends, and every minute.
    pub retention: Retention,
    /// Wall-clock time a job may run before it is stopped and failed.
    pub max_job_time: Duration,
    /// Largest result a job may keep, bytes of JSON, counted as it is written (waveforms are
    /// kept apart and do not count).
    pub max_result_bytes: usize,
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

/// A job in memory while it is queued or running.
struct LiveJob {
    cancel: AtomicBool,
    /// Set by `delete`: the job's task saves nothing more, and removes what it saved last.
    deleted: AtomicBool,
    /// Set when the job ran past the wall-clock limit (and `cancel` with it).
    timed_out: AtomicBool,
    /// Set once the job holds a run permit and is about to be saved as running.
    started: AtomicBool,
    /// Fraction done, as f64 bits.
    progress: AtomicU64,
    done: watch::Sender<bool>,
}

/// A job with its live progress.
#[derive(Debug, Clone, PartialEq)]
pub struct JobView {
    pub record: JobRecord,
    /// Fraction of simulated time done, 0 to 1 (1 once succeeded).
    pub progress: f64,
}

/// Runs jobs; one per service.
pub struct JobRunner {
    store: Arc<dyn JobStore>,
    config: RunnerConfig,
    permits: Arc<Semaphore>,
    waiting: AtomicUsize,
    running: AtomicUsize,
    live: Mutex<HashMap<String, Arc<LiveJob>>>,
    shutting_down: AtomicBool,
    /// Seconds simulated by succeeded jobs since start, as f64 bits.
    simulated_seconds: AtomicU64,
    idle: watch::Sender<usize>,
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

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
    pub fn new(store: Arc<dyn JobStore>, config: RunnerConfig) -> Arc<Self> {
        Arc::new(Self {
            store,
            permits: Arc::new(Semaphore::new(config.max_running.max(1))),
            config,
            waiting: AtomicUsize::new(0),
            running: AtomicUsize::new(0),
            live: Mutex::new(HashMap::new()),
            shutting_down: AtomicBool::new(false),
            simulated_seconds: AtomicU64::new(0f64.to_bits()),
            idle: watch::channel(0).0,
        })
    }

    fn live(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<LiveJob>>> {
        self.live
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Jobs waiting for a run permit.
    pub fn queue_depth(&self) -> usize {
        self.waiting.load(Ordering::Relaxed)
    }

    /// Jobs running now.
    pub fn running(&self) -> usize {
        self.running.load(Ordering::Relaxed)
    }

    /// Seconds of machine time simulated by jobs that succeeded since the start.
    pub fn simulated_seconds(&self) -> f64 {
        f64::from_bits(self.simulated_seconds.load(Ordering::Relaxed))
    }

    pub fn store(&self) -> &Arc<dyn JobStore> {
        &self.store
    }

    /// Accepts a job: saves it as queued and schedules it.
    pub async fn submit(self: &Arc<Self>, request: JobRequest) -> Result<JobRecord, RunnerError> {
        if self.shutting_down.load(Ordering::Relaxed) {
            return Err(RunnerError::ShuttingDown);
        }
        // Reserve a queue place first, so that concurrent submissions cannot overfill it.
        let capacity = self.config.queue_capacity;
        if self
            .waiting
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |w| {
                (w < capacity).then_some(w + 1)
            })
            .is_err()
        {
            return Err(RunnerError::QueueFull { capacity });
        }
        let record = JobRecord {
            id: uuid::Uuid::new_v4().to_string(),
            kind: request.kind().to_owned(),
            state: JobState::Queued,
            request: serde_json::to_value(&request).expect("job requests serialise"),
            created_at: now(),
            started_at: None,
            finished_at: None,
            attempts: 0,
            result: None,
            error: None,
        };
        let store = self.store.clone();
        let saved = record.clone();
        if let Err(e) = blocking(move || store.save(&saved)).await {
            self.waiting.fetch_sub(1, Ordering::AcqRel);
            return Err(e);
        }
        self.schedule(record.clone(), request);
        Ok(record)
    }

    /// Schedules every job the store holds as queued or running (after a restart).
    pub async fn recover(self: &Arc<Self>) -> Result<usize, RunnerError> {
        let store = self.store.clone();
        let unfinished = blocking(move || store.unfinished()).await?;
        let mut scheduled = 0;
        for mut record in unfinished {
            let request = serde_json::from_value::<JobRequest>(record.request.clone())
                .map_err(|e| {
                    let detail = format!("the stored request cannot be read: {e}");
                    JobFailure::new(FailureCode::InvalidRequest, detail)
                })
                .and_then(|request| {
                    if record.attempts >= self.config.max_attempts {
                        let detail = format!(
                            "interrupted by a restart {} times without finishing",
                            record.attempts
                        );
                        Err(JobFailure::new(FailureCode::Interrupted, detail))
                    } else {
                        Ok(request)
                    }
                });
            match request {
                Ok(request) => {
                    self.waiting.fetch_add(1, Ordering::AcqRel);
                    record.state = JobState::Queued;
                    self.schedule(record, request);
                    scheduled += 1;
                }
                Err(reason) => {
                    record.state = JobState::Failed;
                    record.finished_at = Some(now());
                    record.error = Some(reason);
                    self.save(record).await?;
                }
            }
        }
        Ok(scheduled)
    }

    /// Starts the task that runs `record` once a permit is free. The caller has counted it
    /// in `waiting`.
    fn schedule(self: &Arc<Self>, record: JobRecord, request: JobRequest) {
        let live = Arc::new(LiveJob {
            cancel: AtomicBool::new(false),
            deleted: AtomicBool::new(false),
            timed_out: AtomicBool::new(false),
            started: AtomicBool::new(false),
            progress: AtomicU64::new(0f64.to_bits()),
            done: watch::channel(false).0,
        });
        self.live().insert(record.id.clone(), live.clone());
        self.idle.send_modify(|n| *n += 1);
        let runner = self.clone();
        tokio::spawn(async move {
            let id = record.id.clone();
            if let Err(e) = runner.run(record, request, &live).await {
                tracing::error!(job = %id, error = %e, "job could not be run");
            }
            live.done.send_replace(true);
            runner.live().remove(&id);
            runner.idle.send_modify(|n| *n -= 1);
        });
    }

    async fn run(
        &self,
        mut record: JobRecord,
        request: JobRequest,
        live: &Arc<LiveJob>,
    ) -> Result<(), RunnerError> {
        // A cascade takes a run permit per worker thread, up to the runner's limit.
        let threads = request.points().clamp(1, self.config.max_running.max(1));
        let permit = self
            .permits
            .clone()
            .acquire_many_owned(threads as u32)
            .await;
        self.waiting.fetch_sub(1, Ordering::AcqRel);
        let Ok(_permit) = permit else {
            return Ok(());
        };
        if self.shutting_down.load(Ordering::Relaxed) {
            // Left queued in the store: the next start runs it.
            return Ok(());
        }
        if live.cancel.load(Ordering::SeqCst) {
            record.state = JobState::Cancelled;
            record.finished_at = Some(now());
            return self.persist(live, record, false).await;
        }
        live.started.store(true, Ordering::SeqCst);
        record.state = JobState::Running;
        record.started_at = Some(now());
        record.attempts += 1;
        self.persist(live, record.clone(), false).await?;
        self.running.fetch_add(1, Ordering::AcqRel);
        let simulated = request.simulated_seconds();
        let worker = live.clone();
        let max_result_bytes = self.config.max_result_bytes;
        let mut task = tokio::task::spawn_blocking(move || {
            execute(&request, &worker, threads, max_result_bytes)
        });
        let outcome = match tokio::time::timeout(self.config.max_job_time, &mut task).await {
            Ok(outcome) => outcome,
            Err(_) => {
                // The engine checks the flag between steps, so the task ends promptly.
                live.timed_out.store(true, Ordering::SeqCst);
                live.cancel.store(true, Ordering::SeqCst);
                task.await
            }
        };
        self.running.fetch_sub(1, Ordering::AcqRel);
        record.finished_at = Some(now());
        match outcome {
            Ok(Ok(computed)) if !computed.waveforms.is_empty() => {
                let (store, id) = (self.store.clone(), record.id.clone());
                let waveforms = computed.waveforms;
                match blocking(move || store.save_waveforms(&id, &waveforms)).await {
                    Ok(()) => self.succeeded(&mut record, computed.result, simulated, live),
                    Err(error) => {
                        record.state = JobState::Failed;
                        record.error = Some(JobFailure::new(
                            FailureCode::ResultNotSaved,
                            format!("the waveforms could not be saved: {error}"),
                        ));
                    }
                }
            }
            Ok(Ok(computed)) => self.succeeded(&mut record, computed.result, simulated, live),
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
            Ok(Err(Failure::Cancelled)) if self.shutting_down.load(Ordering::Relaxed) => {
                // Stopped by the shutdown, not by a user: queued again for the next start.
                record.state = JobState::Queued;
                record.finished_at = None;
            }
            Ok(Err(Failure::Cancelled)) => {
                record.state = JobState::Cancelled;
            }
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
        self.persist(live, record, true).await
    }

    /// Marks a job succeeded with its result and counts its simulated seconds.
    fn succeeded(
        &self,
        record: &mut JobRecord,
        result: serde_json::Value,
        simulated: f64,
        live: &LiveJob,
    ) {
        record.state = JobState::Succeeded;
        record.result = Some(result);
        live.progress.store(1f64.to_bits(), Ordering::Relaxed);
        let _ = self
            .simulated_seconds
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |bits| {
                Some((f64::from_bits(bits) + simulated).to_bits())
            });
    }

    /// Saves a job's new state unless it has been deleted, and removes it again when it was
    /// deleted while the save ran; an ended job then makes room under the retention.
    async fn persist(
        &self,
        live: &LiveJob,
        record: JobRecord,
        ended: bool,
    ) -> Result<(), RunnerError> {
        if live.deleted.load(Ordering::SeqCst) {
            return Ok(());
        }
        let id = record.id.clone();
        if ended {
            self.save_final(record).await?;
        } else {
            self.save(record).await?;
        }
        if live.deleted.load(Ordering::SeqCst) {
            let store = self.store.clone();
            blocking(move || store.delete(&id)).await?;
        } else if ended {
            self.prune().await?;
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

    async fn save(&self, record: JobRecord) -> Result<(), RunnerError> {
        let store = self.store.clone();
        blocking(move || store.save(&record)).await
    }

    /// Saves an ended job; when the store refuses it (a full disk refuses a large result
    /// first), saves it as failed with the reason instead, so that it does not stay running.
    async fn save_final(&self, record: JobRecord) -> Result<(), RunnerError> {
        let attempt = record.clone();
        match self.save(attempt).await {
            Ok(()) => Ok(()),
            Err(error) if record.state != JobState::Queued => {
                tracing::error!(job = %record.id, %error, "the job's end could not be saved");
                let failed = JobRecord {
                    state: JobState::Failed,
                    result: None,
                    error: Some(JobFailure::new(
                        FailureCode::ResultNotSaved,
                        format!("the result could not be saved: {error}"),
                    )),
                    ..record
                };
                self.save(failed).await
            }
            Err(error) => Err(error),
        }
    }

    /// Whether the runner has stopped taking jobs.
    pub fn is_shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::Relaxed)
    }

    /// A record with its live progress: 1 once succeeded, the engine's fraction while running.
    fn view(&self, record: JobRecord) -> JobView {
        let progress = match record.state {
            JobState::Succeeded => 1.0,
            _ => self.live().get(&record.id).map_or(0.0, |live| {
                f64::from_bits(live.progress.load(Ordering::Relaxed))
            }),
        };
        JobView { record, progress }
    }

    /// A job with its live progress.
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

    /// Cancels a queued or running job. A queued job ends as cancelled at once; a running one
    /// stops at its next step.
    pub async fn cancel(&self, id: &str) -> Result<(), RunnerError> {
        let live = self.live().get(id).cloned();
        match live {
            // Saved as ended, its task not yet gone.
            Some(_)
                if self
                    .get(id)
                    .await?
                    .is_some_and(|v| v.record.state.is_final()) =>
            {
                self.cancel_ended(id).await
            }
            Some(live) => {
                live.cancel.store(true, Ordering::SeqCst);
                if !live.started.load(Ordering::SeqCst) {
                    // Still waiting for a permit: it ends now; its task will find the flag.
                    if let Some(view) = self.get(id).await? {
                        let mut record = view.record;
                        record.state = JobState::Cancelled;
                        record.finished_at = Some(now());
                        self.save(record).await?;
                    }
                }
                Ok(())
            }
            None => self.cancel_ended(id).await,
        }
    }

    /// The answer to cancelling a job that is not live: it has ended, or it does not exist.
    async fn cancel_ended(&self, id: &str) -> Result<(), RunnerError> {
        match self.get(id).await? {
            None => Err(RunnerError::NotFound { id: id.to_owned() }),
            Some(view) => Err(RunnerError::AlreadyEnded {
                id: id.to_owned(),
                state: view.record.state,
            }),
        }
    }

    /// Removes a job and its result, cancelling it first if it is queued or running; whether
    /// there was one. A running job is waited for up to `grace` to stop; its task saves
    /// nothing after this, and what it was saving is removed.
    pub async fn delete(&self, id: &str, grace: Duration) -> Result<bool, RunnerError> {
        let live = self.live().get(id).cloned();
        let running = live.is_some();
        if let Some(live) = live {
            live.deleted.store(true, Ordering::SeqCst);
            live.cancel.store(true, Ordering::SeqCst);
            let mut done = live.done.subscribe();
            let _ = tokio::time::timeout(grace, done.wait_for(|d| *d)).await;
        }
        let store = self.store.clone();
        let key = id.to_owned();
        // A job still running when asked existed, even if its own task, seeing the flag as it
        // saved, removed the row first.
        Ok(blocking(move || store.delete(&key)).await? || running)
    }

    /// Waits up to `timeout` for a job to end; whether it did.
    pub async fn wait(&self, id: &str, timeout: Duration) -> bool {
        let Some(live) = self.live().get(id).cloned() else {
            return true;
        };
        let mut done = live.done.subscribe();
        tokio::time::timeout(timeout, done.wait_for(|d| *d))
            .await
            .is_ok()
    }

    /// Stops taking jobs, stops the running ones and waits up to `grace` for their tasks to
    /// save them back as queued.
    pub async fn shutdown(&self, grace: Duration) {
        self.shutting_down.store(true, Ordering::Relaxed);
        for live in self.live().values() {
            live.cancel.store(true, Ordering::Relaxed);
        }
        self.permits.close();
        let mut idle = self.idle.subscribe();
        let _ = tokio::time::timeout(grace, idle.wait_for(|n| *n == 0)).await;
    }
}

/// How a job's computation ended without a result.
enum Failure {
    Cancelled,
    Error(JobFailure),
}

impl From<SimulationError> for Failure {
    fn from(error: SimulationError) -> Self {
        match error {
            error if error.is_cancelled() => Self::Cancelled,
            other => Self::Error((&other).into()),
        }
    }
}

impl From<AssessmentError> for Failure {
    fn from(error: AssessmentError) -> Self {
        match error {
            error if error.is_cancelled() => Self::Cancelled,
            AssessmentError::Simulation(e) => e.into(),
            other => Self::Error((&other).into()),
        }
    }
}

impl From<CascadeError> for Failure {
    fn from(error: CascadeError) -> Self {
        match error {
            CascadeError::Simulation(e) => e.into(),
            other => Self::Error((&other).into()),
        }
    }
}

/// A job's computation done: its result as JSON, and the waveforms kept apart from it.
struct Computed {
    result: serde_json::Value,
    waveforms: Vec<Vec<f64>>,
}

/// Counts the bytes written to it.
struct ByteCount(usize);

impl std::io::Write for ByteCount {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0 += bytes.len();
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A result as JSON, once its size, counted as it is written, is within `max_bytes`.
fn kept_result(result: &impl Serialize, max_bytes: usize) -> Result<serde_json::Value, Failure> {
    let mut count = ByteCount(0);
    serde_json::to_writer(&mut count, result).expect("results serialise");
    if count.0 > max_bytes {
        return Err(Failure::Error(JobFailure::new(
            FailureCode::ResultTooLarge,
            format!(
                "the result is {} bytes of JSON; this service keeps at most {max_bytes} per job (--max-job-memory)",
                count.0
            ),
        )));
    }
    Ok(serde_json::to_value(result).expect("results serialise"))
}

/// Runs a job's computation on `threads` threads.
fn execute(
    request: &JobRequest,
    live: &LiveJob,
    threads: usize,
    max_result_bytes: usize,
) -> Result<Computed, Failure> {
    let mut report = |fraction: f64| {
        live.progress.store(fraction.to_bits(), Ordering::Relaxed);
    };
    let progress = Progress {
        report: &mut report,
        cancel: &live.cancel,
    };
    let mut waveforms = Vec::new();
    let result = match request {
        JobRequest::Simulation { system, simulation } => {
            let mut result = simulate(system, simulation, progress)?;
            // Samples are kept apart, as binary, and served from their own resource.
            waveforms = result
                .channels
                .iter_mut()
                .filter_map(|c| c.samples.take())
                .collect();
            kept_result(&result, max_result_bytes)?
        }
        JobRequest::Cascade { system, cascade: c } => {
            kept_result(&cascade(system, c, threads, progress)?, max_result_bytes)?
        }
        JobRequest::Diagnosis { system, diagnosis } => {
            let settings = PopulationSettings {
                threads,
                ..PopulationSettings::default()
            };
            let report = diagnose_against_model(system, diagnosis, settings, progress)?;
            kept_result(&report, max_result_bytes)?
        }
    };
    Ok(Computed { result, waveforms })
}
