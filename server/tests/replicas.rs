//! Three `mdle-server` processes on one PostgreSQL database (docs/limits.md,
//! "Many replicas"): 300 submissions spread across them run exactly once and
//! end; the bank holds each distinct program once with `times_seen` equal to
//! its promotions; a replica killed with SIGKILL mid-run loses its missions
//! to the others after its lease; an event stream on one replica follows a
//! mission another runs.
//!
//! Needs a PostgreSQL server: `MDLE_TEST_POSTGRES` (`postgres://user@host:port`,
//! set by `.ci/test`, which starts a throwaway cluster); skipped without it
//! unless `MDLE_REQUIRE_POSTGRES=1`.

mod common;

use common::fixtures::{east_mission as short, free_port, spin_mission};
use futures::StreamExt;
use mdle_client::client::MissionEvent;
use mdle_client::Client;
use mdle_wire::doc::MissionDoc;
use sqlx::Row;
use std::collections::{HashMap, HashSet};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Distinct programs among the short missions (atom `east` for k s).
const PROGRAMS: usize = 10;
/// Short missions per program: 290 in all, with 10 long ones 300.
const PER_PROGRAM: usize = 29;
const LONG: usize = 10;
/// The replicas' lease, seconds: a killed replica's missions run again this
/// long after its last renewal.
const LEASE_S: &str = "2";

fn server() -> Option<String> {
    match std::env::var("MDLE_TEST_POSTGRES") {
        Ok(s) if !s.is_empty() => Some(s.trim_end_matches('/').to_string()),
        _ => {
            assert!(
                std::env::var("MDLE_REQUIRE_POSTGRES").as_deref() != Ok("1"),
                "MDLE_REQUIRE_POSTGRES=1 but MDLE_TEST_POSTGRES names no server"
            );
            eprintln!("skipped: MDLE_TEST_POSTGRES is not set (.ci/test sets it)");
            None
        }
    }
}

/// About 4 s of a debug build's simulation: 4 million steps of a spin.
fn long(i: usize) -> MissionDoc {
    spin_mission(&format!("spin-{i}"), 400.0)
}

struct Replica {
    child: Child,
    client: Client,
    id: String,
}

