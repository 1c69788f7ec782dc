//! One store conformance suite, run against SQLite and against the test's PostgreSQL: the
//! queue (claims, leases, fencing, attempts, cancel, release), results and waveforms, and the
//! machines and their measurements (versions checked on write, no measurement without its
//! machine, the machine limit under concurrent creates). A behaviour either store lacks fails
//! here.

use std::collections::HashSet;
use std::sync::Arc;
use std::time::Duration;

use rotordiag::diagnosis::{DiagnosisOptions, DiagnosisReport, diagnose};
use rotordiag::jobs::{
    Attempt, CancelOutcome, Enqueued, FailureCode, JobEvent, JobRecord, JobState, JobStore, Lease,
};
use rotordiag::machines::{Added, Machine, MachineSpec, MachineStore, StoredMeasurement, Written};
use rotordiag::store::{PgStore, SqliteStore};

/// Both stores' traits in one object.
pub trait Store: JobStore + MachineStore {}
impl<T: JobStore + MachineStore> Store for T {}

/// Runs `check` on a fresh SQLite store and, where PostgreSQL is there, on a fresh
/// PostgreSQL database; `check` gets the store and its name for messages.
pub fn each_store(test: &str, check: impl Fn(Arc<dyn Store>, &str)) {
    let dir = std::env::temp_dir().join(format!(
        "rotordiag-conformance-{}-{test}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let sqlite: Arc<dyn Store> = Arc::new(SqliteStore::open(&dir.join("jobs.db")).unwrap());
    check(sqlite, "sqlite");
    std::fs::remove_dir_all(&dir).ok();
    if let Some(url) = crate::pg::database(&format!("conformance_{test}")) {
        let postgres: Arc<dyn Store> = Arc::new(PgStore::open(&url).unwrap());
        check(postgres, "postgres");
    }
}

fn queued(id: &str) -> JobRecord {
    JobRecord::queued(
        id.into(),
        "simulation",
        serde_json::json!({"kind": "simulation", "n": id}),
        1.0,
    )
}

const LEASE: f64 = 30.0;

/// `work(k)` for every k below `n`, each on a thread of its own, all released at once; the
/// answers in k's order.
fn at_once<T: Send>(n: usize, work: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let start = std::sync::Barrier::new(n);
    std::thread::scope(|scope| {
        let threads: Vec<_> = (0..n)
            .map(|k| {
                let (start, work) = (&start, &work);
                scope.spawn(move || {
                    start.wait();
                    work(k)
                })
            })
            .collect();
        threads.into_iter().map(|t| t.join().unwrap()).collect()
    })
}

#[test]
fn claims_take_the_oldest_job_once_and_count_the_attempt() {
    each_store("claims_oldest", |store, name| {
        for id in ["a", "b", "c"] {
            store.save(&queued(id)).unwrap();
        }
        let first = store.claim("r1", LEASE, 3).unwrap().unwrap();
        assert_eq!(
            (first.id.as_str(), first.state, first.attempts),
            ("a", JobState::Running, 1),
            "{name}"
        );
        assert_eq!(first.replica.as_deref(), Some("r1"), "{name}");
        assert_eq!(
            store.claim("r2", LEASE, 3).unwrap().unwrap().id,
            "b",
            "{name}"
        );
        assert_eq!(
            store.claim("r1", LEASE, 3).unwrap().unwrap().id,
            "c",
            "{name}"
        );
        assert!(store.claim("r2", LEASE, 3).unwrap().is_none(), "{name}");
        let stored = store.get("a").unwrap().unwrap();
        assert_eq!(
            (stored.state, stored.attempts),
            (JobState::Running, 1),
            "{name}"
        );
        assert_eq!(stored.replica.as_deref(), Some("r1"), "{name}");
    });
}

#[test]
fn concurrent_claims_never_take_a_job_twice() {
    each_store("concurrent_claims", |store, name| {
        for k in 0..60 {
            store.save(&queued(&format!("job-{k:02}"))).unwrap();
        }
        let claimers: Vec<_> = (0..4)
            .map(|r| {
                let store = store.clone();
                std::thread::spawn(move || {
                    let mut mine = Vec::new();
                    while let Some(job) = store.claim(&format!("r{r}"), LEASE, 3).unwrap() {
                        mine.push(job.id);
                    }
                    mine
                })
            })
            .collect();
        let claimed: Vec<String> = claimers
            .into_iter()
            .flat_map(|c| c.join().unwrap())
            .collect();
        let distinct: HashSet<&String> = claimed.iter().collect();
        assert_eq!(claimed.len(), 60, "{name}: every job claimed");
        assert_eq!(distinct.len(), 60, "{name}: none twice");
    });
}

#[test]
fn a_lapsed_lease_passes_the_job_on_and_fences_the_old_holder() {
    each_store("lapsed_lease", |store, name| {
        store.save(&queued("j")).unwrap();
        store.claim("old", 0.3, 3).unwrap().unwrap();
        assert_eq!(
            store.renew("j", "other", 0.3, 0.1).unwrap(),
            Lease::Lost,
            "{name}"
        );
        assert_eq!(
            store.renew("j", "old", 0.3, 0.25).unwrap(),
            Lease::Held {
                cancel_requested: false
            },
            "{name}"
        );
        assert_eq!(store.get("j").unwrap().unwrap().progress, 0.25, "{name}");
        assert!(
            store.claim("new", LEASE, 3).unwrap().is_none(),
            "{name}: held"
        );
        std::thread::sleep(Duration::from_millis(500));
        let again = store
            .claim("new", LEASE, 3)
            .unwrap()
            .expect("claimable once lapsed");
        assert_eq!(
            (again.attempts, again.replica.as_deref()),
            (2, Some("new")),
            "{name}"
        );
        assert_eq!(
            store.renew("j", "old", LEASE, 0.5).unwrap(),
            Lease::Lost,
            "{name}"
        );
        let mut ended = again.clone();
        ended.state = JobState::Succeeded;
        ended.finished_at = Some(9.0);
        ended.result = Some(serde_json::json!({"by": "old"}));
        assert!(!store.finish(&ended, "old", &[]).unwrap(), "{name}: fenced");
        ended.result = Some(serde_json::json!({"by": "new"}));
        assert!(
            store.finish(&ended, "new", &[vec![1.0, -2.5]]).unwrap(),
            "{name}"
        );
        assert!(
            !store.finish(&ended, "new", &[]).unwrap(),
            "{name}: ends once"
        );
        let stored = store.get("j").unwrap().unwrap();
        assert_eq!(stored.state, JobState::Succeeded, "{name}");
        assert_eq!(
            stored.result,
            Some(serde_json::json!({"by": "new"})),
            "{name}"
        );
        assert_eq!(
            store.waveform("j", 0).unwrap(),
            Some(vec![1.0, -2.5]),
            "{name}"
        );
        assert!(
            store.claim("x", LEASE, 3).unwrap().is_none(),
            "{name}: ended"
        );
    });
}

#[test]
fn a_job_out_of_attempts_fails_when_it_would_be_claimed_again() {
    each_store("attempts", |store, name| {
        store.save(&queued("j")).unwrap();
        store.save(&queued("k")).unwrap();
        for attempt in 1..=2 {
            let job = store.claim("r", 0.2, 2).unwrap().unwrap();
            assert_eq!((job.id.as_str(), job.attempts), ("j", attempt), "{name}");
            assert!(store.release("j", "r", Attempt::Spent).unwrap(), "{name}");
        }
        // j has had its 2 starts: the claim fails it and takes k.
        let next = store.claim("r", 0.2, 2).unwrap().unwrap();
        assert_eq!(next.id, "k", "{name}");
        let failed = store.get("j").unwrap().unwrap();
        assert_eq!(failed.state, JobState::Failed, "{name}");
        assert_eq!(
            failed.error.unwrap().code,
            FailureCode::Interrupted,
            "{name}"
        );
        assert!(
            !store.release("k", "someone-else", Attempt::Spent).unwrap(),
            "{name}: fenced"
        );
    });
}

#[test]
fn a_claim_released_unstarted_gives_its_attempt_back() {
    each_store("unused", |store, name| {
        store.save(&queued("j")).unwrap();
        assert_eq!(store.claim("r", LEASE, 3).unwrap().unwrap().attempts, 1);
        assert!(store.release("j", "r", Attempt::Unused).unwrap(), "{name}");
        let back = store.get("j").unwrap().unwrap();
        let as_queued = (back.state, back.attempts, back.started_at);
        assert_eq!(as_queued, (JobState::Queued, 0, None), "{name}");
        // Run once and stopped, then claimed and released unstarted: one attempt, and a start.
        store.claim("r", LEASE, 3).unwrap().unwrap();
        assert!(store.release("j", "r", Attempt::Spent).unwrap(), "{name}");
        assert_eq!(store.claim("r", LEASE, 3).unwrap().unwrap().attempts, 2);
        assert!(store.release("j", "r", Attempt::Unused).unwrap(), "{name}");
        let back = store.get("j").unwrap().unwrap();
        assert_eq!((back.state, back.attempts), (JobState::Queued, 1), "{name}");
        assert!(back.started_at.is_some(), "{name}");
    });
}

#[test]
fn cancel_ends_a_queued_job_and_asks_a_running_one_to_stop() {
    each_store("cancel", |store, name| {
        assert_eq!(
            store.request_cancel("none", 5.0).unwrap(),
            CancelOutcome::NotFound,
            "{name}"
        );
        store.save(&queued("q")).unwrap();
        store.save(&queued("r")).unwrap();
        store.claim("rep", LEASE, 3).unwrap().unwrap();
        assert_eq!(
            store.request_cancel("r", 5.0).unwrap(),
            CancelOutcome::Cancelled,
            "{name}"
        );
        let cancelled = store.get("r").unwrap().unwrap();
        assert_eq!(
            (cancelled.state, cancelled.finished_at),
            (JobState::Cancelled, Some(5.0))
        );
        assert_eq!(
            store.request_cancel("q", 6.0).unwrap(),
            CancelOutcome::Requested,
            "{name}"
        );
        assert_eq!(
            store.renew("q", "rep", LEASE, 0.5).unwrap(),
            Lease::Held {
                cancel_requested: true
            },
            "{name}"
        );
        assert_eq!(
            store.request_cancel("r", 7.0).unwrap(),
            CancelOutcome::AlreadyEnded(JobState::Cancelled),
            "{name}"
        );
        // A job whose replica died with a cancel pending ends cancelled, not run again.
        store.save(&queued("d")).unwrap();
        store.claim("dies", 0.2, 3).unwrap().unwrap();
        store.request_cancel("d", 8.0).unwrap();
        std::thread::sleep(Duration::from_millis(400));
        assert!(store.claim("rep", LEASE, 3).unwrap().is_none(), "{name}");
        assert_eq!(
            store.get("d").unwrap().unwrap().state,
            JobState::Cancelled,
            "{name}"
        );
    });
}

#[test]
fn deleting_a_job_takes_its_waveforms_and_its_lease() {
    each_store("delete", |store, name| {
        store.save(&queued("j")).unwrap();
        let mut job = store.claim("r", LEASE, 3).unwrap().unwrap();
        assert!(store.delete("j").unwrap(), "{name}");
        assert_eq!(
            store.renew("j", "r", LEASE, 0.5).unwrap(),
            Lease::Lost,
            "{name}"
        );
        job.state = JobState::Succeeded;
        assert!(!store.finish(&job, "r", &[vec![1.0]]).unwrap(), "{name}");
        assert!(store.get("j").unwrap().is_none(), "{name}");
        assert!(store.waveform("j", 0).unwrap().is_none(), "{name}");
        assert!(!store.delete("j").unwrap(), "{name}");
    });
}

#[test]
fn lists_counts_and_pruning_agree() {
    each_store("lists", |store, name| {
        for (k, id) in ["a", "b", "c", "d"].into_iter().enumerate() {
            let mut job = queued(id);
            if k < 3 {
                job.state = JobState::Succeeded;
                job.finished_at = Some(10.0 + k as f64);
            }
            store.save(&job).unwrap();
        }
        let (page, total) = store.list(1, 2).unwrap();
        let ids: Vec<&str> = page.iter().map(|j| j.id.as_str()).collect();
        assert_eq!((ids, total), (vec!["c", "b"], 4), "{name}");
        assert_eq!(store.list(u64::MAX, u64::MAX).unwrap().0.len(), 0, "{name}");
        let counts = store.count_by_state().unwrap();
        assert!(
            counts.contains(&(JobState::Succeeded, 3)),
            "{name}: {counts:?}"
        );
        assert!(
            counts.contains(&(JobState::Queued, 1)),
            "{name}: {counts:?}"
        );
        // Ended before 10.5, or beyond the newest 1 ended: a and b go, c and d stay.
        assert_eq!(store.prune(10.5, 1).unwrap(), 2, "{name}");
        let (left, _) = store.list(0, 10).unwrap();
        let ids: Vec<&str> = left.iter().map(|j| j.id.as_str()).collect();
        assert_eq!(ids, ["d", "c"], "{name}");
        store.ping().unwrap();
    });
}

/// What another replica does reaches a listener; SQLite, one replica's store, says nothing.
#[test]
fn postgres_tells_listeners_what_other_replicas_do() {
    let Some(url) = crate::pg::database("conformance_listen") else {
        return;
    };
    let listener = PgStore::open(&url).unwrap();
    let (sender, events) = std::sync::mpsc::channel();
    let sender = std::sync::Mutex::new(sender);
    listener
        .listen(Arc::new(move |event| {
            let _ = sender.lock().unwrap().send(event);
        }))
        .unwrap();
    let other = PgStore::open(&url).unwrap();
    other.save(&queued("j")).unwrap();
    let next = |what: &str| {
        events
            .recv_timeout(Duration::from_secs(10))
            .unwrap_or_else(|_| panic!("no event for {what}"))
    };
    assert_eq!(next("queued"), JobEvent::Queued);
    let mut job = other.claim("r", LEASE, 3).unwrap().unwrap();
    other.request_cancel("j", 1.0).unwrap();
    assert_eq!(next("cancel"), JobEvent::Cancel("j".into()));
    job.state = JobState::Cancelled;
    other.finish(&job, "r", &[]).unwrap();
    assert_eq!(next("ended"), JobEvent::Ended("j".into()));
}

/// PostgreSQL's migrations reach this build's version, once, with lz4 on the results.
#[test]
fn postgres_migrations_reach_this_version_with_lz4_results() {
    let Some(url) = crate::pg::database("conformance_migrations") else {
        return;
    };
    drop(PgStore::open(&url).unwrap());
    drop(PgStore::open(&url).unwrap());
    let mut client = postgres::Client::connect(&url, postgres::NoTls).unwrap();
    let version: i32 = client
        .query_one("SELECT version FROM rotordiag_schema", &[])
        .unwrap()
        .get(0);
    assert_eq!(version, rotordiag::store::PG_SCHEMA_VERSION);
    let rows: i64 = client
        .query_one("SELECT COUNT(*) FROM rotordiag_schema", &[])
        .unwrap()
        .get(0);
    assert_eq!(rows, 1);
    let compression: i8 = client
        .query_one(
            "SELECT attcompression FROM pg_attribute
             WHERE attrelid = 'jobs'::regclass AND attname = 'result'",
            &[],
        )
        .unwrap()
        .get(0);
    assert_eq!(compression as u8, b'l', "results compressed with lz4");
}

/// A machine of the preset with one sensor, named `name`, at version 1.
pub fn machine(id: &str, name: &str) -> Machine {
    let spec: MachineSpec = serde_json::from_value(serde_json::json!({
        "name": name, "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y"}]
    }))
    .unwrap();
    Machine {
        id: id.into(),
        spec,
        created_at: 0.0,
        updated_at: 0.0,
        version: 1,
    }
}

