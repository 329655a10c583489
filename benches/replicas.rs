//! Replicas benchmark (not a timed test): missions per second and bank
//! reads per second with one `mdle-server` on SQLite, one on PostgreSQL and
//! three on one PostgreSQL database (docs/limits.md, "Many replicas").
//!
//! Run: `cargo bench --bench replicas [-- --missions N --reads N]`. The
//! release `mdle-server` runs in its own processes (default workers: one per
//! core each); without `MDLE_BENCH_POSTGRES` (`postgres://user@host:port`) a
//! throwaway cluster is started with `.ci/postgres.sh` (fsync off: a test
//! cluster, so commits cost no disk flush). Every replica, PostgreSQL and
//! the load generator share this machine's cores: on 2 cores three replicas
//! cannot simulate faster than one; the figures say what the shared queue
//! and the shared bank cost, not what more machines would give.
//!
//! - missions/s: `N` small missions (bank on, 10 distinct programs) submitted
//!   by 32 clients spread round-robin over the replicas, from the first
//!   submission until the last one ended;
//! - bank reads/s: `GET /v1/bank/{id}` by 32 clients over the replicas' entries.

mod common;

use common::fixtures::{east_mission as short, free_port};
use common::server_binary;
use mdle_client::Client;
use mdle_wire::api::MissionStatus;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const CLIENTS: usize = 32;

struct Replicas {
    children: Vec<Child>,
    clients: Vec<Client>,
}

impl Replicas {
    async fn start(exe: &std::path::Path, url: &str, n: usize) -> Replicas {
        let mut children = Vec::new();
        let mut clients = Vec::new();
        for _ in 0..n {
            let port = free_port();
            children.push(
                Command::new(exe)
                    .args(["serve", "--listen", &format!("127.0.0.1:{port}")])
                    .args(["--database", url, "--queue", "4096"])
                    .env("RUST_LOG", "warn")
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .expect("start mdle-server"),
            );
            clients.push(Client::new(format!("http://127.0.0.1:{port}")));
        }
        for c in &clients {
            let end = Instant::now() + Duration::from_secs(60);
            while c.health().await.is_err() {
                assert!(Instant::now() < end, "a replica did not start");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
        Replicas { children, clients }
    }

    fn stop(mut self) {
        for c in &mut self.children {
            let _ = Command::new("kill").arg(c.id().to_string()).status();
            let _ = c.wait();
        }
    }
}

/// Runs `total` calls of `f` over 32 clients; returns (ok, elapsed, sorted latencies).
async fn load<F, Fut>(total: usize, f: F) -> (usize, Duration, Vec<Duration>)
where
    F: Fn(usize) -> Fut + Send + Sync + 'static,
    Fut: std::future::Future<Output = bool> + Send,
{
    let f = Arc::new(f);
    let next = Arc::new(AtomicUsize::new(0));
    let start = Instant::now();
    let tasks: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let (f, next) = (f.clone(), next.clone());
            tokio::spawn(async move {
                let mut lat = Vec::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        return lat;
                    }
                    let t = Instant::now();
                    if f(i).await {
                        lat.push(t.elapsed());
                    }
                }
            })
        })
        .collect();
    let mut lat = Vec::new();
    for t in tasks {
        lat.extend(t.await.expect("client task"));
    }
    lat.sort();
    (lat.len(), start.elapsed(), lat)
}

fn p99(lat: &[Duration]) -> f64 {
    if lat.is_empty() {
        return 0.0;
    }
    lat[((lat.len() as f64 - 1.0) * 0.99).round() as usize].as_secs_f64() * 1e3
}

async fn scenario(
    label: &str,
    exe: &std::path::Path,
    url: &str,
    n: usize,
    missions: usize,
    reads: usize,
) {
    let r = Replicas::start(exe, url, n).await;
    let clients = Arc::new(r.clients.clone());
    let cs = clients.clone();
    let t0 = Instant::now();
    let (submitted, _, submit_lat) = load(missions, move |i| {
        let c = cs[i % cs.len()].clone();
        async move { c.submit(&short(i % 10 + 1, i), false, None).await.is_ok() }
    })
    .await;
    // Until none is queued or running (the store's count is the database's).
    let end = Instant::now() + Duration::from_secs(600);
    loop {
        let mut open = 0;
        for s in [MissionStatus::Queued, MissionStatus::Running] {
            open += clients[0]
                .missions(Some(s), Some(1), None)
                .await
                .map(|p| p.items.len())
                .unwrap_or(1);
        }
        if open == 0 || Instant::now() > end {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let ran = t0.elapsed();
    let ids: Vec<i64> = clients[0]
        .bank(&Default::default())
        .await
        .map(|p| p.items.iter().map(|e| e.id).collect())
        .unwrap_or_default();
    let ids = Arc::new(ids);
    let (cs, is) = (clients.clone(), ids.clone());
    let (ok, elapsed, lat) = load(reads, move |i| {
        let c = cs[i % cs.len()].clone();
        let id = is[i % is.len().max(1)];
        async move { c.bank_entry(id).await.is_ok() }
    })
    .await;
    println!(
        "| {label} | {n} | {:.0} | {:.2} | {:.0} | {:.2} |",
        submitted as f64 / ran.as_secs_f64(),
        p99(&submit_lat),
        ok as f64 / elapsed.as_secs_f64(),
        p99(&lat),
    );
    r.stop();
}

fn arg(args: &[String], name: &str, default: usize) -> usize {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let missions = arg(&args, "--missions", 2000);
    let reads = arg(&args, "--reads", 50_000);
    let exe = server_binary();
    let mut cluster = None;
    let server = match std::env::var("MDLE_BENCH_POSTGRES") {
        Ok(s) if !s.is_empty() => s.trim_end_matches('/').to_string(),
        _ => {
            let dir = std::env::temp_dir().join(format!("mdle-bench-pg-{}", std::process::id()));
            let out = Command::new("bash")
                .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/.ci/postgres.sh"))
                .arg(&dir)
                .output()
                .expect("run .ci/postgres.sh");
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let url = String::from_utf8_lossy(&out.stdout)
                .lines()
                .last()
                .unwrap_or("")
                .to_string();
            cluster = Some(dir);
            url.trim_end_matches("/postgres").to_string()
        }
    };
    println!(
        "command: cargo bench --bench replicas -- --missions {missions} --reads {reads}; {} cores",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0)
    );
    println!("| database | replicas | missions/s (submitted to ended) | submit p99 ms | bank reads/s | read p99 ms |");
    println!("|---|---|---|---|---|---|");
    let file = std::env::temp_dir().join(format!("mdle-bench-{}.db", std::process::id()));
    scenario(
        "SQLite file",
        &exe,
        &format!("sqlite://{}", file.display()),
        1,
        missions,
        reads,
    )
    .await;
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", file.display()));
    }
    let pid = std::process::id();
    scenario(
        "PostgreSQL",
        &exe,
        &format!("{server}/bench1_{pid}"),
        1,
        missions,
        reads,
    )
    .await;
    scenario(
        "PostgreSQL",
        &exe,
        &format!("{server}/bench3_{pid}"),
        3,
        missions,
        reads,
    )
    .await;
    if let Some(dir) = cluster {
        let _ = Command::new("bash").arg(dir.join("stop.sh")).status();
        let _ = std::fs::remove_dir_all(dir);
    }
}
