//! The reliability suite (README.md, "Reliability and benchmarks"; its
//! figures in docs/benchmarks.md): the release or debug
//! `mdle-server` binary in its own process, driven through `mdle_client`,
//! under the faults of docs/limits.md ("Faults"): kill -9 during concurrent
//! submissions, a crash mid-run three times, SIGTERM with requests in
//! flight, a full disk during a run (on a 20 MB tmpfs; skipped with a
//! message where mounting is not allowed, failing instead with
//! `MDLE_REQUIRE_TMPFS=1`, as in CI), slow and idle clients.
//!
//! Every wait is bounded; no assertion is on a duration (the suite prints
//! what it measured). `cargo test -p mdle-server --test reliability -- --nocapture`.

mod common;

use common::fixtures::{free_port, spin_mission};
use mdle_client::Client;
use mdle_wire::api::{CancelState, MissionStatus};
use mdle_wire::doc::MissionDoc;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A server process and the lines it wrote to stderr.
struct Server {
    child: Child,
    addr: String,
    log: Arc<Mutex<Vec<String>>>,
}

impl Server {
    /// Starts `mdle-server serve` on a free port with `db` and extra flags;
    /// waits (at most 30 s) for `/healthz`.
    fn start(db: &str, args: &[&str]) -> Server {
        let port = free_port();
        let addr = format!("127.0.0.1:{port}");
        let mut child = Command::new(env!("CARGO_BIN_EXE_mdle-server"))
            .arg("serve")
            .args(["--listen", &addr, "--database", db])
            .args(args)
            .env("RUST_LOG", "info,sqlx=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn mdle-server");
        let log = Arc::new(Mutex::new(Vec::new()));
        let stderr = child.stderr.take().unwrap();
        let sink = log.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        let s = Server { child, addr, log };
        for _ in 0..300 {
            if TcpStream::connect(&s.addr).is_ok() {
                return s;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("the server did not listen: {:?}", s.log.lock().unwrap());
    }

    fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    fn client(&self) -> Client {
        Client::new(self.url())
    }

    fn kill9(mut self) {
        let _ = self.child.kill(); // SIGKILL
        let _ = self.child.wait();
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn log_text(&self) -> String {
        self.log.lock().unwrap().join("\n")
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let p = std::env::temp_dir().join(format!("mdle-rel-{tag}-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

fn small_mission(i: usize) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": format!("small-{i}"),
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle",
                     "atoms": [{"name": "forward", "u": [1, 0], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "forward"}]}],
        "dt": 0.01,
        "max_time": 10,
        "bank": "off"
    }))
    .unwrap()
}

/// Polls until the mission has `want` status (at most `within`).
async fn wait_status(c: &Client, id: i64, within: Duration, want: fn(MissionStatus) -> bool) {
    let until = Instant::now() + within;
    loop {
        let r = c
            .mission_with(id, &[])
            .await
            .expect("reads work throughout");
        if want(r.status) {
            return;
        }
        assert!(
            Instant::now() < until,
            "mission {id} still {:?} after {within:?}: {:?}",
            r.status,
            r.message
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn integrity_ok(path: &Path) {
    use sqlx::ConnectOptions;
    let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(path)
        .read_only(true)
        .connect()
        .await
        .unwrap();
    let r: String = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(&mut conn)
        .await
        .unwrap();
    assert_eq!(r, "ok");
}

/// 3 rounds: 8 clients submit without pause, the server is killed with
/// SIGKILL after a few hundred ms, restarted on the same file. Every
/// acknowledged (202) mission is there, none stays queued or running once
/// the last start ran them, and SQLite's integrity check passes.
#[test]
fn kill_9_during_concurrent_submissions_loses_no_acknowledged_mission() {
    let dir = temp_dir("kill9");
    let db_path = dir.join("m.db");
    let db = format!("sqlite://{}", db_path.display());
    let rt = runtime();
    let mut acked: Vec<i64> = Vec::new();
    let rounds = 3;
    for round in 0..rounds {
        let server = Server::start(&db, &["--workers", "2", "--queue", "4096"]);
        let url = server.url();
        let ids = rt.block_on(async {
            let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
            let mut tasks = Vec::new();
            for k in 0..8 {
                let c = Client::new(url.clone());
                let stop = stop.clone();
                tasks.push(tokio::spawn(async move {
                    let mut ids = Vec::new();
                    let mut i = 0;
                    // Bounded: stops at the kill (errors) or after 2000 tries.
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) && i < 2000 {
                        i += 1;
                        match c.submit(&small_mission(k * 10_000 + i), false, None).await {
                            Ok(s) => ids.push(s.id()),
                            Err(_) => break,
                        }
                    }
                    ids
                }));
            }
            tokio::time::sleep(Duration::from_millis(300 + 200 * round as u64)).await;
            // Kill while they submit.
            let pid = server.pid();
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            let mut ids = Vec::new();
            for t in tasks {
                ids.extend(t.await.unwrap());
            }
            ids
        });
        server.kill9();
        println!(
            "round {round}: {} missions acknowledged before the kill",
            ids.len()
        );
        acked.extend(ids);
    }
    let server = Server::start(&db, &["--workers", "2", "--queue", "4096"]);
    let c = server.client();
    rt.block_on(async {
        // Every acknowledged mission is there and ends (the small ones take ms).
        for id in &acked {
            wait_status(&c, *id, Duration::from_secs(120), |s| s.is_final()).await;
        }
        for s in [MissionStatus::Queued, MissionStatus::Running] {
            let p = c.missions(Some(s), Some(1), None).await.unwrap();
            assert!(p.items.is_empty(), "a mission stayed {s:?}");
        }
    });
    drop(server);
    rt.block_on(integrity_ok(&db_path));
    println!(
        "kill -9: {} acknowledged missions over {rounds} rounds, 0 lost, 0 stuck, integrity ok",
        acked.len()
    );
    assert!(!acked.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A mission whose server crashes (SIGKILL) while it runs, three times, ends
/// `failed` at the fourth start, and that switch is logged as a warning.
#[test]
fn a_mission_crashed_three_times_ends_failed_and_is_logged() {
    let dir = temp_dir("crash3");
    let db = format!("sqlite://{}", dir.join("m.db").display());
    let rt = runtime();
    let mut id = 0;
    for round in 0..3 {
        let server = Server::start(&db, &["--workers", "1"]);
        let c = server.client();
        rt.block_on(async {
            if round == 0 {
                id = c
                    .submit(&spin_mission("spin", 1000.0), false, None)
                    .await
                    .unwrap()
                    .id();
            }
            wait_status(&c, id, Duration::from_secs(60), |s| {
                s == MissionStatus::Running
            })
            .await;
        });
        server.kill9();
    }
    let server = Server::start(&db, &["--workers", "1"]);
    let c = server.client();
    let r = rt.block_on(async {
        wait_status(&c, id, Duration::from_secs(30), |s| s.is_final()).await;
        c.mission_with(id, &[]).await.unwrap()
    });
    assert_eq!(r.status, MissionStatus::Failed);
    assert!(
        r.message.as_deref().unwrap_or("").contains("3 times"),
        "{:?}",
        r.message
    );
    std::thread::sleep(Duration::from_millis(200));
    let log = server.log_text();
    assert!(
        log.lines().any(|l| l.contains("WARN")
            && l.contains("marked failed")
            && l.contains(&format!("mission={id}"))),
        "the switch to failed is logged:\n{log}"
    );
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM while a `?wait=true` submission waits and an event stream
/// follows a running mission: both get an answer (the wait a 202 with the
/// mission still running, the stream a `shutdown` event), the process exits
/// 0, and the next start runs the mission to its end.
#[test]
fn sigterm_with_requests_in_flight_answers_them_and_exits_cleanly() {
    let dir = temp_dir("sigterm");
    let db = format!("sqlite://{}", dir.join("m.db").display());
    let rt = runtime();
    let mut server = Server::start(&db, &["--workers", "1"]);
    let c = server.client();
    let url = server.url();
    let pid = server.pid();
    let (id, waited, streamed) = rt.block_on(async {
        let id = c
            .submit(&spin_mission("spin", 300.0), false, None)
            .await
            .unwrap()
            .id();
        wait_status(&c, id, Duration::from_secs(60), |s| {
            s == MissionStatus::Running
        })
        .await;
        let waiter = {
            let c = Client::new(url.clone());
            tokio::spawn(async move { c.submit(&small_mission(1), true, None).await })
        };
        let stream = {
            let c = Client::new(url.clone());
            tokio::spawn(async move {
                use futures::StreamExt;
                let mut s = c.events(id).await.unwrap();
                let mut last = None;
                // Bounded by the stream's end (shutdown) or 10 000 events.
                for _ in 0..10_000 {
                    match s.next().await {
                        Some(Ok(e)) => last = Some(e),
                        _ => break,
                    }
                }
                last
            })
        };
        tokio::time::sleep(Duration::from_millis(300)).await;
        let _ = Command::new("kill")
            .args(["-TERM", &pid.to_string()])
            .status();
        let waited = tokio::time::timeout(Duration::from_secs(40), waiter).await;
        let streamed = tokio::time::timeout(Duration::from_secs(40), stream).await;
        (id, waited, streamed)
    });
    let waited = waited.expect("the waiting request was answered").unwrap();
    match waited {
        Ok(s) => assert!(!s.status().is_final() || s.status() == MissionStatus::Succeeded),
        Err(e) => assert_eq!(e.status(), Some(503), "{e}"),
    }
    let last = streamed.expect("the stream ended").unwrap();
    assert!(
        matches!(last, Some(mdle_client::client::MissionEvent::Shutdown(_))),
        "the stream's last event is `shutdown`: {last:?}"
    );
    let until = Instant::now() + Duration::from_secs(40);
    let status = loop {
        if let Some(s) = server.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < until,
            "the server did not exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "exit status {status:?}");
    drop(server);
    let server = Server::start(&db, &["--workers", "1"]);
    let c = server.client();
    rt.block_on(async {
        wait_status(&c, id, Duration::from_secs(120), |s| s.is_final()).await;
        let r = c.mission_with(id, &[]).await.unwrap();
        assert_eq!(r.status, MissionStatus::Succeeded, "{:?}", r.message);
    });
}

// ---------------------------------------------------------------------------
// Disk full
// ---------------------------------------------------------------------------

/// A 20 MB tmpfs, unmounted on drop; `None` (with a message) where mounting
/// is not allowed, unless `MDLE_REQUIRE_TMPFS=1` (set by `.ci/test`): then
/// the test fails instead of skipping, like the PostgreSQL and browser tests.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(tag: &str) -> Option<Tmpfs> {
        let dir = temp_dir(tag);
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=20m", "tmpfs"])
            .arg(&dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            Some(Tmpfs(dir))
        } else {
            assert!(
                std::env::var("MDLE_REQUIRE_TMPFS").as_deref() != Ok("1"),
                "MDLE_REQUIRE_TMPFS=1 but a tmpfs cannot be mounted on {} (needs root or CAP_SYS_ADMIN)",
                dir.display()
            );
            eprintln!(
                "SKIPPED: cannot mount a tmpfs on {} (needs root or CAP_SYS_ADMIN); the disk-full test did not run",
                dir.display()
            );
            None
        }
    }

    /// Fills the file system with one file until ENOSPC; returns its path.
    fn fill(&self) -> PathBuf {
        let p = self.0.join("filler");
        let mut f = std::fs::File::create(&p).unwrap();
        let block = vec![0u8; 64 * 1024];
        // Bounded: 20 MB / 64 KiB = 320 blocks at most, with room.
        for _ in 0..10_000 {
            if f.write_all(&block).is_err() {
                break;
            }
        }
        let _ = f.sync_all();
        p
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A world of `n` circles: a large document, so that storing it needs new pages.
fn big_world_mission(n: usize) -> MissionDoc {
    let obstacles: Vec<_> = (0..n)
        .map(|i| serde_json::json!({"type": "circle", "center": [1000.0 + i as f64 * 3.0, 1000.5], "radius": 1.0}))
        .collect();
    let mut m = serde_json::to_value(small_mission(0)).unwrap();
    m["world"] = serde_json::json!({"name": "many", "obstacles": obstacles});
    serde_json::from_value(m).unwrap()
}

async fn metric(c: &Client, name: &str) -> f64 {
    let text = c
        .raw(reqwest::Method::GET, "/metrics", None, Vec::new())
        .await
        .unwrap()
        .body;
    String::from_utf8_lossy(&text)
        .lines()
        .find_map(|l| {
            l.strip_prefix(&format!("{name} "))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0.0)
}

/// The disk fills while a mission runs: its end cannot be stored, it is
/// retried (the mission stays `running` with a live worker, reads keep
/// working, a submission answers 507 `storage_full`); once the disk has room
/// again the mission ends `succeeded` with its result. A second mission's
/// cancel during the same fault answers `cancelling` and it ends `cancelled`.
#[test]
fn disk_full_during_a_run_recovers_when_space_is_back() {
    let Some(fs) = Tmpfs::mount("diskfull") else {
        return;
    };
    let db = format!("sqlite://{}", fs.0.join("m.db").display());
    let server = Server::start(&db, &["--workers", "2", "--finish-retry", "60"]);
    let c = server.client();
    let rt = runtime();
    rt.block_on(async {
        let a = c
            .submit(&spin_mission("spin", 60.0), false, None)
            .await
            .unwrap()
            .id();
        let b = c
            .submit(&spin_mission("spin", 60.0), false, None)
            .await
            .unwrap()
            .id();
        wait_status(&c, a, Duration::from_secs(60), |s| {
            s == MissionStatus::Running
        })
        .await;
        wait_status(&c, b, Duration::from_secs(60), |s| {
            s == MissionStatus::Running
        })
        .await;
        let filler = fs.fill();
        // Both ends fail to be stored and are retried.
        let until = Instant::now() + Duration::from_secs(120);
        while metric(&c, "mdle_finish_retries_total").await < 2.0 {
            assert!(Instant::now() < until, "no failed write was retried");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        // Reads work; the missions are running (a live worker retries).
        let r = c.mission_with(a, &[]).await.unwrap();
        assert_eq!(r.status, MissionStatus::Running);
        // A write answers 507 with a code.
        let e = c
            .submit(&big_world_mission(3000), false, None)
            .await
            .unwrap_err();
        assert_eq!(e.status(), Some(507), "{e}");
        assert_eq!(e.code(), Some("storage_full"));
        // Cancel acts: it says what happens.
        let answer = c.cancel(b).await.unwrap();
        assert_eq!(answer.status, CancelState::Cancelling);
        std::fs::remove_file(&filler).unwrap();
        wait_status(&c, a, Duration::from_secs(60), |s| s.is_final()).await;
        wait_status(&c, b, Duration::from_secs(60), |s| s.is_final()).await;
        let ra = c.mission(a).await.unwrap();
        assert_eq!(ra.status, MissionStatus::Succeeded, "{:?}", ra.message);
        assert!(!ra.trajectory.is_empty(), "the result was stored");
        let rb = c.mission_with(b, &[]).await.unwrap();
        assert_eq!(rb.status, MissionStatus::Cancelled, "{:?}", rb.message);
        let s = c.submit(&small_mission(2), true, None).await.unwrap();
        assert_eq!(s.status(), MissionStatus::Succeeded);
    });
    let log = server.log_text();
    assert!(log.contains("retrying"), "the retries are logged:\n{log}");
}

/// The disk stays full past the retry budget: the mission is not left
/// `running`: once space is back (the sweeper's next write) it is `failed`,
/// saying its result could not be stored.
#[test]
fn disk_full_past_the_retry_budget_ends_failed_not_running() {
    let Some(fs) = Tmpfs::mount("diskfull2") else {
        return;
    };
    let db = format!("sqlite://{}", fs.0.join("m.db").display());
    let server = Server::start(&db, &["--workers", "1", "--finish-retry", "1"]);
    let c = server.client();
    let rt = runtime();
    rt.block_on(async {
        let a = c
            .submit(&spin_mission("spin", 30.0), false, None)
            .await
            .unwrap()
            .id();
        wait_status(&c, a, Duration::from_secs(60), |s| {
            s == MissionStatus::Running
        })
        .await;
        let filler = fs.fill();
        // Both budgets (the end as it is, then a small failed end) run out.
        let until = Instant::now() + Duration::from_secs(120);
        while !server.log_text().contains("giving up storing the end") {
            assert!(
                Instant::now() < until,
                "the worker never gave up: {:?}\n{}",
                c.mission_with(a, &[]).await.map(|r| (r.status, r.message)),
                server.log_text()
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        std::fs::remove_file(&filler).unwrap();
        wait_status(&c, a, Duration::from_secs(30), |s| s.is_final()).await;
        let r = c.mission_with(a, &[]).await.unwrap();
        assert_eq!(r.status, MissionStatus::Failed);
        assert!(
            r.message
                .as_deref()
                .unwrap_or("")
                .contains("could not be stored"),
            "{:?}",
            r.message
        );
    });
}

// ---------------------------------------------------------------------------
// Slow and idle clients
// ---------------------------------------------------------------------------

/// Whether the server closed `s` within `within` (a read returns 0 or fails).
fn closed_within(s: &mut TcpStream, within: Duration) -> bool {
    s.set_read_timeout(Some(within)).unwrap();
    let mut buf = [0u8; 4096];
    let until = Instant::now() + within;
    // Bounded by `within`: a 408/400 answer may come before the close.
    while Instant::now() < until {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                return false
            }
            Err(_) => return true,
        }
    }
    false
}

/// 60 connections send their headers one byte every 200 ms and 30 say
/// nothing: with a 1 s header timeout all are closed within a few seconds
/// while `/healthz` keeps answering. With a 1 s idle timeout and a long
/// header timeout, a silent connection is closed by the idle timeout. A
/// body that stalls gets 408 `body_timeout`. Over the connection cap a
/// connection gets 503 `too_many_connections`.
#[test]
fn slow_and_idle_clients_are_closed_and_the_cap_holds() {
    let db = "sqlite::memory:";
    let server = Server::start(
        db,
        &[
            "--header-timeout",
            "1",
            "--idle-timeout",
            "30",
            "--body-timeout",
            "1",
            "--max-connections",
            "200",
        ],
    );
    let started = Instant::now();
    let mut slow: Vec<TcpStream> = (0..60)
        .map(|_| TcpStream::connect(&server.addr).unwrap())
        .collect();
    let mut idle: Vec<TcpStream> = (0..30)
        .map(|_| TcpStream::connect(&server.addr).unwrap())
        .collect();
    let request = b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: aaaaaaaaaaaaaaaaaaaa\r\n\r\n";
    // Drip the head for up to 3 s (15 bytes); a write error means closed.
    let mut open = vec![true; slow.len()];
    for (i, byte) in request.iter().take(15).enumerate() {
        for (s, o) in slow.iter_mut().zip(open.iter_mut()) {
            if *o && s.write_all(&[*byte]).is_err() {
                *o = false;
            }
        }
        if i == 2 {
            // Meanwhile the service answers.
            let rt = runtime();
            let h = rt.block_on(server.client().health()).unwrap();
            assert_eq!(h.database, "ok");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let slow_closed = slow
        .iter_mut()
        .map(|s| closed_within(s, Duration::from_secs(3)))
        .filter(|c| *c)
        .count();
    let idle_closed = idle
        .iter_mut()
        .map(|s| closed_within(s, Duration::from_secs(3)))
        .filter(|c| *c)
        .count();
    println!(
        "slow clients: {slow_closed}/60 slow and {idle_closed}/30 idle connections closed within {:.1} s (header timeout 1 s)",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(slow_closed, 60);
    assert_eq!(idle_closed, 30);

    // A stalled body: 408 body_timeout.
    let mut s = TcpStream::connect(&server.addr).unwrap();
    s.write_all(b"POST /v1/worlds HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"name\":")
        .unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut answer = String::new();
    let _ = s.read_to_string(&mut answer);
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    assert!(answer.contains("body_timeout"), "{answer}");
    drop(server);

    // The idle timeout alone.
    let server = Server::start(db, &["--header-timeout", "60", "--idle-timeout", "1"]);
    let mut s = TcpStream::connect(&server.addr).unwrap();
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "idle connection closed"
    );
    drop(server);

    // The cap: 5 connections held, the 6th refused with a JSON 503.
    let server = Server::start(db, &["--max-connections", "5", "--header-timeout", "30"]);
    // The start-up probe's connection must be gone before the 5 are counted.
    let rt = runtime();
    rt.block_on(server.client().health()).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let held: Vec<TcpStream> = (0..5)
        .map(|_| TcpStream::connect(&server.addr).unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut s = TcpStream::connect(&server.addr).unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut answer = String::new();
    let _ = s.read_to_string(&mut answer);
    assert!(answer.starts_with("HTTP/1.1 503"), "{answer}");
    assert!(answer.contains("too_many_connections"), "{answer}");
    assert!(
        answer.to_ascii_lowercase().contains("retry-after: 1"),
        "{answer}"
    );
    drop(held);
    // Once they are gone, /healthz answers again.
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        if rt.block_on(server.client().health()).is_ok() {
            break;
        }
        assert!(
            Instant::now() < until,
            "healthz never answered after the cap freed"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

// ---------------------------------------------------------------------------
// Logs
// ---------------------------------------------------------------------------

/// `--log-format json`: every line is one JSON object; a request's access
/// line names its request id, method, route, status, latency and mission;
/// a full queue is logged as a warning, never an error; stderr is a pipe,
/// so there is no ANSI colour.
#[test]
fn json_logs_name_the_request_and_a_full_queue_is_a_warning() {
    let server = Server::start(
        "sqlite::memory:",
        &["--log-format", "json", "--workers", "1", "--queue", "1"],
    );
    let rt = runtime();
    let base = server.url();
    rt.block_on(async {
        let http = reqwest::Client::new();
        let body = serde_json::to_vec(&spin_mission("spin", 2000.0)).unwrap();
        let post = |rid: &'static str| {
            http.post(format!("{base}/v1/missions"))
                .header("content-type", "application/json")
                .header("x-request-id", rid)
                .body(body.clone())
                .send()
        };
        assert_eq!(post("rel-1").await.unwrap().status(), 202);
        let c = Client::new(base.clone());
        wait_status(&c, 1, Duration::from_secs(60), |s| {
            s == MissionStatus::Running
        })
        .await;
        assert_eq!(post("rel-2").await.unwrap().status(), 202);
        // The queue (capacity 1) is full now.
        let full = post("rel-3").await.unwrap();
        assert_eq!(full.status(), 503);
        let r = http
            .get(format!("{base}/v1/missions/1"))
            .header("x-request-id", "rel-4")
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        c.cancel(1).await.unwrap();
        c.cancel(2).await.unwrap();
    });
    std::thread::sleep(Duration::from_millis(300));
    let lines = server.log.lock().unwrap().clone();
    let mut parsed = Vec::new();
    for l in &lines {
        assert!(!l.contains('\u{1b}'), "ANSI escape in {l}");
        let v: serde_json::Value =
            serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"));
        parsed.push(v);
    }
    let access = |rid: &str| {
        parsed
            .iter()
            .find(|v| v["request_id"] == rid && v["target"] == "mdle::access")
            .unwrap_or_else(|| panic!("no access line for {rid}: {lines:#?}"))
            .clone()
    };
    let get = access("rel-4");
    assert_eq!(get["method"], "GET");
    assert_eq!(get["route"], "/v1/missions/{id}");
    assert_eq!(get["status"], 200);
    assert_eq!(get["mission"], 1);
    assert_eq!(get["level"], "INFO");
    assert!(get["latency_ms"].as_f64().is_some(), "{get}");
    let post = access("rel-1");
    assert_eq!(post["status"], 202);
    assert_eq!(post["mission"], 1, "the created mission is named");
    let full = access("rel-3");
    assert_eq!(full["status"], 503);
    assert_eq!(full["level"], "WARN");
    assert!(
        parsed.iter().all(|v| v["level"] != "ERROR"),
        "no error lines: {lines:#?}"
    );
}

// ---------------------------------------------------------------------------
// Bounded results
// ---------------------------------------------------------------------------

/// Peak resident memory of a process, KiB (Linux; `None` elsewhere).
fn peak_rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// A mission that ends 60 000 atoms (of 0.01 s): more events than a result
/// keeps, and more bytes than a stored result may hold.
fn chatty() -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "chatty",
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle",
                     "atoms": [{"name": "tick", "u": [1, 0.5], "xi": "true", "t": 0.01}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "ticking", "repeat": true, "t": 600, "atoms": [{"atom": "tick"}]}]}],
        "dt": 0.01,
        "max_time": 600,
        "bank": "append"
    }))
    .unwrap()
}

/// Four chatty missions: each stored result (the execution and its events)
/// is within `MAX_RESULT_BYTES` and says what it left out, none promotes
/// thousands of entries into a result, and sixteen concurrent reads of
/// them raise the server's peak memory by a bounded amount (printed).
#[test]
fn big_results_are_stored_bounded_and_read_back_within_a_memory_bound() {
    let dir = temp_dir("bounded");
    let db_path = dir.join("m.db");
    let db = format!("sqlite://{}", db_path.display());
    let server = Server::start(&db, &["--workers", "2"]);
    let rt = runtime();
    let ids: Vec<i64> = rt.block_on(async {
        let c = server.client();
        let mut ids = Vec::new();
        for _ in 0..4 {
            ids.push(c.submit(&chatty(), false, None).await.unwrap().id());
        }
        for id in &ids {
            wait_status(&c, *id, Duration::from_secs(300), |s| s.is_final()).await;
        }
        ids
    });
    let base_rss = peak_rss_kib(server.pid());
    let (max_bytes, log_inline) = rt.block_on(async {
        let c = server.client();
        let mut tasks = Vec::new();
        for k in 0..16 {
            let c = c.clone();
            let id = ids[k % ids.len()];
            tasks.push(tokio::spawn(async move { c.mission(id).await.unwrap() }));
        }
        let mut max_bytes = 0;
        let mut log_inline = 0;
        for t in tasks {
            let r = t.await.unwrap();
            assert_eq!(r.status, MissionStatus::Succeeded, "{:?}", r.message);
            let m = r.message.clone().unwrap_or_default();
            assert!(
                m.contains("events not stored") || m.contains("were not kept"),
                "{m}"
            );
            max_bytes = max_bytes.max(serde_json::to_vec(&r).unwrap().len());
            log_inline = log_inline.max(r.bank_log.len());
        }
        (max_bytes, log_inline)
    });
    let peak_rss = peak_rss_kib(server.pid());
    assert!(log_inline <= mdle_wire::limits::BANK_LOG_IN_RESULT as usize);
    drop(server);
    // What is stored, measured in the file.
    let stored: i64 = rt.block_on(async {
        use sqlx::ConnectOptions;
        let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(&db_path)
            .read_only(true)
            .connect()
            .await
            .unwrap();
        sqlx::query_scalar(
            "SELECT MAX(LENGTH(m.result) + (SELECT COALESCE(SUM(LENGTH(e.event) + 1), 0) \
             FROM mission_events e WHERE e.mission_id = m.id)) FROM missions m",
        )
        .fetch_one(&mut conn)
        .await
        .unwrap()
    });
    println!(
        "bounded results: largest stored result {:.2} MiB (bound {} MiB), largest answer {:.2} MiB, \
         16 concurrent reads: peak RSS {:?} MiB -> {:?} MiB",
        stored as f64 / 1048576.0,
        mdle_wire::limits::MAX_RESULT_BYTES >> 20,
        max_bytes as f64 / 1048576.0,
        base_rss.map(|k| k / 1024),
        peak_rss.map(|k| k / 1024)
    );
    assert!(
        stored as usize <= mdle_wire::limits::MAX_RESULT_BYTES,
        "{stored}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
