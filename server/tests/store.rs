//! The store's tests, one set run against each database: SQLite in memory,
//! and PostgreSQL when `MDLE_TEST_POSTGRES` names a server
//! (`postgres://user@host:port`; each test makes a database of its own).
//! `.ci/test` starts a throwaway cluster and sets it, with
//! `MDLE_REQUIRE_POSTGRES=1` so that a missing server fails the run instead
//! of skipping PostgreSQL.
//!
//! Beyond the round trips, the properties several replicas rely on: claims
//! are exclusive, an expired lease is claimed again and fails after
//! `MAX_ATTEMPTS`, a replica that lost its lease cannot store an end, and
//! two stores (two replicas' pools) promoting the same program at the same
//! moment store it once.

use mdle_server::engine::bank::{structure_of, Candidate, Decision};
use mdle_server::store::{Finish, Store, StoreError};
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::{
    BankBody, DecisionReason, Effect, EntryCore, EntryKind, MissionDoc, Outcome, Performance,
};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// A new database URL of each kind to test: SQLite in memory (a file when
/// `shared`, so that two stores can open it) and, when configured, PostgreSQL.
fn databases(shared: bool) -> Vec<String> {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let sqlite = if shared {
        format!(
            "sqlite://{}",
            std::env::temp_dir()
                .join(format!("mdle-store-{}-{n}.db", std::process::id()))
                .display()
        )
    } else {
        "sqlite::memory:".to_string()
    };
    let mut urls = vec![sqlite];
    match std::env::var("MDLE_TEST_POSTGRES") {
        Ok(server) if !server.is_empty() => urls.push(format!(
            "{}/store_{}_{n}",
            server.trim_end_matches('/'),
            std::process::id()
        )),
        _ => {
            assert!(
                std::env::var("MDLE_REQUIRE_POSTGRES").as_deref() != Ok("1"),
                "MDLE_REQUIRE_POSTGRES=1 but MDLE_TEST_POSTGRES names no server"
            );
            eprintln!("PostgreSQL not tested: MDLE_TEST_POSTGRES is not set (.ci/test sets it)");
        }
    }
    urls
}

fn doc(name: &str) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": name, "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [{"name": "east", "u": [1, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "east"}]}]
    }))
    .unwrap()
}

/// A promoted behavior with canonical key `key` (its structure drops the
/// numbers in parentheses), effect `dx` and measure Θ.
fn decision(key: &str, dx: f64, theta: f64) -> Decision {
    Decision {
        kind: EntryKind::Behavior,
        name: "east".into(),
        path: vec![0, 0],
        reason: DecisionReason::Promoted,
        message: String::new(),
        candidate: Some(Candidate {
            structure: structure_of(key),
            group: [0.1, 0.05],
            core: EntryCore {
                key: key.into(),
                body: BankBody {
                    atoms: vec![],
                    behavior: None,
                    partial_plan: None,
                    start_readings: None,
                },
                performance: Performance {
                    theta,
                    ..Default::default()
                },
                effect: Effect {
                    dx,
                    dy: 0.0,
                    dtheta: 0.0,
                },
                interrupts: Default::default(),
                start_state: vec![0.0, 0.0],
                start_time: 0.0,
                end_state: vec![dx, 0.0],
                model: "point2d".into(),
            },
        }),
    }
}

fn key(a: f64, b: f64) -> String {
    format!("behavior|point2d|xi=true|east#0123456789abcdef({a:.9e},0;{b:.9e})")
}

fn end(id: i64, owner: &str, decisions: Vec<Decision>) -> Finish {
    Finish {
        id,
        status: MissionStatus::Succeeded,
        outcome: Some(Outcome::Completed),
        message: None,
        execution: Some(Default::default()),
        decisions,
        world_memory: None,
        bank_used: Vec::new(),
        owner: Some(owner.into()),
    }
}

fn cleanup(url: &str) {
    if let Some(path) = url.strip_prefix("sqlite://") {
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{path}{suffix}"));
        }
    }
}