/// A report of two tones, shared by the measurements of these tests (once per process: a
/// diagnosis is milliseconds, not nothing).
pub fn report() -> DiagnosisReport {
    static REPORT: std::sync::OnceLock<DiagnosisReport> = std::sync::OnceLock::new();
    REPORT
        .get_or_init(|| {
            let tones: Vec<f64> = (0..2000)
                .map(|k| {
                    let t = k as f64 / 1000.0;
                    (std::f64::consts::TAU * 33.3 * t).sin()
                        + 0.5 * (std::f64::consts::TAU * 52.7 * t).sin()
                })
                .collect();
            diagnose(&tones, 1000.0, None, &DiagnosisOptions::default()).unwrap()
        })
        .clone()
}

/// A measurement `id` of `machine`'s sensor 7y, with a few samples.
pub fn measurement(machine: &str, id: &str) -> StoredMeasurement {
    StoredMeasurement {
        id: id.into(),
        machine_id: machine.into(),
        sensor: "7y".into(),
        taken_at: 1.0,
        created_at: 1.0,
        sample_rate_hz: 1000.0,
        n1_rpm: None,
        n2_rpm: None,
        sample_count: 4,
        samples: Some(vec![0.0, 1.0, 0.0, -1.0]),
        report: report(),
        reference: None,
        references_used: Vec::new(),
    }
}

