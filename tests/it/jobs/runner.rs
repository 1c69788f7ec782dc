use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rotordiag::jobs::{
    Attempt, CancelOutcome, Enqueued, FailureCode, JobRecord, JobRequest, JobRunner, JobState,
    JobStore, Lease, Retention, RunnerConfig,
};
use rotordiag::simulation::SimulationRequest;
use rotordiag::store::{SqliteStore, StoreError};

/// A SQLite store with a fault of a real deployment put in.
struct Faulty {
    store: SqliteStore,
    fault: Fault,
}

enum Fault {
    /// Refuses any job carrying a result, as a full disk refuses the largest write first.
    FullDisk,
    /// Holds the first claim until `go` is sent, as a slow database holds a claim while the
    /// shutdown begins; tells `entered` when it holds it and `claimed` what it took.
    SlowClaim {
        entered: SyncSender<()>,
        go: Mutex<Option<Receiver<()>>>,
        claimed: SyncSender<Option<String>>,
    },
}

impl JobStore for Faulty {
    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        self.store.save(job)
    }
    fn enqueue(&self, job: &JobRecord, capacity: u64) -> Result<Enqueued, StoreError> {
        self.store.enqueue(job, capacity)
    }
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        let Fault::SlowClaim {
            entered,
            go,
            claimed,
        } = &self.fault
        else {
            return self.store.claim(replica, lease_seconds, max_attempts);
        };
        let held = go.lock().unwrap().take();
        if let Some(go) = held {
            entered.send(()).ok();
            go.recv().ok();
            let job = self.store.claim(replica, lease_seconds, max_attempts)?;
            claimed.send(job.as_ref().map(|j| j.id.clone())).ok();
            return Ok(job);
        }
        self.store.claim(replica, lease_seconds, max_attempts)
    }
    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        self.store.renew(id, replica, lease_seconds, progress)
    }
    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        if matches!(self.fault, Fault::FullDisk) && job.result.is_some() {
            return Err(StoreError::from(rusqlite::Error::SqliteFailure(
                rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_FULL),
                Some("database or disk is full".into()),
            )));
        }
        self.store.finish(job, replica, waveforms)
    }
    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError> {
        self.store.release(id, replica, attempt)
    }
    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        self.store.request_cancel(id, now)
    }
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.store.get(id)
    }
    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        self.store.list(offset, limit)
    }
    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        self.store.count_by_state()
    }
    fn ping(&self) -> Result<(), StoreError> {
        self.store.ping()
    }
    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        self.store.delete(id)
    }
    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        self.store.prune(ended_before, keep)
    }
    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        self.store.waveform(id, channel)
    }
}

/// A runner of one slot on `store`, started.
async fn started(store: Faulty) -> Arc<JobRunner> {
    let runner = JobRunner::new(
        Arc::new(store),
        RunnerConfig {
            max_running: 1,
            queue_capacity: 4,
            max_attempts: 3,
            retention: Retention::DEFAULT,
            max_job_time: Duration::from_secs(600),
            max_result_bytes: 1 << 30,
            lease: RunnerConfig::LEASE,
            poll_interval: RunnerConfig::POLL_INTERVAL,
        },
        "test".to_owned(),
    );
    runner.start().await.unwrap();
    runner
}

/// The preset's paper point, `seconds` of transient and as many recorded.
fn simulation(seconds: f64) -> JobRequest {
    let mut simulation =
        SimulationRequest::at_speeds([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)].into());
    simulation.transient_time = seconds;
    simulation.record_time = seconds;
    let system = rotordiag::model::preset("dual-rotor-rig").unwrap();
    JobRequest::Simulation { system, simulation }
}

/// What `channel` receives within 30 s, waited for off the runtime.
async fn received<T: Send + 'static>(
    channel: Receiver<T>,
) -> Result<T, std::sync::mpsc::RecvTimeoutError> {
    tokio::task::spawn_blocking(move || channel.recv_timeout(Duration::from_secs(30)))
        .await
        .unwrap()
}

fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rotordiag-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[tokio::test]
async fn a_result_the_store_cannot_take_fails_the_job_with_the_reason() {
    let dir = scratch_dir("full");
    let runner = started(Faulty {
        store: SqliteStore::open(&dir.join("jobs.db")).unwrap(),
        fault: Fault::FullDisk,
    })
    .await;
    let record = runner.submit(simulation(0.1)).await.unwrap();
    assert!(runner.wait(&record.id, Duration::from_secs(60)).await);
    let job = runner.get(&record.id).await.unwrap().unwrap().record;
    assert_eq!(job.state, JobState::Failed, "{job:?}");
    let failure = job.error.unwrap();
    assert_eq!(failure.code, FailureCode::ResultNotSaved);
    let reason = failure.detail;
    assert!(
        reason.contains("could not be saved") && reason.contains("full"),
        "{reason}"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// A claim under way when the shutdown begins takes a job the shutdown cannot stop: the job
/// goes back to the queue without running, and the attempt the claim counted is given back
/// (it was counted, and a job restarted `max_attempts` times in a row failed one start early).
#[tokio::test]
async fn a_job_claimed_as_the_shutdown_begins_goes_back_with_its_attempt() {
    let dir = scratch_dir("slow-claim");
    let (entered, holding) = sync_channel(1);
    let (go, held) = sync_channel(1);
    let (claimed, took) = sync_channel(1);
    let runner = started(Faulty {
        store: SqliteStore::open(&dir.join("jobs.db")).unwrap(),
        fault: Fault::SlowClaim {
            entered,
            go: Mutex::new(Some(held)),
            claimed,
        },
    })
    .await;
    let record = runner.submit(simulation(1.0)).await.unwrap();
    assert_eq!(
        received(holding).await,
        Ok(()),
        "the dispatcher's claim is held"
    );
    runner.shutdown(Duration::from_secs(30)).await;
    go.send(()).unwrap();
    let took = received(took).await;
    assert_eq!(
        took,
        Ok(Some(record.id.clone())),
        "the held claim took the job"
    );
    let store = runner.store().clone();
    let mut job = store.get(&record.id).unwrap().unwrap();
    for _ in 0..300 {
        if job.state != JobState::Running {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        job = store.get(&record.id).unwrap().unwrap();
    }
    let as_queued = (job.state, job.attempts, job.started_at);
    assert_eq!(as_queued, (JobState::Queued, 0, None), "{}", job.id);
    std::fs::remove_dir_all(dir).ok();
}
