use std::sync::Arc;
use std::time::Duration;

use rotordiag::jobs::{
    CancelOutcome, FailureCode, JobRecord, JobRequest, JobRunner, JobState, JobStore, Lease,
    Retention, RunnerConfig, SqliteStore, StoreError,
};
use rotordiag::simulation::SimulationRequest;

/// A store that refuses any job carrying a result, as a full disk refuses the largest
/// write first.
struct FullDisk(SqliteStore);

impl JobStore for FullDisk {
    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        self.0.save(job)
    }
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        self.0.claim(replica, lease_seconds, max_attempts)
    }
    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        self.0.renew(id, replica, lease_seconds, progress)
    }
    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        if job.result.is_some() {
            return Err(StoreError::Database(rusqlite::Error::SqliteFailure(
                rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_FULL),
                Some("database or disk is full".into()),
            )));
        }
        self.0.finish(job, replica, waveforms)
    }
    fn release(&self, id: &str, replica: &str) -> Result<bool, StoreError> {
        self.0.release(id, replica)
    }
    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        self.0.request_cancel(id, now)
    }
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.0.get(id)
    }
    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        self.0.list(offset, limit)
    }
    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        self.0.count_by_state()
    }
    fn ping(&self) -> Result<(), StoreError> {
        self.0.ping()
    }
    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        self.0.delete(id)
    }
    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        self.0.prune(ended_before, keep)
    }
    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        self.0.waveform(id, channel)
    }
}

#[tokio::test]
async fn a_result_the_store_cannot_take_fails_the_job_with_the_reason() {
    let dir = std::env::temp_dir().join(format!("rotordiag-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let store = FullDisk(SqliteStore::open(&dir.join("jobs.db")).unwrap());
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
    let mut simulation =
        SimulationRequest::at_speeds([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)].into());
    simulation.transient_time = 0.1;
    simulation.record_time = 0.1;
    let system = rotordiag::model::preset("dual-rotor-rig").unwrap();
    let record = runner
        .submit(JobRequest::Simulation { system, simulation })
        .await
        .unwrap();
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
