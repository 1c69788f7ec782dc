//! [`JobStore`] on [`PgStore`], shared by replicas (`--database postgres://…`).
//!
//! The queue is the table: a claim takes the oldest claimable row with `FOR UPDATE SKIP
//! LOCKED`, so replicas never wait on each other's claims; leases are times on the database's
//! clock, so that replicas' clocks need not agree. Every change another replica may wait on is
//! announced with `NOTIFY rotordiag_jobs` in its transaction, and [`JobStore::listen`] turns
//! them back into [`JobEvent`]s.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use postgres::fallible_iterator::FallibleIterator;
use postgres::{Client, NoTls, Row, Transaction};

use super::failure::JobFailure;
use super::store::{
    Attempt, CancelOutcome, Enqueued, EventSink, JobEvent, JobRecord, JobState, JobStore, Lease,
    every_state, on_claim,
};
use crate::store::{PgStore, StoreError, bigint, now, waveform_bytes, waveform_samples};

/// The advisory lock that submissions take in turn (the bytes of "rdqueue").
const ENQUEUE_LOCK: i64 = 0x72_64_71_75_65_75_65;

/// Inserts `job`, or writes its changes over the stored row.
fn write_job(transaction: &mut Transaction<'_>, job: &JobRecord) -> Result<(), StoreError> {
    transaction.execute(
        "INSERT INTO jobs (id, kind, state, request, created_at, started_at, finished_at,
             attempts, result, error, replica, progress)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)
         ON CONFLICT (id) DO UPDATE SET state = $3, started_at = $6, finished_at = $7,
             attempts = $8, result = $9, error = $10, replica = $11, progress = $12",
        &[
            &job.id,
            &job.kind,
            &job.state.as_str(),
            &job.request,
            &job.created_at,
            &job.started_at,
            &job.finished_at,
            &attempts(job),
            &job.result,
            &failure_json(job),
            &job.replica,
            &job.progress,
        ],
    )?;
    Ok(())
}

/// The channel of the store's notifications.
const CHANNEL: &str = "rotordiag_jobs";

/// The database's clock, s since the Unix epoch: what leases are measured on.
const DB_NOW: &str = "extract(epoch from clock_timestamp())::double precision";

/// Columns of a full job row, in the order [`row_to_job`] reads them.
const COLUMNS: &str = "id, kind, state, request, created_at, started_at, finished_at, attempts, \
    result, error, replica, progress";

fn row_to_job(row: &Row) -> Result<JobRecord, StoreError> {
    let state: String = row.try_get(2)?;
    let attempts: i32 = row.try_get(7)?;
    let error: Option<serde_json::Value> = row.try_get(9)?;
    Ok(JobRecord {
        id: row.try_get(0)?,
        kind: row.try_get(1)?,
        state: JobState::parse(&state).unwrap_or(JobState::Failed),
        request: row.try_get(3)?,
        created_at: row.try_get(4)?,
        started_at: row.try_get(5)?,
        finished_at: row.try_get(6)?,
        attempts: u32::try_from(attempts).unwrap_or(0),
        result: row.try_get(8)?,
        error: error.map(|e| {
            serde_json::from_value(e.clone())
                .unwrap_or_else(|_| JobFailure::from_stored(&e.to_string()))
        }),
        replica: row.try_get(10)?,
        progress: row.try_get(11)?,
    })
}

fn failure_json(job: &JobRecord) -> Option<serde_json::Value> {
    job.error
        .as_ref()
        .map(|e| serde_json::to_value(e).expect("failures serialise"))
}

fn attempts(job: &JobRecord) -> i32 {
    i32::try_from(job.attempts).unwrap_or(i32::MAX)
}

/// Announces `payload` to every replica when the transaction commits.
fn notify(transaction: &mut Transaction<'_>, payload: &str) -> Result<(), StoreError> {
    transaction.execute("SELECT pg_notify($1, $2)", &[&CHANNEL, &payload])?;
    Ok(())
}