/// An update names the version it read: written once, then stale; a missing machine says
/// so; a delete that names a version deletes only that one.
#[test]
fn machine_writes_check_the_version_they_read() {
    each_store("machine_versions", |store, name| {
        assert!(store.create_machine(&machine("m", "rig"), 10).unwrap());
        let mut read = store.machine("m").unwrap().unwrap();
        assert_eq!(read.version, 1, "{name}");
        read.spec.tags.insert("site".into(), "B".into());
        assert_eq!(
            store.update_machine(&read).unwrap(),
            Written::Done,
            "{name}"
        );
        read.spec.tags.insert("site".into(), "C".into());
        assert_eq!(
            store.update_machine(&read).unwrap(),
            Written::Stale,
            "{name}: a second write from the same read"
        );
        let now = store.machine("m").unwrap().unwrap();
        assert_eq!(
            (now.version, now.spec.tags["site"].as_str()),
            (2, "B"),
            "{name}"
        );
        let mut other = machine("nope", "other");
        other.version = 2;
        assert_eq!(
            store.update_machine(&other).unwrap(),
            Written::Missing,
            "{name}"
        );
        assert_eq!(
            store.delete_machine("m", Some(1)).unwrap(),
            Written::Stale,
            "{name}"
        );
        assert!(store.machine("m").unwrap().is_some(), "{name}");
        assert_eq!(
            store.delete_machine("m", Some(2)).unwrap(),
            Written::Done,
            "{name}"
        );
        assert_eq!(
            store.delete_machine("m", None).unwrap(),
            Written::Missing,
            "{name}"
        );
    });
}

