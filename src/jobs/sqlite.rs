//! [`JobStore`] on the embedded [`SqliteStore`]: the jobs' and waveforms' queries, a claim
//! under SQLite's write lock (`BEGIN IMMEDIATE`).

use rusqlite::{Connection, OptionalExtension, Transaction, TransactionBehavior, params};

use super::failure::JobFailure;
use super::store::{
    Attempt, CancelOutcome, Enqueued, JobRecord, JobState, JobStore, Lease, every_state, on_claim,
};
use crate::store::{SqliteStore, StoreError, corrupt, now, waveform_bytes, waveform_samples};

/// Inserts `job`, or writes its changes over the stored row.
fn write_job(c: &Connection, job: &JobRecord) -> rusqlite::Result<usize> {
    c.execute(
        "INSERT INTO jobs (id, kind, state, request, created_at, started_at, finished_at,
             attempts, result, error, replica, progress)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)
         ON CONFLICT (id) DO UPDATE SET state = ?3, started_at = ?6, finished_at = ?7,
             attempts = ?8, result = ?9, error = ?10, replica = ?11, progress = ?12",
        params![
            job.id,
            job.kind,
            job.state.as_str(),
            job.request.to_string(),
            job.created_at,
            job.started_at,
            job.finished_at,
            job.attempts,
            job.result.as_ref().map(|r| r.to_string()),
            job.error
                .as_ref()
                .map(|e| serde_json::to_string(e).expect("failures serialise")),
            job.replica,
            job.progress,
        ],
    )
}

fn parse_json(id: &str, text: Option<String>) -> Result<Option<serde_json::Value>, StoreError> {
    text.map(|t| serde_json::from_str(&t).map_err(|e| corrupt(format!("job {id}"), e)))
        .transpose()
}

/// Columns of a full row, in the order `row_to_job` reads them.
const COLUMNS: &str = "id, kind, state, request, created_at, started_at, finished_at, attempts, \
    result, error, replica, progress";

fn row_to_job(row: &rusqlite::Row<'_>) -> rusqlite::Result<(JobRecord, String, Option<String>)> {
    let state: String = row.get(2)?;
    let request: String = row.get(3)?;
    let result: Option<String> = row.get(8)?;
    Ok((
        JobRecord {
            id: row.get(0)?,
            kind: row.get(1)?,
            state: JobState::parse(&state).unwrap_or(JobState::Failed),
            request: serde_json::Value::Null,
            created_at: row.get(4)?,
            started_at: row.get(5)?,
            finished_at: row.get(6)?,
            attempts: row.get(7)?,
            result: None,
            error: row
                .get::<_, Option<String>>(9)?
                .map(|text| JobFailure::from_stored(&text)),
            replica: row.get(10)?,
            progress: row.get(11)?,
        },
        request,
        result,
    ))
}

fn complete(parts: (JobRecord, String, Option<String>)) -> Result<JobRecord, StoreError> {
    let (mut job, request, result) = parts;
    job.request =
        serde_json::from_str(&request).map_err(|e| corrupt(format!("job {}", job.id), e))?;
    job.result = parse_json(&job.id, result)?;
    Ok(job)
}

fn failure_text(job: &JobRecord) -> Option<String> {
    job.error
        .as_ref()
        .map(|e| serde_json::to_string(e).expect("failures serialise"))
}

impl SqliteStore {
    /// The oldest claimable job and whether its cancel was asked for.
    fn next_claimable(c: &Connection, now: f64) -> Result<Option<(JobRecord, bool)>, StoreError> {
        c.query_row(
            &format!(
                "SELECT {COLUMNS}, cancel_requested FROM jobs
                 WHERE state = 'queued' OR (state = 'running' AND (lease_until IS NULL OR lease_until < ?1))
                 ORDER BY seq LIMIT 1"
            ),
            [now],
            |row| Ok((row_to_job(row)?, row.get::<_, bool>(12)?)),
        )
        .optional()?
        .map(|(parts, cancel)| Ok((complete(parts)?, cancel)))
        .transpose()
    }