/// What a claim found: the oldest claimable row, locked, skipping rows other claims hold.
fn next_claimable(
    transaction: &mut Transaction<'_>,
) -> Result<Option<(JobRecord, bool)>, StoreError> {
    let row = transaction.query_opt(
        &format!(
            "SELECT {COLUMNS}, cancel_requested FROM jobs
             WHERE state = 'queued' OR (state = 'running' AND (lease_until IS NULL OR lease_until < {DB_NOW}))
             ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED"
        ),
        &[],
    )?;
    row.map(|row| Ok((row_to_job(&row)?, row.try_get(12)?)))
        .transpose()
}

impl JobStore for PgStore {
    fn save(&self, job: &JobRecord) -> Result<(), StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        write_job(&mut transaction, job)?;
        let payload = match job.state {
            JobState::Queued => "queued".to_owned(),
            _ => format!("ended:{}", job.id),
        };
        notify(&mut transaction, &payload)?;
        transaction.commit()?;
        Ok(())
    }

    fn enqueue(&self, job: &JobRecord, capacity: u64) -> Result<Enqueued, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        // Submissions wait on each other here, so that each counts the ones before it; claims
        // and the other writes are not held up (a claim only lowers the count).
        transaction.execute("SELECT pg_advisory_xact_lock($1)", &[&ENQUEUE_LOCK])?;
        let taken = transaction.query_opt("SELECT 1 FROM jobs WHERE id = $1", &[&job.id])?;
        if taken.is_some() {
            return Ok(Enqueued::Exists);
        }
        let queued: i64 = transaction
            .query_one(
                "SELECT count(*) FROM jobs WHERE state = $1",
                &[&JobState::Queued.as_str()],
            )?
            .get(0);
        if queued.unsigned_abs() >= capacity {
            return Ok(Enqueued::Full);
        }
        write_job(&mut transaction, job)?;
        notify(&mut transaction, "queued")?;
        transaction.commit()?;
        Ok(Enqueued::Queued)
    }

    fn claim(
        &self,
        replica: &str,
        lease_seconds: f64,
        max_attempts: u32,
    ) -> Result<Option<JobRecord>, StoreError> {
        let mut client = self.connection()?;
        loop {
            let mut transaction = client.transaction()?;
            let Some((job, cancel)) = next_claimable(&mut transaction)? else {
                transaction.commit()?;
                return Ok(None);
            };
            let (job, runs) = on_claim(job, cancel, replica, max_attempts, now());
            let lease = runs.then_some(lease_seconds);
            transaction.execute(
                &format!(
                    "UPDATE jobs SET state = $2, started_at = $3, finished_at = $4, attempts = $5,
                         error = $6, replica = $7, progress = $8, lease_until = {DB_NOW} + $9
                     WHERE id = $1"
                ),
                &[
                    &job.id,
                    &job.state.as_str(),
                    &job.started_at,
                    &job.finished_at,
                    &attempts(&job),
                    &failure_json(&job),
                    &job.replica,
                    &job.progress,
                    &lease,
                ],
            )?;
            if !runs {
                notify(&mut transaction, &format!("ended:{}", job.id))?;
            }
            transaction.commit()?;
            if runs {
                return Ok(Some(job));
            }
        }
    }

    fn renew(
        &self,
        id: &str,
        replica: &str,
        lease_seconds: f64,
        progress: f64,
    ) -> Result<Lease, StoreError> {
        let row = self.connection()?.query_opt(
            &format!(
                "UPDATE jobs SET lease_until = {DB_NOW} + $3, progress = $4
                 WHERE id = $1 AND replica = $2 AND state = 'running' RETURNING cancel_requested"
            ),
            &[&id, &replica, &lease_seconds, &progress],
        )?;
        Ok(match row {
            Some(row) => Lease::Held {
                cancel_requested: row.try_get(0)?,
            },
            None => Lease::Lost,
        })
    }

    fn finish(
        &self,
        job: &JobRecord,
        replica: &str,
        waveforms: &[Vec<f64>],
    ) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let ended = transaction.execute(
            "UPDATE jobs SET state = $3, finished_at = $4, result = $5, error = $6, progress = $7,
                 lease_until = NULL
             WHERE id = $1 AND replica = $2 AND state = 'running'",
            &[
                &job.id,
                &replica,
                &job.state.as_str(),
                &job.finished_at,
                &job.result,
                &failure_json(job),
                &job.progress,
            ],
        )? == 1;
        if !ended {
            return Ok(false);
        }
        for (channel, samples) in waveforms.iter().enumerate() {
            transaction.execute(
                "INSERT INTO waveforms (job_id, channel, samples) VALUES ($1, $2, $3)
                 ON CONFLICT (job_id, channel) DO UPDATE SET samples = $3",
                &[&job.id, &(channel as i32), &waveform_bytes(samples)],
            )?;
        }
        notify(&mut transaction, &format!("ended:{}", job.id))?;
        transaction.commit()?;
        Ok(true)
    }

    fn release(&self, id: &str, replica: &str, attempt: Attempt) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let released = transaction.execute(
            "UPDATE jobs SET state = 'queued', lease_until = NULL, progress = 0,
                 attempts = GREATEST(attempts - $3, 0),
                 started_at = CASE WHEN attempts - $3 <= 0 THEN NULL ELSE started_at END
             WHERE id = $1 AND replica = $2 AND state = 'running'",
            &[&id, &replica, &attempt.returned()],
        )? == 1;
        notify(&mut transaction, "queued")?;
        transaction.commit()?;
        Ok(released)
    }

    fn request_cancel(&self, id: &str, now: f64) -> Result<CancelOutcome, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let state: Option<String> = transaction
            .query_opt("SELECT state FROM jobs WHERE id = $1 FOR UPDATE", &[&id])?
            .map(|row| row.try_get(0))
            .transpose()?;
        let state = state.as_deref().and_then(JobState::parse);
        let outcome = match state {
            None => CancelOutcome::NotFound,
            Some(JobState::Queued) => {
                transaction.execute(
                    "UPDATE jobs SET state = 'cancelled', finished_at = $2 WHERE id = $1",
                    &[&id, &now],
                )?;
                notify(&mut transaction, &format!("ended:{id}"))?;
                CancelOutcome::Cancelled
            }
            Some(JobState::Running) => {
                transaction.execute(
                    "UPDATE jobs SET cancel_requested = true WHERE id = $1",
                    &[&id],
                )?;
                notify(&mut transaction, &format!("cancel:{id}"))?;
                CancelOutcome::Requested
            }
            Some(ended) => CancelOutcome::AlreadyEnded(ended),
        };
        transaction.commit()?;
        Ok(outcome)
    }

    fn listen(&self, sink: EventSink) -> Result<(), StoreError> {
        let (config, closed) = (self.config().clone(), self.closed());
        // The first connection now, so that a store that cannot listen says so at the start.
        let client = listening_client(&config)?;
        std::thread::Builder::new()
            .name("rotordiag-listen".into())
            .spawn(move || listen_until_closed(client, &config, &closed, &sink))
            .map_err(|e| StoreError::Postgres(format!("the listener thread did not start: {e}")))?;
        Ok(())
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        self.connection()?
            .query_opt(&format!("SELECT {COLUMNS} FROM jobs WHERE id = $1"), &[&id])?
            .map(|row| row_to_job(&row))
            .transpose()
    }

    fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        let mut client = self.connection()?;
        let total: i64 = client
            .query_one("SELECT COUNT(*) FROM jobs", &[])?
            .try_get(0)?;
        let rows = client.query(
            "SELECT id, kind, state, 'null'::jsonb, created_at, started_at, finished_at, attempts,
                 NULL::jsonb, error, replica, progress
             FROM jobs ORDER BY seq DESC LIMIT $1 OFFSET $2",
            &[&bigint(limit), &bigint(offset)],
        )?;
        let jobs = rows.iter().map(row_to_job).collect::<Result<_, _>>()?;
        Ok((jobs, total.unsigned_abs()))
    }

    fn count_by_state(&self) -> Result<Vec<(JobState, u64)>, StoreError> {
        let rows = self
            .connection()?
            .query("SELECT state, COUNT(*) FROM jobs GROUP BY state", &[])?;
        let mut counts = Vec::with_capacity(rows.len());
        for row in rows {
            counts.push((row.try_get::<_, String>(0)?, row.try_get::<_, i64>(1)?));
        }
        Ok(every_state(&counts))
    }

    fn ping(&self) -> Result<(), StoreError> {
        self.connection()?.query_one("SELECT 1", &[])?;
        Ok(())
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        let mut client = self.connection()?;
        let mut transaction = client.transaction()?;
        let removed = transaction.execute("DELETE FROM jobs WHERE id = $1", &[&id])? > 0;
        if removed {
            notify(&mut transaction, &format!("deleted:{id}"))?;
        }
        transaction.commit()?;
        Ok(removed)
    }

    fn prune(&self, ended_before: f64, keep: u64) -> Result<u64, StoreError> {
        let removed = self.connection()?.execute(
            "DELETE FROM jobs WHERE state NOT IN ('queued', 'running') AND (finished_at < $1
                 OR seq NOT IN (SELECT seq FROM jobs WHERE state NOT IN ('queued', 'running')
                                ORDER BY seq DESC LIMIT $2))",
            &[&ended_before, &bigint(keep)],
        )?;
        Ok(removed)
    }

    fn waveform(&self, id: &str, channel: usize) -> Result<Option<Vec<f64>>, StoreError> {
        let channel = i32::try_from(channel).unwrap_or(i32::MAX);
        let row = self.connection()?.query_opt(
            "SELECT samples FROM waveforms WHERE job_id = $1 AND channel = $2",
            &[&id, &channel],
        )?;
        row.map(|row| waveform_samples(&row.try_get::<_, Vec<u8>>(0)?))
            .transpose()
    }
}

