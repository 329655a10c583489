//! Storage that scales with the work (docs/limits.md, "Storage"), against
//! each database (SQLite, and PostgreSQL when `MDLE_TEST_POSTGRES` names a
//! server): compact results read back exactly, results stored in the form
//! before compact results still read, a corrupt blob is an error naming its
//! mission, deleting keeps bank knowledge, the retention sweep deletes each
//! row once even with two stores sweeping at once, and the SQLite file gives
//! its space back.

use mdle_server::engine::bank::{structure_of, Candidate, Decision};
use mdle_server::store::{Deletion, Finish, Retention, Store, StoreError};
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::{
    BankBody, DecisionReason, Effect, EntryCore, EntryKind, Event, Execution, MissionDoc, NodeKind,
    Outcome, Performance, Reason,
};
use std::sync::atomic::{AtomicU32, Ordering};

/// A new database URL of each kind: a SQLite file (so that raw SQL and a
/// second store can open it) and, when configured, PostgreSQL.
fn databases() -> Vec<String> {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let mut urls = vec![format!(
        "sqlite://{}",
        std::env::temp_dir()
            .join(format!("mdle-storage-{}-{n}.db", std::process::id()))
            .display()
    )];
    match std::env::var("MDLE_TEST_POSTGRES") {
        Ok(server) if !server.is_empty() => urls.push(format!(
            "{}/storage_{}_{n}",
            server.trim_end_matches('/'),
            std::process::id()
        )),
        _ => eprintln!("PostgreSQL not tested: MDLE_TEST_POSTGRES is not set"),
    }
    urls
}

fn cleanup(url: &str) {
    if let Some(path) = url.strip_prefix("sqlite://") {
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{path}{suffix}"));
        }
    }
}

fn doc(name: &str) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": name, "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [{"name": "east", "u": [1, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "east"}]}]
    }))
    .unwrap()
}