/// Threads changing one tag each of one machine, read-modify-write with the version check
/// and a retry on a stale write: no change is lost, and the version counts every one.
#[test]
fn concurrent_read_modify_writes_lose_nothing() {
    const WRITERS: usize = 6;
    const WRITES: usize = 40;
    each_store("machine_lost_updates", |store, name| {
        assert!(store.create_machine(&machine("m", "rig"), 10).unwrap());
        let start = std::sync::Barrier::new(WRITERS);
        let retries = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for writer in 0..WRITERS {
                let (store, start, retries) = (&store, &start, &retries);
                scope.spawn(move || {
                    start.wait();
                    for k in 1..=WRITES {
                        loop {
                            let mut read = store.machine("m").unwrap().unwrap();
                            read.spec.tags.insert(format!("w{writer}"), k.to_string());
                            match store.update_machine(&read).unwrap() {
                                Written::Done => break,
                                Written::Stale => {
                                    retries.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                                }
                                Written::Missing => panic!("the machine went"),
                            }
                        }
                    }
                });
            }
        });
        let last = store.machine("m").unwrap().unwrap();
        for writer in 0..WRITERS {
            assert_eq!(
                last.spec.tags[&format!("w{writer}")],
                WRITES.to_string(),
                "{name}: writer {writer}'s last change"
            );
        }
        assert_eq!(last.version, 1 + (WRITERS * WRITES) as u64, "{name}");
        println!(
            "{name}: {} writes, {} retried after a stale read",
            WRITERS * WRITES,
            retries.into_inner()
        );
    });
}

