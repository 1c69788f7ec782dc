//! The idempotency keys' conformance, on SQLite and (with `ROTORDIAG_TEST_STORE=postgres`, or
//! wherever the test cluster runs) on PostgreSQL: a key names one resource, a second claim
//! with the same fingerprint finds it, another fingerprint is a mismatch, racing claims agree;
//! a key's claim holds while its request runs (on any store object over the database, as
//! replicas are), is completed or given back, and goes stale after the request timeout; and
//! pruning drops old keys.

use std::sync::Arc;

use rotordiag::store::{KeyClaim, KeyStore, KeyedRequest, PgStore, SqliteStore};

/// Two store objects over one fresh database, as two replicas have: run `check` on an SQLite
/// file and, where PostgreSQL is there, on a fresh database.
fn each_store_twice(test: &str, check: impl Fn([Arc<dyn KeyStore>; 2], &str)) {
    let dir = std::env::temp_dir().join(format!("rotordiag-keys-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("jobs.db");
    let sqlite = || -> Arc<dyn KeyStore> { Arc::new(SqliteStore::open(&file).unwrap()) };
    check([sqlite(), sqlite()], "sqlite");
    std::fs::remove_dir_all(&dir).ok();
    if let Some(url) = crate::pg::database(&format!("keys_{test}")) {
        let postgres = || -> Arc<dyn KeyStore> { Arc::new(PgStore::open(&url).unwrap()) };
        check([postgres(), postgres()], "postgres");
    }
}

/// Runs `check` on one store of each kind.
fn each_store(test: &str, check: impl Fn(Arc<dyn KeyStore>, &str)) {
    each_store_twice(test, |[store, _], name| check(store, name));
}

/// A request with `key` and `fingerprint` to `POST /a`, as `holder`.
fn request<'a>(key: &'a str, fingerprint: &'a str, holder: &'a str) -> KeyedRequest<'a> {
    KeyedRequest {
        scope: "POST /a",
        key,
        fingerprint,
        holder,
    }
}

/// Claims that go stale after this many seconds, as a request timeout of 60 s makes them.
const TIMEOUT: f64 = 60.0;

/// Claims `request`'s key at `now`, stale after [`TIMEOUT`].
fn claim(store: &dyn KeyStore, request: &KeyedRequest<'_>, id: &str, now: f64) -> KeyClaim {
    store.claim_key(request, id, now, now - TIMEOUT).unwrap()
}

#[test]
fn a_key_names_one_resource_for_its_fingerprint() {
    each_store("one_resource", |store, name| {
        let first = claim(&*store, &request("k1", "f1", "h1"), "id-1", 10.0);
        assert_eq!(first, KeyClaim::Claimed("id-1".into()), "{name}");
        assert!(store.complete_key("POST /a", "k1", 10.5).unwrap(), "{name}");
        let again = claim(&*store, &request("k1", "f1", "h2"), "id-2", 11.0);
        assert_eq!(again, KeyClaim::Completed("id-1".into()), "{name}");
        let other = claim(&*store, &request("k1", "f2", "h3"), "id-3", 12.0);
        assert_eq!(other, KeyClaim::Mismatch, "{name}");
        // Keys are per scope.
        let elsewhere = KeyedRequest {
            scope: "POST /b",
            ..request("k1", "f2", "h4")
        };
        let elsewhere = claim(&*store, &elsewhere, "id-4", 12.0);
        assert_eq!(elsewhere, KeyClaim::Claimed("id-4".into()), "{name}");
    });
}

#[test]
fn a_claimed_key_is_under_way_on_every_store_over_the_database_until_its_request_settles() {
    each_store_twice("under_way", |[a, b], name| {
        let first = claim(&*a, &request("k", "f", "ha"), "id-a", 100.0);
        assert_eq!(first, KeyClaim::Claimed("id-a".into()), "{name}");
        // The other replica, while the first request runs: under way, whatever id it offers.
        let meanwhile = claim(&*b, &request("k", "f", "hb"), "id-b", 101.0);
        assert_eq!(meanwhile, KeyClaim::UnderWay, "{name}");
        // Another body is a mismatch even while the first runs.
        let other = claim(&*b, &request("k", "g", "hc"), "id-c", 101.0);
        assert_eq!(other, KeyClaim::Mismatch, "{name}");
        // Only the holder gives a claim back.
        assert!(!b.release_key("POST /a", "k", "hb").unwrap(), "{name}");
        assert_eq!(
            claim(&*b, &request("k", "f", "hb"), "id-b", 102.0),
            KeyClaim::UnderWay,
            "{name}"
        );
        // Completed: every later request gets the resource.
        assert!(a.complete_key("POST /a", "k", 103.0).unwrap(), "{name}");
        assert!(!a.complete_key("POST /a", "k", 104.0).unwrap(), "{name}");
        for store in [&a, &b] {
            let after = claim(&**store, &request("k", "f", "hd"), "id-d", 105.0);
            assert_eq!(after, KeyClaim::Completed("id-a".into()), "{name}");
        }
        // A completed key is not given back.
        assert!(!a.release_key("POST /a", "k", "ha").unwrap(), "{name}");
    });
}