#[tokio::test]
async fn a_mission_is_claimed_ended_and_read_back() {
    for url in databases(false) {
        let store = Store::connect(&url).await.unwrap();
        let (m, new) = store.insert_mission(&doc("m"), None).await.unwrap();
        assert!(new, "{url}");
        let row = store
            .start_mission(m.id, "a", 10_000)
            .await
            .unwrap()
            .unwrap();
        assert_eq!((row.status.as_str(), row.attempts), ("running", 1), "{url}");
        assert!(
            store
                .start_mission(m.id, "b", 10_000)
                .await
                .unwrap()
                .is_none(),
            "{url}"
        );
        assert_eq!(
            store.running_missions("a").await.unwrap(),
            vec![m.id],
            "{url}"
        );
        assert!(
            store.running_missions("b").await.unwrap().is_empty(),
            "{url}"
        );
        let applied = store
            .finish_mission(&mut end(
                m.id,
                "a",
                vec![decision(&key(1.0, 2.0), 2.0, 3.0)],
            ))
            .await
            .unwrap();
        assert_eq!(applied[0].reason, DecisionReason::Promoted, "{url}");
        let r = store.mission_result(m.id).await.unwrap();
        assert_eq!(r.status, MissionStatus::Succeeded, "{url}");
        assert_eq!(r.promoted.len(), 1, "{url}");
        assert_eq!(r.bank_summary.get("promoted"), Some(&1), "{url}");
        let page = store.missions(None, 10, None).await.unwrap();
        assert_eq!(page.items.len(), 1, "{url}");
        assert_eq!(store.count_bank().await.unwrap(), 1, "{url}");
        store.close().await;
    }
}

/// Exact dedupe keeps the lower Θ and counts `times_seen`; a program of the
/// same structure with a close effect joins the group.
#[tokio::test]
async fn duplicates_and_near_duplicates_join_one_entry() {
    for url in databases(false) {
        let store = Store::connect(&url).await.unwrap();
        let (m, _) = store.insert_mission(&doc("m"), None).await.unwrap();
        let a = store
            .apply_decisions(m.id, &[decision(&key(1.0, 2.0), 2.0, 3.0)])
            .await
            .unwrap();
        let id = a[0].entry_id.unwrap();
        let b = store
            .apply_decisions(m.id, &[decision(&key(1.0, 2.0), 2.0, 2.5)])
            .await
            .unwrap();
        assert_eq!(
            (b[0].reason, b[0].entry_id),
            (DecisionReason::Duplicate, Some(id)),
            "{url}"
        );
        let c = store
            .apply_decisions(m.id, &[decision(&key(2.0, 1.02), 2.04, 2.0)])
            .await
            .unwrap();
        assert_eq!(
            (c[0].reason, c[0].entry_id),
            (DecisionReason::NearDuplicate, Some(id)),
            "{url}"
        );
        let far = store
            .apply_decisions(m.id, &[decision(&key(3.0, 1.0), 3.0, 1.0)])
            .await
            .unwrap();
        assert_eq!(far[0].reason, DecisionReason::Promoted, "{url}");
        let e = store.bank_entry(id).await.unwrap();
        assert_eq!(e.times_seen, 3, "{url}");
        assert_eq!(
            e.core.performance.theta, 2.0,
            "{url}: the lowest Θ represents the group"
        );
        assert_eq!(store.count_bank().await.unwrap(), 2, "{url}");
        let log = store.bank_log(m.id).await.unwrap();
        assert_eq!(log.len(), 4, "{url}");
        store.close().await;
    }
}