/// 100 rounds of a machine deleted while threads add measurements to it: each add is stored
/// (and then deleted with its machine) or refused, never left behind; a machine that never
/// was takes none.
#[test]
fn measurements_are_stored_only_while_their_machine_exists() {
    const ROUNDS: usize = 100;
    const ADDERS: usize = 3;
    each_store("measurement_orphans", |store, name| {
        assert!(
            store
                .add_measurement(&measurement("none", "x"), u64::MAX)
                .unwrap()
                == Added::MachineGone,
            "{name}: no machine, no measurement"
        );
        assert!(store.measurement("none", "x").unwrap().is_none(), "{name}");
        let (mut stored, mut refused) = (0, 0);
        for round in 0..ROUNDS {
            let id = format!("m{round}");
            assert!(store.create_machine(&machine(&id, &id), 1000).unwrap());
            let start = std::sync::Barrier::new(ADDERS + 1);
            let added: Vec<(String, bool)> = std::thread::scope(|scope| {
                let adders: Vec<_> = (0..ADDERS)
                    .map(|k| {
                        let (store, start, id) = (&store, &start, &id);
                        scope.spawn(move || {
                            let mid = format!("{id}-{k}");
                            start.wait();
                            let ok = store
                                .add_measurement(&measurement(id, &mid), u64::MAX)
                                .unwrap()
                                == Added::Stored;
                            (mid, ok)
                        })
                    })
                    .collect();
                start.wait();
                assert_eq!(
                    store.delete_machine(&id, None).unwrap(),
                    Written::Done,
                    "{name}"
                );
                adders.into_iter().map(|a| a.join().unwrap()).collect()
            });
            for (mid, ok) in added {
                if ok {
                    stored += 1;
                } else {
                    refused += 1;
                }
                assert!(
                    store.measurement(&id, &mid).unwrap().is_none(),
                    "{name}: round {round}: {mid} ({}) outlived its machine",
                    if ok { "stored" } else { "refused" }
                );
            }
        }
        assert!(
            store.latest_everywhere().unwrap().is_empty(),
            "{name}: measurements without a machine"
        );
        println!("{name}: {stored} stored before their machine was deleted, {refused} refused");
    });
}

