use rotordiag::jobs::{JobRecord, JobState, JobStore};
use rotordiag::machines::Added;
use rotordiag::store::SqliteStore;

fn job(id: &str, state: JobState) -> JobRecord {
    let request = serde_json::json!({"speeds_rpm": {"lp": 2000}});
    JobRecord {
        state,
        ..JobRecord::queued(id.into(), "simulation", request, 1.0)
    }
}

#[test]
fn jobs_survive_reopening_and_list_newest_first() {
    let dir = std::env::temp_dir().join(format!("rotordiag-store-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("jobs.db");
    {
        let store = SqliteStore::open(&path).unwrap();
        store.save(&job("a", JobState::Queued)).unwrap();
        store.save(&job("b", JobState::Running)).unwrap();
        let mut done = job("c", JobState::Succeeded);
        done.result = Some(serde_json::json!({"ok": true}));
        store.save(&done).unwrap();
    }
    let store = SqliteStore::open(&path).unwrap();
    let (jobs, total) = store.list(0, 10).unwrap();
    assert_eq!(total, 3);
    assert_eq!(
        jobs.iter().map(|j| j.id.as_str()).collect::<Vec<_>>(),
        ["c", "b", "a"]
    );
    assert_eq!(
        store.get("a").unwrap().unwrap().request["speeds_rpm"]["lp"],
        2000
    );
    let c = store.get("c").unwrap().unwrap();
    assert_eq!(c.result, Some(serde_json::json!({"ok": true})));
    assert!(store.get("nope").unwrap().is_none());
    let counts = store.count_by_state().unwrap();
    assert!(counts.contains(&(JobState::Running, 1)) && counts.contains(&(JobState::Failed, 0)));
    drop(store);
    std::fs::remove_dir_all(dir).ok();
}

fn ended(id: &str, finished_at: f64, result_bytes: usize) -> JobRecord {
    JobRecord {
        finished_at: Some(finished_at),
        result: Some(serde_json::json!({"samples": "x".repeat(result_bytes)})),
        ..job(id, JobState::Succeeded)
    }
}

/// The database's size in bytes, read through a connection of its own.
fn size(path: &std::path::Path) -> i64 {
    rusqlite::Connection::open(path)
        .unwrap()
        .query_row(
            "SELECT page_count * page_size FROM pragma_page_count(), pragma_page_size()",
            [],
            |r| r.get(0),
        )
        .unwrap()
}

#[test]
fn a_damaged_database_is_refused_at_the_start() {
    let dir = std::env::temp_dir().join(format!("rotordiag-damaged-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("jobs.db");
    {
        let store = SqliteStore::open(&path).unwrap();
        for k in 0..50 {
            store.save(&ended(&format!("job{k}"), 1.0, 2000)).unwrap();
        }
        rusqlite::Connection::open(&path)
            .unwrap()
            .execute_batch("PRAGMA wal_checkpoint(TRUNCATE)")
            .unwrap();
    }
    // 4 KB of garbage over the second page and on: the header still reads as SQLite.
    let mut bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 3 * 4096, "{} bytes", bytes.len());
    for (k, byte) in bytes[4096..8192].iter_mut().enumerate() {
        *byte = (k * 7 + 13) as u8;
    }
    std::fs::write(&path, bytes).unwrap();
    let error = SqliteStore::open(&path).err().expect("the damage is found");
    assert!(
        error.to_string().contains("quick_check") || error.to_string().contains("malformed"),
        "{error}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn deleted_and_expired_jobs_leave_and_the_file_stays_bounded() {
    let dir = std::env::temp_dir().join(format!("rotordiag-prune-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("jobs.db");
    let store = SqliteStore::open(&path).unwrap();
    store.save(&job("waiting", JobState::Queued)).unwrap();
    assert!(store.delete("waiting").unwrap());
    assert!(!store.delete("waiting").unwrap());
    assert!(store.get("waiting").unwrap().is_none());

    // By age: a job that ended at t = 10 goes when the cut-off passes it; a queued job
    // stays whatever its age.
    store.save(&ended("old", 10.0, 10)).unwrap();
    store.save(&ended("new", 30.0, 10)).unwrap();
    store.save(&job("queued", JobState::Queued)).unwrap();
    assert_eq!(store.prune(20.0, 100).unwrap(), 1);
    assert!(store.get("old").unwrap().is_none() && store.get("new").unwrap().is_some());
    assert!(store.get("queued").unwrap().is_some());

    // By count, with 100 kB results: 200 jobs through a store that keeps 10 leave it no
    // larger than twice its size after the first 20.
    let mut after_twenty = 0;
    for k in 0..200 {
        store
            .save(&ended(&format!("job{k}"), 100.0 + k as f64, 100_000))
            .unwrap();
        store.prune(0.0, 10).unwrap();
        if k == 19 {
            after_twenty = size(&path);
        }
    }
    let (_, total) = store.list(0, 1).unwrap();
    assert_eq!(total, 11, "10 ended jobs and the queued one");
    assert!(store.get("job199").unwrap().is_some() && store.get("job189").unwrap().is_none());
    assert!(
        size(&path) <= 2 * after_twenty,
        "{} > 2 × {after_twenty}",
        size(&path)
    );
    drop(store);
    std::fs::remove_dir_all(dir).ok();
}

/// The schema before versions were counted (user_version 0): jobs and waveforms only.
const SCHEMA_BEFORE_MACHINES: &str = "
CREATE TABLE jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    request TEXT NOT NULL,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    attempts INTEGER NOT NULL,
    result TEXT,
    error TEXT
);
CREATE INDEX jobs_state ON jobs (state);
CREATE TABLE waveforms (
    job_id TEXT NOT NULL,
    channel INTEGER NOT NULL,
    samples BLOB NOT NULL,
    PRIMARY KEY (job_id, channel)
);
INSERT INTO jobs (id, kind, state, request, created_at, attempts, result)
    VALUES ('old', 'simulation', 'succeeded', '{\"speeds_rpm\": {\"lp\": 2000}}', 1.0, 1, '{\"ok\": true}');
";

fn version(path: &std::path::Path) -> i64 {
    rusqlite::Connection::open(path)
        .unwrap()
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap()
}

#[test]
fn migrations_run_from_an_empty_database_and_from_the_schema_before_machines() {
    use rotordiag::machines::MachineStore;
    use rotordiag::store::SCHEMA_VERSION;
    let dir = std::env::temp_dir().join(format!("rotordiag-migrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let empty = dir.join("empty.db");
    let store = SqliteStore::open(&empty).unwrap();
    assert!(store.machines().unwrap().is_empty());
    drop(store);
    assert_eq!(version(&empty), SCHEMA_VERSION);

    let before = dir.join("before.db");
    rusqlite::Connection::open(&before)
        .unwrap()
        .execute_batch(SCHEMA_BEFORE_MACHINES)
        .unwrap();
    let store = SqliteStore::open(&before).unwrap();
    let old = store
        .get("old")
        .unwrap()
        .expect("the job survives the upgrade");
    assert_eq!(old.state, JobState::Succeeded);
    assert_eq!(old.result, Some(serde_json::json!({"ok": true})));
    assert!(
        store.machines().unwrap().is_empty(),
        "the machine tables exist"
    );
    drop(store);
    assert_eq!(version(&before), SCHEMA_VERSION);
    // Opening again changes nothing.
    let store = SqliteStore::open(&before).unwrap();
    assert_eq!(store.list(0, 10).unwrap().1, 1);
    drop(store);

    // A database from a newer build is refused, not touched.
    rusqlite::Connection::open(&before)
        .unwrap()
        .pragma_update(None, "user_version", SCHEMA_VERSION + 1)
        .unwrap();
    let error = SqliteStore::open(&before).err().expect("refused");
    assert!(
        error.to_string().contains("newer than this build"),
        "{error}"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// The latest measurement of each machine's each sensor, in one query, ties broken by the
/// order of storing; a deleted machine's measurements go with it. Both stores.
#[test]
fn the_latest_measurement_of_every_sensor_is_found_in_one_query() {
    use rotordiag::diagnosis::{DiagnosisOptions, diagnose};
    use rotordiag::machines::{Machine, MachineSpec, StoredMeasurement};
    super::conformance::each_store("latest", |store, name| {
        let spec: MachineSpec = serde_json::from_value(serde_json::json!({
        "name": "rig", "preset": "dual-rotor-rig",
        "sensors": [{"name": "7y", "node": 7, "direction": "y"}, {"name": "5y", "node": 5, "direction": "y"}]
    }))
    .unwrap();
        let machine = Machine {
            id: "m".into(),
            spec,
            created_at: 0.0,
            updated_at: 0.0,
            version: 1,
        };
        assert!(store.create_machine(&machine, 10).unwrap());
        let tones: Vec<f64> = (0..2000)
            .map(|k| {
                let t = k as f64 / 1000.0;
                (std::f64::consts::TAU * 33.3 * t).sin()
                    + 0.5 * (std::f64::consts::TAU * 52.7 * t).sin()
            })
            .collect();
        let report = diagnose(&tones, 1000.0, None, &DiagnosisOptions::default()).unwrap();
        let measurement = |id: &str, sensor: &str, taken_at: f64| StoredMeasurement {
            id: id.into(),
            machine_id: "m".into(),
            sensor: sensor.into(),
            taken_at,
            created_at: taken_at,
            sample_rate_hz: 1000.0,
            n1_rpm: None,
            n2_rpm: None,
            sample_count: 0,
            samples: None,
            report: report.clone(),
            reference: None,
            references_used: Vec::new(),
        };
        for (id, sensor, taken_at) in [
            ("a", "7y", 1.0),
            ("b", "7y", 3.0),
            ("c", "5y", 2.0),
            ("d", "7y", 3.0),
            ("e", "5y", 1.0),
        ] {
            assert!(
                store
                    .add_measurement(&measurement(id, sensor, taken_at), u64::MAX)
                    .unwrap()
                    == Added::Stored
            );
        }
        let mut latest: Vec<(String, String)> = store
            .latest_everywhere()
            .unwrap()
            .into_iter()
            .map(|m| (m.sensor, m.id))
            .collect();
        latest.sort();
        assert_eq!(
            latest,
            [("5y".into(), "c".into()), ("7y".into(), "d".into())],
            "{name}"
        );
        assert_eq!(
            store.delete_machine("m", None).unwrap(),
            rotordiag::machines::Written::Done
        );
        assert!(store.latest_everywhere().unwrap().is_empty(), "{name}");
    });
}

/// The queue's columns, schema version 3's migration.
const QUEUE_COLUMNS: &str = "
ALTER TABLE jobs ADD COLUMN replica TEXT;
ALTER TABLE jobs ADD COLUMN lease_until REAL;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN progress REAL NOT NULL DEFAULT 0;
";

/// A version 3 database, its machines without versions and its measurements without a
/// foreign key, one of them left without its machine: migrated, the machine is at version 1,
/// its measurement stays with its place in the order, the orphan goes, and the foreign key
/// holds from then on (a deleted machine takes its measurements).
#[test]
fn the_integrity_migration_versions_machines_and_keys_measurements() {
    use rotordiag::machines::{MachineStore, Written};
    use rotordiag::store::MACHINE_SCHEMA;
    let dir = std::env::temp_dir().join(format!("rotordiag-integrity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("v3.db");
    let report = serde_json::to_string(&super::conformance::report()).unwrap();
    {
        let database = rusqlite::Connection::open(&path).unwrap();
        database
            .execute_batch(&format!(
                "{SCHEMA_BEFORE_MACHINES}{MACHINE_SCHEMA}{QUEUE_COLUMNS} PRAGMA user_version = 3;"
            ))
            .unwrap();
        let spec = serde_json::to_string(&super::conformance::machine("m", "rig").spec).unwrap();
        database
            .execute(
                "INSERT INTO machines (id, name, spec, created_at, updated_at)
                 VALUES ('m', 'rig', ?1, 1.0, 1.0)",
                [&spec],
            )
            .unwrap();
        for (seq, id, machine) in [(7, "kept", "m"), (8, "orphan", "gone")] {
            database
                .execute(
                    "INSERT INTO measurements (seq, id, machine_id, sensor, taken_at, created_at,
                         sample_rate_hz, sample_count, report, reading, references_used)
                     VALUES (?1, ?2, ?3, '7y', 1.0, 1.0, 1000.0, 0, ?4, 'healthy', '[]')",
                    rusqlite::params![seq, id, machine, report],
                )
                .unwrap();
        }
    }
    let store = SqliteStore::open(&path).unwrap();
    assert_eq!(version(&path), rotordiag::store::SCHEMA_VERSION);
    assert_eq!(store.machine("m").unwrap().unwrap().version, 1);
    assert!(store.measurement("m", "kept").unwrap().is_some());
    assert!(store.measurement("gone", "orphan").unwrap().is_none());
    let database = rusqlite::Connection::open(&path).unwrap();
    let (seq, parent, on_delete): (i64, String, String) = database
        .query_row(
            "SELECT (SELECT seq FROM measurements WHERE id = 'kept'), \"table\", on_delete
             FROM pragma_foreign_key_list('measurements')",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .unwrap();
    assert_eq!(
        (seq, parent.as_str(), on_delete.as_str()),
        (7, "machines", "CASCADE")
    );
    // A new measurement comes after the kept one.
    let mut next = super::conformance::measurement("m", "next");
    next.taken_at = 1.0;
    assert!(store.add_measurement(&next, u64::MAX).unwrap() == Added::Stored);
    let order: Vec<String> = database
        .prepare("SELECT id FROM measurements ORDER BY seq")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(order, ["kept", "next"]);
    assert_eq!(store.delete_machine("m", None).unwrap(), Written::Done);
    let left: i64 = database
        .query_row("SELECT count(*) FROM measurements", [], |r| r.get(0))
        .unwrap();
    assert_eq!(left, 0, "the machine's measurements went with it");
    drop(store);
    std::fs::remove_dir_all(dir).ok();
}

/// A row that does not decode is `Corrupt`, naming the job or the machine, for the log.
#[test]
fn a_corrupt_row_names_its_job_or_machine() {
    use rotordiag::machines::MachineStore;
    use rotordiag::store::StoreError;
    let dir = std::env::temp_dir().join(format!("rotordiag-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("jobs.db");
    let store = SqliteStore::open(&path).unwrap();
    store.save(&job("garbled", JobState::Queued)).unwrap();
    let raw = rusqlite::Connection::open(&path).unwrap();
    raw.execute("UPDATE jobs SET request = '{' WHERE id = 'garbled'", [])
        .unwrap();
    raw.execute(
        "INSERT INTO machines (id, name, spec, created_at, updated_at) VALUES ('m-1', 'rig', '[', 0, 0)",
        [],
    )
    .unwrap();
    let error = store.get("garbled").expect_err("the job does not decode");
    assert!(matches!(error, StoreError::Corrupt(_)), "{error:?}");
    assert!(error.to_string().contains("job garbled"), "{error}");
    let error = store
        .machine("m-1")
        .expect_err("the machine does not decode");
    assert!(matches!(error, StoreError::Corrupt(_)), "{error:?}");
    assert!(error.to_string().contains("machine m-1"), "{error}");
    std::fs::remove_dir_all(dir).ok();
}

/// A zero-length file, or an SQLite database another program made, is refused unless a new
/// database is asked for; a file that is not SQLite is refused always; no file is created.
#[test]
fn an_empty_or_foreign_database_file_is_refused_unless_asked_to_create() {
    let dir = std::env::temp_dir().join(format!("rotordiag-foreign-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let empty = dir.join("empty.db");
    std::fs::write(&empty, b"").unwrap();
    let foreign = dir.join("foreign.db");
    rusqlite::Connection::open(&foreign)
        .unwrap()
        .execute_batch("CREATE TABLE photos (id INTEGER PRIMARY KEY, path TEXT)")
        .unwrap();
    let text = dir.join("notes.txt");
    std::fs::write(&text, "not a database at all, and longer than a header").unwrap();
    for (path, reason) in [
        (&empty, "is an empty file"),
        (&foreign, "without this service's tables"),
        (&text, "is not an SQLite database"),
    ] {
        let error = SqliteStore::open(path).err().expect("refused");
        assert!(error.to_string().contains(reason), "{error}");
    }
    assert_eq!(
        std::fs::metadata(&empty).unwrap().len(),
        0,
        "left as it was"
    );
    assert!(SqliteStore::open_or_create(&empty, true).is_ok());
    assert!(SqliteStore::open_or_create(&foreign, true).is_ok());
    assert!(SqliteStore::open_or_create(&text, true).is_err());
    // Made, the new database opens without the flag; a path with no file is created.
    assert!(SqliteStore::open(&empty).is_ok());
    assert!(SqliteStore::open(&dir.join("new.db")).is_ok());
    std::fs::remove_dir_all(dir).ok();
}