/// Eight claimers (eight replicas) take 60 missions: each is claimed once.
#[tokio::test]
async fn claims_from_the_shared_queue_are_exclusive() {
    for url in databases(true) {
        let stores = [
            Store::connect(&url).await.unwrap(),
            Store::connect(&url).await.unwrap(),
        ];
        for i in 0..60 {
            stores[0]
                .insert_mission(&doc(&format!("m{i}")), None)
                .await
                .unwrap();
        }
        let tasks: Vec<_> = (0..8)
            .map(|k| {
                let store = stores[k % 2].clone();
                tokio::spawn(async move {
                    let owner = format!("r{k}");
                    let mut got = Vec::new();
                    // At most all missions, then one empty claim.
                    for _ in 0..=60 {
                        match store.claim_next(&owner, 60_000, 3).await.unwrap() {
                            (Some(row), _) => got.push(row.id),
                            (None, _) => break,
                        }
                    }
                    got
                })
            })
            .collect();
        let mut seen: HashMap<i64, usize> = HashMap::new();
        for t in tasks {
            for id in t.await.unwrap() {
                *seen.entry(id).or_default() += 1;
            }
        }
        assert_eq!(seen.len(), 60, "{url}");
        assert!(seen.values().all(|&n| n == 1), "{url}: {seen:?}");
        for s in &stores {
            s.close().await;
        }
        cleanup(&url);
    }
}