impl Drop for Replica {
    /// A failed assertion must not leave server processes behind.
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn(url: &str) -> (Child, Client) {
    let port = free_port();
    let child = Command::new(env!("CARGO_BIN_EXE_mdle-server"))
        .args(["serve", "--listen", &format!("127.0.0.1:{port}")])
        .args(["--database", url, "--workers", "2", "--queue", "400"])
        .args(["--lease", LEASE_S])
        // Not what this test is about: a loaded machine must not end a spin
        // at the default wall-clock budget.
        .args(["--mission-deadline", "600"])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start mdle-server");
    (child, Client::new(format!("http://127.0.0.1:{port}")))
}

async fn until<T, F: std::future::Future<Output = Option<T>>>(
    what: &str,
    limit: Duration,
    mut f: impl FnMut() -> F,
) -> T {
    let end = Instant::now() + limit;
    loop {
        if let Some(v) = f().await {
            return v;
        }
        assert!(Instant::now() < end, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_replicas_share_one_queue_and_one_bank() {
    let Some(server) = server() else { return };
    let url = format!("{server}/replicas_{}", std::process::id());
    // Started together: the first creates the database, the migrator's lock
    // makes the others wait for its migrations.
    let mut replicas: Vec<Replica> = (0..3)
        .map(|_| {
            let (child, client) = spawn(&url);
            Replica {
                child,
                client,
                id: String::new(),
            }
        })
        .collect();
    for r in &mut replicas {
        let health = until("a replica's /healthz", Duration::from_secs(60), || {
            let c = r.client.clone();
            async move { c.health().await.ok() }
        })
        .await;
        assert_eq!(health.database_kind, "postgres");
        r.id = health.replica;
    }
    let db = sqlx::PgPool::connect(&url).await.unwrap();

    // The long missions go to C first, the short ones round-robin to all.
    let mut ids = Vec::new();
    for i in 0..LONG {
        ids.push(
            replicas[2]
                .client
                .submit(&long(i), false, None)
                .await
                .unwrap()
                .id(),
        );
    }
    let long_ids: HashSet<i64> = ids.iter().copied().collect();
    let submitters: Vec<_> = (0..3)
        .map(|r| {
            let client = replicas[r].client.clone();
            tokio::spawn(async move {
                let mut out = Vec::new();
                for n in (r..PROGRAMS * PER_PROGRAM).step_by(3) {
                    let (k, i) = (n % PROGRAMS + 1, n / PROGRAMS);
                    out.push(client.submit(&short(k, i), false, None).await.unwrap().id());
                }
                out
            })
        })
        .collect();
    for s in submitters {
        ids.extend(s.await.unwrap());
    }
    assert_eq!(ids.len(), 300);
    assert_eq!(ids.iter().collect::<HashSet<_>>().len(), 300);

    // SSE on a replica that does not run the mission follows it there.
    let (watched, runner) = until("a long mission running", Duration::from_secs(60), || {
        let db = db.clone();
        async move {
            sqlx::query(
                "SELECT id, lease_owner FROM missions WHERE status = 'running' \
                 AND name LIKE 'spin-%' ORDER BY started_at DESC LIMIT 1",
            )
            .fetch_optional(&db)
            .await
            .unwrap()
            .map(|r| (r.get::<i64, _>(0), r.get::<String, _>(1)))
        }
    })
    .await;
    let follower = replicas
        .iter()
        .find(|r| r.id != runner)
        .expect("a replica that does not run it");
    let mut stream = follower.client.events(watched).await.unwrap();
    let mut nodes = 0usize;
    let mut result = None;
    let streamed = tokio::time::timeout(Duration::from_secs(120), async {
        while let Some(ev) = stream.next().await {
            match ev.unwrap() {
                MissionEvent::Node(_) => nodes += 1,
                MissionEvent::Result(r) => result = Some(r),
                MissionEvent::End => break,
                _ => {}
            }
        }
    })
    .await;
    assert!(
        streamed.is_ok(),
        "the stream of mission {watched} did not end"
    );
    let result = result.expect("the stream ends with the result");
    assert_eq!(result.id, watched);
    assert_eq!(
        result.status,
        mdle_wire::api::MissionStatus::Succeeded,
        "{:?}",
        result.message
    );
    assert!(
        nodes > 0 && nodes <= result.events.len(),
        "{nodes} node events streamed from the replica that does not run it, {} stored",
        result.events.len()
    );

    // Kill C while it runs missions (it took long ones first).
    let on_c: Vec<i64> = until(
        "replica C running a mission",
        Duration::from_secs(60),
        || {
            let (db, c) = (db.clone(), replicas[2].id.clone());
            async move {
                let ids: Vec<i64> = sqlx::query_scalar(
                    "SELECT id FROM missions WHERE status = 'running' AND lease_owner = $1",
                )
                .bind(c)
                .fetch_all(&db)
                .await
                .unwrap();
                (!ids.is_empty()).then_some(ids)
            }
        },
    )
    .await;
    replicas[2].child.kill().unwrap(); // SIGKILL
    let _ = replicas[2].child.wait();
    let killed_at = Instant::now();

    until("every mission ended", Duration::from_secs(300), || {
        let db = db.clone();
        async move {
            let open: i64 = sqlx::query_scalar(
                "SELECT COUNT(*) FROM missions WHERE status IN ('queued', 'running')",
            )
            .fetch_one(&db)
            .await
            .unwrap();
            (open == 0).then_some(())
        }
    })
    .await;
    assert!(
        killed_at.elapsed() >= Duration::from_secs(1),
        "C's missions waited for its lease to expire"
    );

    // Every mission ended, succeeded, and ran once, but those C was running:
    // those ran twice, the second time on A or B.
    let rows = sqlx::query("SELECT id, status, attempts, lease_owner FROM missions ORDER BY id")
        .fetch_all(&db)
        .await
        .unwrap();
    assert_eq!(rows.len(), 300);
    let mut reruns = Vec::new();
    for r in &rows {
        let (id, status, attempts): (i64, String, i64) = (r.get(0), r.get(1), r.get(2));
        let owner: Option<String> = r.get(3);
        assert_eq!(status, "succeeded", "mission {id}");
        assert!(
            (1..=2).contains(&attempts),
            "mission {id}: {attempts} attempts"
        );
        if attempts == 2 {
            reruns.push(id);
            assert_ne!(
                owner.as_deref(),
                Some(replicas[2].id.as_str()),
                "mission {id} ended on a live replica"
            );
        }
    }
    for id in &on_c {
        assert!(
            reruns.contains(id),
            "mission {id} was running on C when it was killed: {reruns:?}"
        );
    }
    assert!(reruns.len() <= 2, "C has two workers: {reruns:?}");

    // The bank: each program once; times_seen equals its promotions; each
    // short mission's decisions logged once (by the run that stored its end).
    let log = sqlx::query("SELECT mission_id, entry_id, reason FROM bank_log")
        .fetch_all(&db)
        .await
        .unwrap();
    let mut per_mission: HashMap<i64, usize> = HashMap::new();
    let mut per_entry: HashMap<i64, i64> = HashMap::new();
    for r in &log {
        let (m, e, reason): (i64, Option<i64>, String) = (r.get(0), r.get(1), r.get(2));
        assert!(!long_ids.contains(&m), "long missions have the bank off");
        *per_mission.entry(m).or_default() += 1;
        assert!(
            ["promoted", "duplicate", "near_duplicate"].contains(&reason.as_str()),
            "mission {m}: {reason}"
        );
        *per_entry.entry(e.expect("an entry")).or_default() += 1;
    }
    assert_eq!(per_mission.len(), PROGRAMS * PER_PROGRAM);
    // A one-behavior plan promotes its behavior and its partial plan.
    assert!(per_mission.values().all(|&n| n == 2), "{per_mission:?}");
    let entries = sqlx::query("SELECT id, times_seen FROM bank_entries")
        .fetch_all(&db)
        .await
        .unwrap();
    assert_eq!(
        entries.len(),
        PROGRAMS * 2,
        "each program's behavior and plan once"
    );
    for e in &entries {
        let (id, seen): (i64, i64) = (e.get(0), e.get(1));
        assert_eq!(seen, PER_PROGRAM as i64, "entry {id}");
        assert_eq!(
            per_entry.get(&id),
            Some(&seen),
            "entry {id}: times_seen = its promotions"
        );
    }
    let bank = replicas[0].client.bank(&Default::default()).await.unwrap();
    assert_eq!(bank.items.len(), PROGRAMS * 2);

    // Cancel and the live CIV sent to the replica that does not run the
    // mission reach the one that does.
    let cancel_me = replicas[0]
        .client
        .submit(&long(100), false, None)
        .await
        .unwrap()
        .id();
    let civ_me = replicas[0]
        .client
        .submit(&long(101), false, None)
        .await
        .unwrap()
        .id();
    let owners: Vec<String> = until("both running", Duration::from_secs(60), || {
        let db = db.clone();
        async move {
            let rows: Vec<String> = sqlx::query_scalar(
                "SELECT lease_owner FROM missions WHERE id IN ($1, $2) AND status = 'running' ORDER BY id",
            )
            .bind(cancel_me)
            .bind(civ_me)
            .fetch_all(&db)
            .await
            .unwrap();
            (rows.len() == 2).then_some(rows)
        }
    })
    .await;
    let other = |owner: &str| {
        replicas[..2]
            .iter()
            .find(|r| r.id != owner)
            .map(|r| r.client.clone())
            .expect("the other live replica")
    };
    let answer = other(&owners[0]).cancel(cancel_me).await.unwrap();
    assert_eq!(answer.status, mdle_wire::api::CancelState::Cancelling);
    other(&owners[1])
        .civ(civ_me, "spinning", false)
        .await
        .unwrap();
    for (id, want) in [(cancel_me, "cancelled"), (civ_me, "succeeded")] {
        until("the mission's end", Duration::from_secs(60), || {
            let db = db.clone();
            async move {
                let s: String = sqlx::query_scalar("SELECT status FROM missions WHERE id = $1")
                    .bind(id)
                    .fetch_one(&db)
                    .await
                    .unwrap();
                (s != "running" && s != "queued").then_some(())
            }
        })
        .await;
        let r = replicas[0].client.mission(id).await.unwrap();
        assert_eq!(r.status.as_str(), want, "mission {id}: {:?}", r.message);
        assert!(
            r.final_time < 400.0,
            "mission {id} stopped early: {}",
            r.final_time
        );
    }

    db.close().await;
}

/// A PostgreSQL server that goes away under a running replica: `/healthz`
/// and a submission answer 503 `database_unavailable` (nothing is accepted
/// that is not stored), and once the server is back the replica serves and
/// runs missions again without a restart. Uses a cluster of its own
/// (`.ci/postgres.sh`), since it stops it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replica_says_when_its_database_is_gone_and_recovers() {
    if server().is_none() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("mdle-pg-down-{}", std::process::id()));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../.ci/postgres.sh");
    let out = Command::new("bash").arg(script).arg(&dir).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cluster = String::from_utf8_lossy(&out.stdout)
        .lines()
        .last()
        .unwrap()
        .to_string();
    let url = cluster.replace("/postgres", "/down");
    let pg = |what: &str| {
        let s = Command::new("bash").arg(dir.join(what)).output().unwrap();
        assert!(
            s.status.success(),
            "{what}: {}",
            String::from_utf8_lossy(&s.stderr)
        );
    };
    let (child, client) = spawn(&url);
    let mut replica = Replica {
        child,
        client,
        id: String::new(),
    };
    let h = until("/healthz", Duration::from_secs(60), || {
        let c = replica.client.clone();
        async move { c.health().await.ok() }
    })
    .await;
    replica.id = h.replica;
    let first = replica
        .client
        .submit(&short(1, 0), true, None)
        .await
        .unwrap();
    assert!(matches!(first, mdle_client::client::Submitted::Finished(_)));

    pg("stop.sh");
    let base = replica.client.base().to_string();
    let http = reqwest::Client::new();
    let health = http.get(format!("{base}/healthz")).send().await.unwrap();
    assert_eq!(health.status().as_u16(), 503);
    let body: serde_json::Value = health.json().await.unwrap();
    assert_eq!(body["error"]["code"], "database_unavailable", "{body}");
    let refused = http
        .post(format!("{base}/v1/missions"))
        .json(&short(2, 0))
        .send()
        .await
        .unwrap();
    assert_eq!(refused.status().as_u16(), 503, "{:?}", refused.text().await);

    pg("start.sh");
    until("/healthz again", Duration::from_secs(60), || {
        let c = replica.client.clone();
        async move { c.health().await.ok() }
    })
    .await;
    let again = replica
        .client
        .submit(&short(3, 0), true, None)
        .await
        .unwrap();
    assert!(matches!(again, mdle_client::client::Submitted::Finished(_)));
    drop(replica);
    pg("stop.sh");
    let _ = std::fs::remove_dir_all(&dir);
}