/// A promoted behavior of effect `dx` (its key names it).
fn promoted(dx: f64) -> Decision {
    let key = format!("behavior|point2d|xi=true|east#0123456789abcdef({dx:.9e},0;1)");
    Decision {
        kind: EntryKind::Behavior,
        name: "east".into(),
        path: vec![0, 0],
        reason: DecisionReason::Promoted,
        message: String::new(),
        candidate: Some(Candidate {
            structure: structure_of(&key),
            group: [0.1, 0.05],
            core: EntryCore {
                key,
                body: BankBody {
                    atoms: vec![],
                    behavior: None,
                    partial_plan: None,
                    start_readings: None,
                },
                performance: Performance {
                    theta: 1.0,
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

/// An execution with `n` samples whose values are awkward for text
/// (thirds, tiny and huge magnitudes, a negative zero) and `n / 10` events.
fn execution(n: usize) -> Execution {
    let trajectory: Vec<[f64; 4]> = (0..n)
        .map(|k| {
            let t = k as f64 / 3.0;
            [t, (t * 0.7).sin() * 1e-300, t.exp().min(1e300), -0.0]
        })
        .collect();
    let events = (0..n / 10)
        .map(|k| Event {
            kind: NodeKind::Atom,
            name: format!("east{k}"),
            path: vec![0, 0, k, 0],
            pp_pass: 0,
            start: k as f64 / 7.0,
            end: (k + 1) as f64 / 7.0,
            reason: Reason::Timer,
            level: None,
            alpha: Some(vec![1.0, 0.1]),
            beta: Some(1.0),
            start_state: None,
            end_state: None,
            start_readings: None,
            distance: None,
            machine: None,
        })
        .collect();
    Execution {
        outcome: Some(Outcome::Completed),
        message: None,
        performance: Performance {
            theta: 2.5,
            ..Default::default()
        },
        final_state: vec![1.0 / 3.0, 0.0],
        final_time: n as f64 / 3.0,
        events,
        trajectory,
        planner: None,
        machines: Vec::new(),
    }
}

/// Stores an ended mission with `e` and `decisions`; its id.
async fn ended(store: &Store, e: Execution, decisions: Vec<Decision>) -> i64 {
    let (m, _) = store.insert_mission(&doc("m"), None).await.unwrap();
    store.start_mission(m.id, "me", 60_000).await.unwrap();
    store
        .finish_mission(&mut Finish {
            id: m.id,
            status: MissionStatus::Succeeded,
            outcome: Some(Outcome::Completed),
            message: None,
            execution: Some(e),
            decisions,
            world_memory: None,
            bank_used: Vec::new(),
            owner: Some("me".into()),
        })
        .await
        .unwrap();
    m.id
}

/// A raw connection to the same database, for what only SQL can do.
async fn raw(url: &str) -> sqlx::AnyPool {
    sqlx::any::install_default_drivers();
    sqlx::any::AnyPoolOptions::new()
        .max_connections(1)
        .connect(url)
        .await
        .unwrap()
}

fn bits(t: &[[f64; 4]]) -> Vec<[u64; 4]> {
    t.iter().map(|s| s.map(f64::to_bits)).collect()
}

/// The result reads back bit for bit; only the light part is stored as
/// JSON, no event goes to `mission_events`, and the blob is much smaller
/// than the JSON the result was before.
#[tokio::test]
async fn a_compact_result_reads_back_exactly_and_is_stored_compressed() {
    for url in databases() {
        let store = Store::connect(&url).await.unwrap();
        let e = execution(5000);
        let id = ended(&store, e.clone(), vec![]).await;
        let r = store.mission_result(id).await.unwrap();
        assert_eq!(bits(&r.trajectory), bits(&e.trajectory), "{url}");
        assert_eq!(r.events, e.events, "{url}");
        assert_eq!(r.final_state, e.final_state, "{url}");
        assert_eq!(store.mission_events(id).await.unwrap(), e.events, "{url}");
        let again = store.mission_execution(id).await.unwrap().unwrap();
        assert_eq!(bits(&again.trajectory), bits(&e.trajectory), "{url}");
        let pool = raw(&url).await;
        let (light, parts): (i64, i64) =
            sqlx::query_as("SELECT LENGTH(result), LENGTH(parts) FROM missions WHERE id = $1")
                .bind(id)
                .fetch_one(&pool)
                .await
                .unwrap();
        let events: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM mission_events WHERE mission_id = $1")
                .bind(id)
                .fetch_one(&pool)
                .await
                .unwrap();
        let json = serde_json::to_vec(&e).unwrap().len() as i64;
        assert_eq!(events, 0, "{url}");
        assert!(light < 1000, "{url}: light part {light} bytes");
        assert!(parts * 2 < json, "{url}: {parts} bytes of {json}");
        pool.close().await;
        store.close().await;
        cleanup(&url);
    }
}

/// A result stored as before compact results (the whole execution in
/// `result`, its events in `mission_events`, no parts) reads back unchanged.
#[tokio::test]
async fn a_result_stored_in_the_old_form_still_reads() {
    for url in databases() {
        let store = Store::connect(&url).await.unwrap();
        let (m, _) = store.insert_mission(&doc("old"), None).await.unwrap();
        let e = execution(300);
        let mut whole = e.clone();
        whole.events = Vec::new();
        let pool = raw(&url).await;
        sqlx::query(
            "UPDATE missions SET status = 'succeeded', outcome = 'completed', result = $1, \
             finished_at = '2026-01-01T00:00:00.000Z' WHERE id = $2",
        )
        .bind(serde_json::to_string(&whole).unwrap())
        .bind(m.id)
        .execute(&pool)
        .await
        .unwrap();
        for (seq, ev) in e.events.iter().enumerate() {
            sqlx::query("INSERT INTO mission_events (mission_id, seq, event) VALUES ($1, $2, $3)")
                .bind(m.id)
                .bind(seq as i64)
                .bind(serde_json::to_string(ev).unwrap())
                .execute(&pool)
                .await
                .unwrap();
        }
        let r = store.mission_result(m.id).await.unwrap();
        assert_eq!(r.events, e.events, "{url}");
        assert_eq!(r.trajectory.len(), e.trajectory.len(), "{url}");
        assert_eq!(r.performance, Some(e.performance.clone()), "{url}");
        assert_eq!(store.mission_events(m.id).await.unwrap(), e.events, "{url}");
        // Deleting it removes its events from their table too.
        assert_eq!(
            store.delete_mission(m.id).await.unwrap(),
            Deletion::Deleted,
            "{url}"
        );
        let left: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM mission_events WHERE mission_id = $1")
                .bind(m.id)
                .fetch_one(&pool)
                .await
                .unwrap();
        assert_eq!(left, 0, "{url}");
        pool.close().await;
        store.close().await;
        cleanup(&url);
    }
}

/// A damaged blob is a corrupt value naming the mission; other missions
/// still read.
#[tokio::test]
async fn a_corrupt_blob_is_an_error_naming_its_mission() {
    for url in databases() {
        let store = Store::connect(&url).await.unwrap();
        let good = ended(&store, execution(100), vec![]).await;
        let bad = ended(&store, execution(100), vec![]).await;
        let pool = raw(&url).await;
        let blob: Vec<u8> = sqlx::query_scalar("SELECT parts FROM missions WHERE id = $1")
            .bind(bad)
            .fetch_one(&pool)
            .await
            .unwrap();
        let mut damaged = blob.clone();
        let mid = damaged.len() / 2;
        damaged[mid] ^= 0x55;
        sqlx::query("UPDATE missions SET parts = $1 WHERE id = $2")
            .bind(damaged)
            .bind(bad)
            .execute(&pool)
            .await
            .unwrap();
        match store.mission_result(bad).await {
            Err(StoreError::Corrupt(m)) => {
                assert!(m.contains(&format!("mission {bad} ")), "{url}: {m}")
            }
            other => panic!("{url}: {:?}", other.map(|r| r.id)),
        }
        assert!(store.mission_result(good).await.is_ok(), "{url}");
        pool.close().await;
        store.close().await;
        cleanup(&url);
    }
}

/// Deleting: an ended mission once (then `Gone`), never a running one, an
/// unknown id is not found. The entry it promoted, that entry's bank log
/// line and its document stay; its result reads `Gone`; its refusals and its
/// duplicate of another mission's entry go (that entry still counts it).
#[tokio::test]
async fn deleting_keeps_bank_knowledge() {
    for url in databases() {
        let store = Store::connect(&url).await.unwrap();
        let other = ended(&store, execution(5), vec![promoted(3.0)]).await;
        let refusal = Decision {
            reason: DecisionReason::NotFinished,
            candidate: None,
            ..promoted(0.0)
        };
        let id = ended(
            &store,
            execution(50),
            vec![promoted(2.0), promoted(3.0), refusal],
        )
        .await;
        let entries = store.bank_log(id).await.unwrap();
        let reasons: Vec<DecisionReason> = entries.iter().map(|l| l.reason).collect();
        assert_eq!(
            reasons,
            [
                DecisionReason::Promoted,
                DecisionReason::Duplicate,
                DecisionReason::NotFinished
            ],
            "{url}"
        );
        let own = entries[0].entry_id.unwrap();
        let theirs = entries[1].entry_id.unwrap();
        assert_eq!(
            store.delete_mission(id).await.unwrap(),
            Deletion::Deleted,
            "{url}"
        );
        assert_eq!(store.delete_mission(id).await.unwrap(), Deletion::Gone);
        assert!(matches!(
            store.mission_result(id).await,
            Err(StoreError::Gone(_))
        ));
        assert!(store.mission_execution(id).await.unwrap().is_none());
        assert_eq!(store.bank_entry(own).await.unwrap().source_mission, id);
        let seen = store.bank_entry(theirs).await.unwrap();
        assert_eq!((seen.source_mission, seen.times_seen), (other, 2), "{url}");
        assert_eq!(store.bank_log(id).await.unwrap(), entries[..1], "{url}");
        assert_eq!(store.bank_log(other).await.unwrap().len(), 1, "{url}");
        assert_eq!(store.mission(id).await.unwrap().doc().unwrap(), doc("m"));
        let listed: Vec<i64> = store
            .missions(None, 10, None)
            .await
            .unwrap()
            .items
            .iter()
            .map(|m| m.id)
            .collect();
        assert_eq!(listed, vec![other], "{url}");
        let (running, _) = store.insert_mission(&doc("r"), None).await.unwrap();
        assert_eq!(
            store.delete_mission(running.id).await.unwrap(),
            Deletion::NotEnded
        );
        store.start_mission(running.id, "me", 60_000).await.unwrap();
        assert_eq!(
            store.delete_mission(running.id).await.unwrap(),
            Deletion::NotEnded
        );
        assert!(matches!(
            store.delete_mission(running.id + 100).await,
            Err(StoreError::NotFound(_))
        ));
        let st = store.storage_stats().await.unwrap();
        assert_eq!((st.missions, st.deleted), (2, 1), "{url}");
        assert!(st.database_bytes > 0, "{url}");
        store.close().await;
        cleanup(&url);
    }
}

/// `--retain-missions 3` keeps the newest three (and never a running one);
/// two stores sweeping the same database at once delete each row once.
#[tokio::test]
async fn two_sweepers_delete_each_row_once() {
    for url in databases() {
        let a = Store::connect(&url).await.unwrap();
        let b = Store::connect(&url).await.unwrap();
        let mut ids = Vec::new();
        for _ in 0..250 {
            ids.push(ended(&a, execution(10), vec![]).await);
        }
        let (running, _) = a.insert_mission(&doc("r"), None).await.unwrap();
        a.start_mission(running.id, "me", 60_000).await.unwrap();
        let policy = Retention {
            max_age_s: None,
            max_missions: Some(3),
        };
        let (na, nb) = tokio::join!(a.sweep(&policy), b.sweep(&policy));
        let (na, nb) = (na.unwrap(), nb.unwrap());
        // The newest three are the running one and the last two ended.
        assert_eq!(na + nb, 248, "{url}: {na} + {nb}");
        assert_eq!(a.sweep(&policy).await.unwrap(), 0, "{url}");
        let kept: Vec<i64> = a
            .missions(None, 10, None)
            .await
            .unwrap()
            .items
            .iter()
            .map(|m| m.id)
            .collect();
        assert_eq!(kept, vec![running.id, ids[249], ids[248]], "{url}");
        // By age: what ended a moment ago is not a day old; all of it is 0.001 s old.
        let day = Retention {
            max_age_s: Some(86_400.0),
            max_missions: None,
        };
        assert_eq!(a.sweep(&day).await.unwrap(), 0, "{url}");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        let now = Retention {
            max_age_s: Some(0.001),
            max_missions: None,
        };
        assert_eq!(a.sweep(&now).await.unwrap(), 2, "{url}");
        // One lease holder at a time.
        assert!(a.take_lease("retention", "a", 60_000).await.unwrap());
        assert!(!b.take_lease("retention", "b", 60_000).await.unwrap());
        assert!(a.take_lease("retention", "a", 60_000).await.unwrap());
        a.close().await;
        b.close().await;
        cleanup(&url);
    }
}

/// Deleting half of the missions and vacuuming shrinks the SQLite file; an
/// older file (made without incremental vacuum) is switched at open.
#[tokio::test]
async fn the_sqlite_file_gives_space_back() {
    let url = databases().remove(0);
    let path = url.strip_prefix("sqlite://").unwrap().to_string();
    {
        use sqlx::ConnectOptions;
        let mut c = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(&path)
            .create_if_missing(true)
            .connect()
            .await
            .unwrap();
        sqlx::query("CREATE TABLE older (x INTEGER)")
            .execute(&mut c)
            .await
            .unwrap();
    }
    let store = Store::connect(&url).await.unwrap();
    let pool = raw(&url).await;
    let mode: i64 = sqlx::query_scalar("PRAGMA auto_vacuum")
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!(mode, 2, "INCREMENTAL");
    let mut ids = Vec::new();
    for _ in 0..40 {
        ids.push(ended(&store, execution(20_000), vec![]).await);
    }
    assert!(!store.vacuum().await.unwrap(), "nothing deleted yet");
    let before = store.storage_stats().await.unwrap();
    for id in ids.iter().step_by(2) {
        assert_eq!(store.delete_mission(*id).await.unwrap(), Deletion::Deleted);
    }
    assert!(store.vacuum().await.unwrap());
    let after = store.storage_stats().await.unwrap();
    let file = std::fs::metadata(&path).unwrap().len() as i64;
    println!(
        "40 missions: {} bytes; half deleted and vacuumed: {} bytes (file {file})",
        before.database_bytes, after.database_bytes
    );
    assert_eq!(after.free_bytes, Some(0));
    assert!(
        after.database_bytes * 10 < before.database_bytes * 6,
        "{} -> {}",
        before.database_bytes,
        after.database_bytes
    );
    assert_eq!(file, after.database_bytes, "the file shrank with its pages");
    pool.close().await;
    store.close().await;
    cleanup(&url);
}

/// A retention flag that is not a positive number stops the server at
/// start with a message naming the flag.
#[test]
fn a_bad_retention_flag_is_a_clear_error_at_start() {
    let cases = [
        ("--retain-days", "0"),
        ("--retain-days", "-3"),
        ("--retain-days", "abc"),
        ("--retain-days", "NaN"),
        ("--retain-days", "inf"),
        ("--retain-missions", "0"),
        ("--retain-missions", "-1"),
        ("--retain-missions", "2.5"),
        ("--retain-missions", "many"),
    ];
    for (flag, value) in cases {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mdle-server"))
            .args(["--database", "sqlite::memory:", "--listen", "127.0.0.1:0"])
            .args([flag, value])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag} {value} was taken");
        assert!(
            stderr.contains(&format!("{flag} must be a positive")) && stderr.contains(value),
            "{flag} {value}: {stderr}"
        );
    }
}

/// A sweep that fails in the middle of a batch (a trigger aborts it, as a
/// crash would cut it) loses nothing but the rows of the batches already
/// committed: the failed batch's missions read back whole, their bank log
/// untouched; the next sweep finishes the work.
#[tokio::test]
async fn a_sweep_cut_in_a_batch_loses_only_committed_rows() {
    let url = databases().remove(0);
    let store = Store::connect(&url).await.unwrap();
    let mut ids = Vec::new();
    for k in 0..150 {
        ids.push(ended(&store, execution(10), vec![promoted(10.0 + k as f64)]).await);
    }
    let last = ended(&store, execution(10), vec![]).await;
    let pool = raw(&url).await;
    // The 120th mission cannot be deleted: the second batch (ids 101-150) aborts.
    sqlx::query(&format!(
        "CREATE TRIGGER cut BEFORE UPDATE OF deleted_at ON missions WHEN NEW.id = {} \
         BEGIN SELECT RAISE(ABORT, 'cut'); END",
        ids[119]
    ))
    .execute(&pool)
    .await
    .unwrap();
    let policy = Retention {
        max_age_s: None,
        max_missions: Some(1),
    };
    assert!(store.sweep(&policy).await.is_err());
    let st = store.storage_stats().await.unwrap();
    assert_eq!((st.deleted, st.missions), (100, 51));
    for id in &ids[100..] {
        let r = store.mission_result(*id).await.unwrap();
        assert_eq!(r.trajectory.len(), 10);
        assert_eq!(store.bank_log(*id).await.unwrap().len(), 1);
    }
    sqlx::query("DROP TRIGGER cut")
        .execute(&pool)
        .await
        .unwrap();
    assert_eq!(store.sweep(&policy).await.unwrap(), 50);
    assert!(store.mission_result(last).await.is_ok());
    assert_eq!(store.count_bank().await.unwrap(), 150, "no entry lost");
    pool.close().await;
    store.close().await;
    cleanup(&url);
}