#[test]
fn a_released_key_is_claimed_again_under_the_same_id() {
    each_store_twice("released", |[a, b], name| {
        claim(&*a, &request("k", "f", "ha"), "id-a", 100.0);
        assert!(a.release_key("POST /a", "k", "ha").unwrap(), "{name}");
        let retry = claim(&*b, &request("k", "f", "hb"), "id-b", 101.0);
        assert_eq!(retry, KeyClaim::Claimed("id-a".into()), "{name}");
        // Now the retry holds it; the first request's holder no longer does.
        assert!(!a.release_key("POST /a", "k", "ha").unwrap(), "{name}");
        let third = claim(&*a, &request("k", "f", "hc"), "id-c", 102.0);
        assert_eq!(third, KeyClaim::UnderWay, "{name}");
    });
}

#[test]
fn a_claim_older_than_the_request_timeout_is_taken_over_once() {
    each_store_twice("stale", |[a, b], name| {
        claim(&*a, &request("k", "f", "ha"), "id-a", 100.0);
        // Just inside the timeout: still the first request's.
        let inside = claim(&*b, &request("k", "f", "hb"), "id-b", 100.0 + TIMEOUT);
        assert_eq!(inside, KeyClaim::UnderWay, "{name}");
        // Past it: the claim is stale (its replica died, say), and the next request takes it
        // over, with the first request's id, so that it finds the resource if it was stored.
        let past = 100.0 + TIMEOUT + 1.0;
        let taken = claim(&*b, &request("k", "f", "hb"), "id-b", past);
        assert_eq!(taken, KeyClaim::Claimed("id-a".into()), "{name}");
        let again = claim(&*a, &request("k", "f", "hc"), "id-c", past + 1.0);
        assert_eq!(again, KeyClaim::UnderWay, "{name}: taken over twice");
        // The stale holder cannot give back the claim that is no longer its own.
        assert!(!a.release_key("POST /a", "k", "ha").unwrap(), "{name}");
        assert!(b.release_key("POST /a", "k", "hb").unwrap(), "{name}");
    });
}

/// Rounds of [`racing_claims_of_one_key_on_two_stores_claim_it_once`], each a new key.
const RACE_ROUNDS: usize = 50;

#[test]
fn racing_claims_of_one_key_on_two_stores_claim_it_once() {
    each_store_twice("racing", |stores, name| {
        for round in 0..RACE_ROUNDS {
            let key = format!("race-{round}");
            let claims: Vec<KeyClaim> = std::thread::scope(|scope| {
                let handles: Vec<_> = (0..8)
                    .map(|k| {
                        let (store, key) = (stores[k % 2].clone(), key.as_str());
                        scope.spawn(move || {
                            let (holder, id) = (format!("h{k}"), format!("id-{k}"));
                            claim(&*store, &request(key, "f", &holder), &id, 1.0)
                        })
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let claimed = claims
                .iter()
                .filter(|c| matches!(c, KeyClaim::Claimed(_)))
                .count();
            let under_way = claims.iter().filter(|c| **c == KeyClaim::UnderWay).count();
            assert_eq!((claimed, under_way), (1, 7), "{name}, {key}: {claims:?}");
        }
    });
}

#[test]
fn pruning_drops_the_keys_past_their_lifetime() {
    each_store("pruning", |store, name| {
        claim(&*store, &request("old", "f", "h1"), "id-1", 10.0);
        claim(&*store, &request("new", "f", "h2"), "id-2", 100.0);
        assert_eq!(store.prune_keys(50.0).unwrap(), 1, "{name}");
        let old = claim(&*store, &request("old", "g", "h3"), "id-3", 101.0);
        assert_eq!(
            old,
            KeyClaim::Claimed("id-3".into()),
            "{name}: a pruned key is new"
        );
        let new = claim(&*store, &request("new", "g", "h4"), "id-4", 101.0);
        assert_eq!(new, KeyClaim::Mismatch, "{name}");
    });
}

/// A key kept by schema version 5 (no claim columns) is free once migrated: the next request
/// with it claims it under the id it kept, so that it finds the resource if that was stored.
#[test]
fn a_key_kept_before_claims_is_free_under_its_id_after_the_migration() {
    let dir = std::env::temp_dir().join(format!("rotordiag-keys-v5-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("jobs.db");
    drop(SqliteStore::open(&file).unwrap());
    rusqlite::Connection::open(&file)
        .unwrap()
        .execute_batch(
            "ALTER TABLE idempotency_keys DROP COLUMN holder;
             ALTER TABLE idempotency_keys DROP COLUMN claimed_at;
             ALTER TABLE idempotency_keys DROP COLUMN completed_at;
             INSERT INTO idempotency_keys (scope, client_key, fingerprint, resource, created_at)
                 VALUES ('POST /a', 'k', 'f', 'id-kept', 1.0);
             PRAGMA user_version = 5;",
        )
        .unwrap();
    let store = SqliteStore::open(&file).unwrap();
    let taken = claim(&store, &request("k", "f", "h"), "id-new", 2.0);
    assert_eq!(taken, KeyClaim::Claimed("id-kept".into()));
    std::fs::remove_dir_all(&dir).ok();
}