/// Deleting a machine deletes its measurements; another machine's stay.
#[test]
fn a_deleted_machine_takes_its_measurements() {
    each_store("measurement_cascade", |store, name| {
        for id in ["a", "b"] {
            assert!(store.create_machine(&machine(id, id), 10).unwrap());
            for k in 0..3 {
                let mid = format!("{id}{k}");
                assert!(
                    store
                        .add_measurement(&measurement(id, &mid), u64::MAX)
                        .unwrap()
                        == Added::Stored
                );
            }
        }
        assert_eq!(
            store.delete_machine("a", None).unwrap(),
            Written::Done,
            "{name}"
        );
        for k in 0..3 {
            assert!(store.measurement("a", &format!("a{k}")).unwrap().is_none());
            assert!(store.measurement("b", &format!("b{k}")).unwrap().is_some());
        }
        let mut gone = measurement("a", "a0");
        gone.references_used = vec!["b0".into()];
        assert!(!store.update_report(&gone).unwrap(), "{name}");
        assert!(!store.set_reference("a", "a0", None).unwrap(), "{name}");
        assert!(
            store
                .latest_everywhere()
                .unwrap()
                .iter()
                .all(|m| m.machine_id == "b"),
            "{name}"
        );
    });
}

/// 30 threads creating machines at once against a limit of 10 store exactly 10, five rounds
/// over.
#[test]
fn the_machine_limit_holds_under_concurrent_creates() {
    const CREATORS: usize = 30;
    const LIMIT: u64 = 10;
    each_store("machine_limit", |store, name| {
        for round in 0..5 {
            let created = at_once(CREATORS, |k| {
                let id = format!("r{round}-{k}");
                store.create_machine(&machine(&id, &id), LIMIT).unwrap()
            })
            .into_iter()
            .filter(|&created| created)
            .count();
            let stored = store.machines().unwrap();
            assert_eq!(
                (created, stored.len()),
                (LIMIT as usize, LIMIT as usize),
                "{name}: round {round}"
            );
            for machine in stored {
                store.delete_machine(&machine.id, None).unwrap();
            }
        }
    });
}

