//! The idempotency keys' conformance, on SQLite and (with `ROTORDIAG_TEST_STORE=postgres`, or
//! wherever the test cluster runs) on PostgreSQL: a key names one resource, a second claim
//! with the same fingerprint finds it, another fingerprint is a mismatch, racing claims agree,
//! and pruning drops old keys.

use std::sync::Arc;

use rotordiag::store::{KeyClaim, KeyStore, PgStore, SqliteStore};

/// Runs `check` on a fresh SQLite store and, where PostgreSQL is there, on a fresh database.
fn each_store(test: &str, check: impl Fn(Arc<dyn KeyStore>, &str)) {
    let dir = std::env::temp_dir().join(format!("rotordiag-keys-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sqlite: Arc<dyn KeyStore> = Arc::new(SqliteStore::open(&dir.join("jobs.db")).unwrap());
    check(sqlite, "sqlite");
    std::fs::remove_dir_all(&dir).ok();
    if let Some(url) = crate::pg::database(&format!("keys_{test}")) {
        let postgres: Arc<dyn KeyStore> = Arc::new(PgStore::open(&url).unwrap());
        check(postgres, "postgres");
    }
}

#[test]
fn a_key_names_one_resource_for_its_fingerprint() {
    each_store("one_resource", |store, name| {
        let first = store
            .claim_key("POST /a", "k1", "f1", "id-1", 10.0)
            .unwrap();
        assert_eq!(first, KeyClaim::Resource("id-1".into()), "{name}");
        let again = store
            .claim_key("POST /a", "k1", "f1", "id-2", 11.0)
            .unwrap();
        assert_eq!(again, KeyClaim::Resource("id-1".into()), "{name}");
        let other = store
            .claim_key("POST /a", "k1", "f2", "id-3", 12.0)
            .unwrap();
        assert_eq!(other, KeyClaim::Mismatch, "{name}");
        // Keys are per scope.
        let elsewhere = store
            .claim_key("POST /b", "k1", "f2", "id-4", 12.0)
            .unwrap();
        assert_eq!(elsewhere, KeyClaim::Resource("id-4".into()), "{name}");
    });
}

#[test]
fn racing_claims_of_one_key_agree() {
    each_store("racing", |store, name| {
        let claims: Vec<KeyClaim> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..8)
                .map(|k| {
                    let store = store.clone();
                    scope.spawn(move || {
                        store
                            .claim_key("POST /a", "race", "f", &format!("id-{k}"), 1.0)
                            .unwrap()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(
            claims.windows(2).all(|w| w[0] == w[1]),
            "{name}: {claims:?}"
        );
    });
}

#[test]
fn pruning_drops_the_keys_past_their_lifetime() {
    each_store("pruning", |store, name| {
        store
            .claim_key("POST /a", "old", "f", "id-1", 10.0)
            .unwrap();
        store
            .claim_key("POST /a", "new", "f", "id-2", 100.0)
            .unwrap();
        assert_eq!(store.prune_keys(50.0).unwrap(), 1, "{name}");
        let old = store
            .claim_key("POST /a", "old", "g", "id-3", 101.0)
            .unwrap();
        assert_eq!(
            old,
            KeyClaim::Resource("id-3".into()),
            "{name}: a pruned key is new"
        );
        let new = store
            .claim_key("POST /a", "new", "g", "id-4", 101.0)
            .unwrap();
        assert_eq!(new, KeyClaim::Mismatch, "{name}");
    });
}