/// A replica that stops renewing loses its mission after the lease: another
/// claims it (one more attempt), the first cannot store an end any more,
/// and after `MAX_ATTEMPTS` (3) expired leases the mission is failed.
#[tokio::test]
async fn an_expired_lease_is_claimed_again_then_failed_after_three_attempts() {
    for url in databases(false) {
        let store = Store::connect(&url).await.unwrap();
        let (m, _) = store.insert_mission(&doc("m"), None).await.unwrap();
        let lease = 1; // ms: expired at once
        let first = store
            .start_mission(m.id, "a", lease)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(first.attempts, 1);
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (again, abandoned) = store.claim_next("b", lease, 3).await.unwrap();
        assert!(abandoned.is_empty(), "{url}");
        assert_eq!(again.map(|r| (r.id, r.attempts)), Some((m.id, 2)), "{url}");
        let refused = store.finish_mission(&mut end(m.id, "a", Vec::new())).await;
        assert!(
            matches!(refused, Err(StoreError::NotFound(_))),
            "{url}: {refused:?}"
        );
        assert_eq!(
            store.mission(m.id).await.unwrap().status,
            "running",
            "{url}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (third, _) = store.claim_next("c", lease, 3).await.unwrap();
        assert_eq!(third.map(|r| r.attempts), Some(3), "{url}");
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (none, abandoned) = store.claim_next("d", lease, 3).await.unwrap();
        assert!(none.is_none(), "{url}");
        assert_eq!(abandoned, vec![m.id], "{url}");
        let row = store.mission(m.id).await.unwrap();
        assert_eq!(
            (row.status.as_str(), row.outcome.as_deref()),
            ("failed", Some("error")),
            "{url}"
        );
        assert!(row.message.unwrap().contains("3 times"), "{url}");
        store.close().await;
    }
}

/// Renewal keeps a lease and carries a cancel recorded by any replica; a
/// mission whose replica stopped with a cancel recorded ends cancelled.
#[tokio::test]
async fn renewal_keeps_the_lease_and_reports_a_cancel() {
    for url in databases(false) {
        let store = Store::connect(&url).await.unwrap();
        let (m, _) = store.insert_mission(&doc("m"), None).await.unwrap();
        store.start_mission(m.id, "a", 200).await.unwrap().unwrap();
        assert_eq!(
            store.renew_leases("a", 60_000).await.unwrap(),
            vec![(m.id, false)]
        );
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (stolen, _) = store.claim_next("b", 60_000, 3).await.unwrap();
        assert!(stolen.is_none(), "{url}: a renewed lease is not taken");
        assert!(store.request_cancel(m.id).await.unwrap());
        assert_eq!(
            store.renew_leases("a", 60_000).await.unwrap(),
            vec![(m.id, true)]
        );
        assert!(store.renew_leases("b", 60_000).await.unwrap().is_empty());
        // Its replica stops with the cancel recorded: it ends cancelled, not run again.
        store.renew_leases("a", 1).await.unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (none, ended) = store.claim_next("b", 60_000, 3).await.unwrap();
        assert!(none.is_none(), "{url}");
        assert_eq!(ended, vec![m.id], "{url}");
        assert_eq!(
            store.mission(m.id).await.unwrap().status,
            "cancelled",
            "{url}"
        );
        store.close().await;
    }
}

/// The sweeper's end of an orphaned mission honours a recorded cancel: it
/// ends `cancelled`, not `failed`; one without a cancel ends `failed`.
#[tokio::test]
async fn an_orphan_with_a_recorded_cancel_ends_cancelled() {
    for url in databases(false) {
        let store = Store::connect(&url).await.unwrap();
        let (asked, _) = store.insert_mission(&doc("asked"), None).await.unwrap();
        let (plain, _) = store.insert_mission(&doc("plain"), None).await.unwrap();
        for id in [asked.id, plain.id] {
            store.start_mission(id, "a", 60_000).await.unwrap().unwrap();
        }
        assert!(store.request_cancel(asked.id).await.unwrap());
        for id in [asked.id, plain.id] {
            assert!(store.end_orphan(id, false, "failed: orphan").await.unwrap());
            assert!(
                !store.end_orphan(id, false, "again").await.unwrap(),
                "{url}: ended once"
            );
        }
        let a = store.mission(asked.id).await.unwrap();
        assert_eq!(
            (a.status.as_str(), a.outcome.as_deref()),
            ("cancelled", Some("cancelled")),
            "{url}"
        );
        let p = store.mission(plain.id).await.unwrap();
        assert_eq!(
            (p.status.as_str(), p.message.as_deref()),
            ("failed", Some("failed: orphan")),
            "{url}"
        );
        store.close().await;
        cleanup(&url);
    }
}

/// Two stores on one database (two replicas) promote the same program at
/// the same moment, 20 times: one entry, `times_seen` 40. The same with
/// near-duplicates (other keys, one structure): one group.
#[tokio::test]
async fn concurrent_promotions_store_a_program_once() {
    for url in databases(true) {
        let a = Store::connect(&url).await.unwrap();
        let b = Store::connect(&url).await.unwrap();
        let (m, _) = a.insert_mission(&doc("m"), None).await.unwrap();
        for round in 0..20 {
            let k = key(1.0, 2.0);
            let (da, db) = ([decision(&k, 2.0, 3.0)], [decision(&k, 2.0, 3.0)]);
            let (x, y) = tokio::join!(a.apply_decisions(m.id, &da), b.apply_decisions(m.id, &db));
            let (x, y) = (x.unwrap(), y.unwrap());
            assert_eq!(x[0].entry_id, y[0].entry_id, "{url} round {round}");
            // Near-duplicates: same structure, effects 0.01 apart.
            let r = 1.0 + round as f64;
            let (na, nb) = (
                [decision(&key(5.0, r), 5.0, 1.0)],
                [decision(&key(6.0, r), 5.01, 1.0)],
            );
            let (p, q) = tokio::join!(a.apply_decisions(m.id, &na), b.apply_decisions(m.id, &nb));
            assert_eq!(
                p.unwrap()[0].entry_id,
                q.unwrap()[0].entry_id,
                "{url} round {round}"
            );
        }
        let page = a.bank(&Default::default(), 100).await.unwrap();
        assert_eq!(
            page.items.len(),
            2,
            "{url}: {:?}",
            page.items.iter().map(|e| &e.core.key).collect::<Vec<_>>()
        );
        let seen: Vec<i64> = page.items.iter().map(|e| e.times_seen).collect();
        assert_eq!(seen.iter().sum::<i64>(), 80, "{url}: {seen:?}");
        assert!(seen.iter().all(|&s| s == 40), "{url}: {seen:?}");
        a.close().await;
        b.close().await;
        cleanup(&url);
    }
}

/// One idempotency key sent to two replicas at once stores one mission.
#[tokio::test]
async fn an_idempotency_key_is_unique_across_stores() {
    for url in databases(true) {
        let a = Store::connect(&url).await.unwrap();
        let b = Store::connect(&url).await.unwrap();
        for i in 0..10 {
            let k = format!("key-{i}");
            let d = doc("m");
            let (x, y) = tokio::join!(
                a.insert_mission(&d, Some(&k)),
                b.insert_mission(&d, Some(&k))
            );
            let (x, y) = (x.unwrap(), y.unwrap());
            assert_eq!(x.0.id, y.0.id, "{url}");
            assert!(x.1 ^ y.1, "{url}: exactly one stored it");
        }
        assert_eq!(
            a.missions(None, 100, None).await.unwrap().items.len(),
            10,
            "{url}"
        );
        a.close().await;
        b.close().await;
        cleanup(&url);
    }
}

/// An entry stored before near-duplicate groups existed (no structure) gets
/// its structure when the store opens, and then groups like a new one.
#[tokio::test]
async fn entries_of_an_older_bank_get_their_structure_at_open() {
    for url in databases(true) {
        let a = key(1.0, 2.0);
        let store = Store::connect(&url).await.unwrap();
        let (m, _) = store.insert_mission(&doc("m"), None).await.unwrap();
        let id = store
            .apply_decisions(m.id, &[decision(&a, 2.0, 3.0)])
            .await
            .unwrap()[0]
            .entry_id
            .unwrap();
        store.close().await;
        // The bank as an older version left it: no structures.
        let clear = "UPDATE bank_entries SET structure = NULL";
        let read = "SELECT structure FROM bank_entries";
        if url.starts_with("sqlite:") {
            let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
            sqlx::query(clear).execute(&pool).await.unwrap();
            pool.close().await;
        } else {
            let pool = sqlx::PgPool::connect(&url).await.unwrap();
            sqlx::query(clear).execute(&pool).await.unwrap();
            pool.close().await;
        }
        let store = Store::connect(&url).await.unwrap();
        let s: Option<String> = if url.starts_with("sqlite:") {
            let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
            sqlx::query_scalar(read).fetch_one(&pool).await.unwrap()
        } else {
            let pool = sqlx::PgPool::connect(&url).await.unwrap();
            sqlx::query_scalar(read).fetch_one(&pool).await.unwrap()
        };
        assert_eq!(s.as_deref(), Some(structure_of(&a).as_str()), "{url}");
        let applied = store
            .apply_decisions(m.id, &[decision(&key(2.0, 1.02), 2.04, 2.02)])
            .await
            .unwrap();
        assert_eq!(
            (applied[0].reason, applied[0].entry_id),
            (DecisionReason::NearDuplicate, Some(id)),
            "{url}"
        );
        let e = store.bank_entry(id).await.unwrap();
        assert_eq!((e.times_seen, e.core.effect.dx), (2, 2.04), "{url}");
        store.close().await;
        cleanup(&url);
    }
}

// ---------------------------------------------------------------------------
// API keys (docs/http.md, "Keys and scopes")
// ---------------------------------------------------------------------------

mod keys {
    use super::{databases, doc};
    use mdle_server::store::{Store, StoreError};
    use mdle_wire::keys::{Scope, Submitter};

    const HASH: &str = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";

    #[tokio::test]
    async fn a_key_is_stored_by_its_hash_listed_touched_and_revoked() {
        for url in databases(false) {
            let store = Store::connect(&url).await.unwrap();
            let row = store
                .insert_key("ci", &[Scope::Submit, Scope::Read, Scope::Submit], HASH)
                .await
                .unwrap();
            assert_eq!(row.secret_hash, HASH, "{url}");
            assert_eq!(row.scope_list().unwrap(), [Scope::Read, Scope::Submit]);
            let other = store
                .insert_key("ops", &[Scope::Admin], HASH)
                .await
                .unwrap();
            assert!(other.id > row.id);
            let read = store.key_by_id(row.id).await.unwrap().unwrap();
            assert_eq!((read.name.as_str(), read.revoked_at), ("ci", None));
            assert!(read.last_used_at.is_none());
            assert!(store.key_by_id(other.id + 100).await.unwrap().is_none());

            store.touch_key(row.id).await.unwrap();
            let touched = store.key_by_id(row.id).await.unwrap().unwrap();
            assert!(touched.last_used_at.is_some(), "{url}");

            // Pages of one, in id order.
            let first = store.keys(1, None).await.unwrap();
            assert_eq!(first.items[0].id, row.id);
            let second = store.keys(1, first.next.as_deref()).await.unwrap();
            assert_eq!(second.items[0].id, other.id);
            assert!(second.next.is_none());

            store.revoke_key(row.id).await.unwrap();
            let revoked = store.key_by_id(row.id).await.unwrap().unwrap();
            assert!(revoked.revoked_at.is_some(), "{url}");
            let left = store.keys(10, None).await.unwrap();
            assert_eq!(left.items.len(), 1);
            assert_eq!(left.items[0].id, other.id);
            assert!(matches!(
                store.revoke_key(row.id).await,
                Err(StoreError::NotFound(_))
            ));
            store.close().await;
        }
    }

    #[tokio::test]
    async fn a_revocation_is_seen_at_once_by_another_replica() {
        for url in databases(true) {
            let a = Store::connect(&url).await.unwrap();
            let b = Store::connect(&url).await.unwrap();
            let row = a.insert_key("ci", &[Scope::Submit], HASH).await.unwrap();
            assert!(b
                .key_by_id(row.id)
                .await
                .unwrap()
                .unwrap()
                .revoked_at
                .is_none());
            a.revoke_key(row.id).await.unwrap();
            // No cache anywhere: the other replica's next read sees it.
            let seen = b.key_by_id(row.id).await.unwrap().unwrap();
            assert!(seen.revoked_at.is_some(), "{url}");
            a.close().await;
            b.close().await;
        }
    }

    #[tokio::test]
    async fn missions_record_their_key_and_a_key_counts_what_it_holds() {
        for url in databases(false) {
            let store = Store::connect(&url).await.unwrap();
            let key = store
                .insert_key("ci", &[Scope::Submit], HASH)
                .await
                .unwrap();
            let by = Submitter {
                id: key.id,
                name: "ci".into(),
            };
            // The insert batcher and the idempotent insert both record it.
            let (m1, _) = store
                .insert_mission_by(&doc("a"), None, Some(&by))
                .await
                .unwrap();
            let (m2, _) = store
                .insert_mission_by(&doc("b"), Some("k-1"), Some(&by))
                .await
                .unwrap();
            let (m3, _) = store.insert_mission(&doc("c"), None).await.unwrap();
            for id in [m1.id, m2.id] {
                let row = store.mission(id).await.unwrap();
                assert_eq!(row.submitted_by(), Some(by.clone()), "{url}");
                assert_eq!(row.record().unwrap().submitted_by, Some(by.clone()));
                let result = store.mission_result(id).await.unwrap();
                assert_eq!(result.submitted_by, Some(by.clone()));
            }
            assert_eq!(store.mission(m3.id).await.unwrap().submitted_by(), None);
            let listed = store.missions(None, 10, None).await.unwrap();
            let with_key = listed
                .items
                .iter()
                .filter(|m| m.submitted_by.is_some())
                .count();
            assert_eq!(with_key, 2);
            // Queued and running count; an ended mission does not.
            assert_eq!(store.key_queue_count(key.id).await.unwrap(), 2, "{url}");
            store
                .start_mission(m1.id, "r", 10_000)
                .await
                .unwrap()
                .unwrap();
            assert_eq!(store.key_queue_count(key.id).await.unwrap(), 2);
            assert!(store.cancel_queued(m2.id).await.unwrap());
            assert_eq!(store.key_queue_count(key.id).await.unwrap(), 1);
            assert_eq!(store.key_queue_count(key.id + 1).await.unwrap(), 0);
            store.close().await;
        }
    }
}