    /// Writes what a claim decided, with the lease when the job runs.
    fn write_claimed(
        c: &Connection,
        job: &JobRecord,
        lease_until: Option<f64>,
    ) -> Result<(), StoreError> {
        c.execute(
            "UPDATE jobs SET state = ?2, started_at = ?3, finished_at = ?4, attempts = ?5,
                 error = ?6, replica = ?7, progress = ?8, lease_until = ?9 WHERE id = ?1",
            params![
                job.id,
                job.state.as_str(),
                job.started_at,
                job.finished_at,
                job.attempts,
                failure_text(job),
                job.replica,
                job.progress,
                lease_until,
            ],
        )?;
        Ok(())
    }
}

impl JobStore for SqliteStore {
    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        self.with(|c| {
            loop {
                let now = now();
                // IMMEDIATE: the write lock from the start, so that a second process on the same
                // file cannot claim the same row.
                c.execute_batch("BEGIN IMMEDIATE")?;
                let outcome = Self::next_claimable(c, now).and_then(|found| {
                    let Some((job, cancel)) = found else {
                        return Ok(None);
                    };
                    let (job, runs) = on_claim(job, cancel, replica, max_attempts, now);
                    Self::write_claimed(c, &job, runs.then_some(now + lease_seconds))?;
                    Ok(Some((job, runs)))
                });
                match outcome {
                    Ok(found) => {
                        c.execute_batch("COMMIT")?;
                        match found {
                            None => return Ok(None),
                            Some((job, true)) => return Ok(Some(job)),
                            Some((_, false)) => continue,
                        }
                    }
                    Err(error) => {
                        c.execute_batch("ROLLBACK")?;
                        return Err(error);
                    }
                }
            }
        })
    }

    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        self.with(|c| {
            let cancel: Option<bool> = c
                .query_row(
                    "UPDATE jobs SET lease_until = ?3, progress = ?4
                     WHERE id = ?1 AND replica = ?2 AND state = 'running' RETURNING cancel_requested",
                    params![id, replica, now() + lease_seconds, progress],
                    |r| r.get(0),
                )
                .optional()?;
            Ok(cancel.map_or(Lease::Lost, |cancel_requested| Lease::Held { cancel_requested }))
        })
    }

    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        self.with(|c| {
            let transaction = c.unchecked_transaction()?;
            let ended = transaction.execute(
                "UPDATE jobs SET state = ?3, finished_at = ?4, result = ?5, error = ?6,
                     progress = ?7, lease_until = NULL
                 WHERE id = ?1 AND replica = ?2 AND state = 'running'",
                params![
                    job.id,
                    replica,
                    job.state.as_str(),
                    job.finished_at,
                    job.result.as_ref().map(|r| r.to_string()),
                    failure_text(job),
                    job.progress,
                ],
            )? == 1;
            if ended {
                let mut statement = transaction.prepare(
                    "INSERT OR REPLACE INTO waveforms (job_id, channel, samples) VALUES (?1, ?2, ?3)",
                )?;
                for (channel, samples) in waveforms.iter().enumerate() {
                    statement.execute(params![job.id, channel as i64, waveform_bytes(samples)])?;
                }
            }
            transaction.commit()?;
            Ok(ended)
        })
    }

    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError> {
        self.with(|c| {
            Ok(c.execute(
                "UPDATE jobs SET state = 'queued', lease_until = NULL, progress = 0,
                     attempts = MAX(attempts - ?3, 0),
                     started_at = CASE WHEN attempts - ?3 <= 0 THEN NULL ELSE started_at END
                 WHERE id = ?1 AND replica = ?2 AND state = 'running'",
                params![id, replica, attempt.returned()],
            )? == 1)
        })
    }

    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        self.with(|c| {
            let transaction = c.unchecked_transaction()?;
            let state: Option<String> = transaction
                .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
                .optional()?;
            let outcome = match state.as_deref().and_then(JobState::parse) {
                None => CancelOutcome::NotFound,
                Some(JobState::Queued) => {
                    transaction.execute(
                        "UPDATE jobs SET state = 'cancelled', finished_at = ?2 WHERE id = ?1",
                        params![id, now],
                    )?;
                    CancelOutcome::Cancelled
                }
                Some(JobState::Running) => {
                    transaction
                        .execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?1", [id])?;
                    CancelOutcome::Requested
                }
                Some(ended) => CancelOutcome::AlreadyEnded(ended),
            };
            transaction.commit()?;
            Ok(outcome)
        })
    }

    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        self.with(|c| {
            write_job(c, job)?;
            Ok(())
        })
    }

    fn enqueue(&self, job: &JobRecord, capacity: u64) -> Result<Enqueued, StoreError> {
        self.with(|c| {
            // BEGIN IMMEDIATE: the write lock before the count, so that no other connection
            // to the file queues a job between the count and the insert.
            let transaction = Transaction::new_unchecked(c, TransactionBehavior::Immediate)?;
            let taken = transaction
                .query_row("SELECT 1 FROM jobs WHERE id = ?1", [&job.id], |_| Ok(()))
                .optional()?;
            if taken.is_some() {
                return Ok(Enqueued::Exists);
            }
            let queued: i64 = transaction.query_row(
                "SELECT count(*) FROM jobs WHERE state = ?1",
                [JobState::Queued.as_str()],
                |r| r.get(0),
            )?;
            if queued.unsigned_abs() >= capacity {
                return Ok(Enqueued::Full);
            }
            write_job(&transaction, job)?;
            transaction.commit()?;
            Ok(Enqueued::Queued)
        })
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.with(|c| {
            c.query_row(
                &format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"),
                [id],
                row_to_job,
            )
            .optional()?
            .map(complete)
            .transpose()
        })
    }

    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        self.with(|c| {
            let total: i64 = c.query_row("SELECT COUNT(*) FROM jobs", [], |r| r.get(0))?;
            // SQLite integers are i64; page bounds beyond that are clamped.
            let (limit, offset) = (
                i64::try_from(limit).unwrap_or(i64::MAX),
                i64::try_from(offset).unwrap_or(i64::MAX),
            );
            let mut statement = c.prepare(
                "SELECT id, kind, state, 'null', created_at, started_at, finished_at, attempts, NULL, error,
                     replica, progress
                 FROM jobs ORDER BY seq DESC LIMIT ?1 OFFSET ?2",
            )?;
            let jobs = statement
                .query_map(params![limit, offset], row_to_job)?
                .map(|row| row.map_err(StoreError::from).and_then(complete))
                .collect::<Result<_, _>>()?;
            Ok((jobs, total.unsigned_abs()))
        })
    }

    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        self.with(|c| {
            let mut statement = c.prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state")?;
            let counts = statement
                .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(every_state(&counts))
        })
    }

    fn ping(&self) -> Result<(), StoreError> {
        self.with(|c| Ok(c.query_row("SELECT 1", [], |_| Ok(()))?))
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        self.with(|c| {
            c.execute("DELETE FROM waveforms WHERE job_id = ?1", [id])?;
            Ok(c.execute("DELETE FROM jobs WHERE id = ?1", [id])? > 0)
        })
    }

    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        self.with(|c| {
            let bytes: Option<Vec<u8>> = c
                .query_row(
                    "SELECT samples FROM waveforms WHERE job_id = ?1 AND channel = ?2",
                    params![id, i64::try_from(channel).unwrap_or(i64::MAX)],
                    |r| r.get(0),
                )
                .optional()?;
            bytes.map(|b| waveform_samples(&b)).transpose()
        })
    }

    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        self.with(|c| {
            let removed = c.execute(
                "DELETE FROM jobs WHERE state NOT IN ('queued', 'running') AND (finished_at < ?1
                     OR seq NOT IN (SELECT seq FROM jobs WHERE state NOT IN ('queued', 'running')
                                    ORDER BY seq DESC LIMIT ?2))",
                params![ended_before, i64::try_from(keep).unwrap_or(i64::MAX)],
            )?;
            if removed > 0 {
                c.execute(
                    "DELETE FROM waveforms WHERE job_id NOT IN (SELECT id FROM jobs)",
                    [],
                )?;
                c.execute_batch("PRAGMA incremental_vacuum")?;
            }
            Ok(removed as u64)
        })
    }
}