/// A connection that listens on the store's channel.
fn listening_client(config: &postgres::Config) -> Result<Client, StoreError> {
    let mut client = config.connect(NoTls)?;
    client.batch_execute(&format!("LISTEN {CHANNEL}"))?;
    Ok(client)
}

/// Passes notifications to `sink` until the store closes, reconnecting after a lost
/// connection (a waiter or an idle replica polls meanwhile).
fn listen_until_closed(
    mut client: Client,
    config: &postgres::Config,
    closed: &AtomicBool,
    sink: &EventSink,
) {
    while !closed.load(Ordering::Relaxed) {
        if forward_for_a_second(&mut client, sink) {
            continue;
        }
        let Some(fresh) = reconnect(config, closed) else {
            return;
        };
        client = fresh;
        // What was missed while away: the dispatcher and the waiters look again.
        sink(JobEvent::Queued);
    }
}

/// Forwards what arrives within a second; false when the connection is lost.
fn forward_for_a_second(client: &mut Client, sink: &EventSink) -> bool {
    let mut notifications = client.notifications();
    let mut batch = notifications.timeout_iter(Duration::from_secs(1));
    loop {
        match batch.next() {
            Ok(Some(notification)) => deliver(notification.payload(), sink),
            Ok(None) => break,
            Err(error) => {
                tracing::warn!(%error, "the store's listener lost its connection");
                return false;
            }
        }
    }
    drop(batch);
    drop(notifications);
    !client.is_closed()
}

/// Tries to listen again every second until it can, or the store closes (None).
fn reconnect(config: &postgres::Config, closed: &AtomicBool) -> Option<Client> {
    while !closed.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_secs(1));
        match listening_client(config) {
            Ok(client) => return Some(client),
            Err(error) => tracing::warn!(%error, "the store's listener cannot reconnect yet"),
        }
    }
    None
}

/// A notification's payload as events.
fn deliver(payload: &str, sink: &EventSink) {
    match payload.split_once(':') {
        None if payload == "queued" => sink(JobEvent::Queued),
        Some(("ended", id)) => sink(JobEvent::Ended(id.to_owned())),
        Some(("cancel", id)) => sink(JobEvent::Cancel(id.to_owned())),
        Some(("deleted", id)) => {
            sink(JobEvent::Cancel(id.to_owned()));
            sink(JobEvent::Ended(id.to_owned()));
        }
        _ => tracing::debug!(payload, "unknown store notification ignored"),
    }
}