/// 30 threads queueing jobs at once against a capacity of 10 queue exactly 10, five rounds
/// over; a job whose id is taken is left as it was.
#[test]
fn the_queue_capacity_holds_under_concurrent_submissions() {
    const SUBMITTERS: usize = 30;
    const CAPACITY: u64 = 10;
    each_store("queue_capacity", |store, name| {
        for round in 0..5 {
            let outcomes = at_once(SUBMITTERS, |k| {
                let job = queued(&format!("r{round}-{k}"));
                store.enqueue(&job, CAPACITY).unwrap()
            });
            let accepted = outcomes.iter().filter(|&&o| o == Enqueued::Queued).count();
            let full = outcomes.iter().filter(|&&o| o == Enqueued::Full).count();
            let (jobs, total) = store.list(0, 100).unwrap();
            assert_eq!(
                (accepted, full, total),
                (CAPACITY as usize, SUBMITTERS - CAPACITY as usize, CAPACITY),
                "{name}: round {round}"
            );
            let first = &jobs[0];
            assert_eq!(
                store.enqueue(&queued(&first.id), CAPACITY + 1).unwrap(),
                Enqueued::Exists,
                "{name}: a taken id"
            );
            for job in jobs {
                store.delete(&job.id).unwrap();
            }
        }
    });
}

/// 20 threads adding measurements to one machine at once against a limit of 5 store exactly
/// 5, three rounds over (a fresh machine each).
#[test]
fn the_measurement_limit_holds_under_concurrent_adds() {
    const ADDERS: usize = 20;
    const LIMIT: u64 = 5;
    each_store("measurement_limit", |store, name| {
        for round in 0..3 {
            let id = format!("limited{round}");
            assert!(store.create_machine(&machine(&id, &id), 1000).unwrap());
            let outcomes = at_once(ADDERS, |k| {
                let m = measurement(&id, &format!("{id}-{k}"));
                store.add_measurement(&m, LIMIT).unwrap()
            });
            let stored = outcomes.iter().filter(|&&o| o == Added::Stored).count();
            let full = outcomes.iter().filter(|&&o| o == Added::Full).count();
            assert_eq!(
                (stored, full),
                (LIMIT as usize, ADDERS - LIMIT as usize),
                "{name}: round {round}"
            );
        }
    });
}

/// A sensor's latest run-up is the newest measurement whose report has `runup`, whatever came
/// after it; none before the first.
#[test]
fn the_latest_run_up_is_found_among_a_sensors_measurements() {
    use rotordiag::diagnosis::runup::RunupReport;
    each_store("latest_runup", |store, name| {
        assert!(store.create_machine(&machine("m", "rig"), 10).unwrap());
        assert!(
            store
                .add_measurement(&measurement("m", "plain"), u64::MAX)
                .unwrap()
                == Added::Stored
        );
        assert!(store.latest_runup("m", "7y").unwrap().is_none(), "{name}");
        for (k, band) in [Some([2100.0, 2450.0]), None].into_iter().enumerate() {
            let mut runup = measurement("m", &format!("runup{k}"));
            runup.taken_at = 2.0 + k as f64;
            runup.report.runup = Some(RunupReport {
                windows: Vec::new(),
                rub_speed_range_rpm: band,
            });
            assert!(store.add_measurement(&runup, u64::MAX).unwrap() == Added::Stored);
        }
        let mut later = measurement("m", "later");
        later.taken_at = 10.0;
        assert!(store.add_measurement(&later, u64::MAX).unwrap() == Added::Stored);
        let found = store.latest_runup("m", "7y").unwrap().expect("a run-up");
        assert_eq!(found.id, "runup1", "{name}");
        assert!(found.samples.is_none(), "{name}");
        assert_eq!(
            found.report.runup.unwrap().rub_speed_range_rpm,
            None,
            "{name}"
        );
        assert!(store.latest_runup("m", "5y").unwrap().is_none(), "{name}");
    });
}
