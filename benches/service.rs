//! Service benchmark (not a timed test): the real `mdle-server` binary (release
//! build, default logging) in its own process on a SQLite file in the temp
//! directory, driven through `mdle_client` by 32 concurrent clients from this
//! process. Both processes share the machine's cores: the figures include the
//! cost of the load generator.
//!
//! Run: `cargo bench --bench service` (optionally `-- --quick`). Flags:
//! - `--quick`: a tenth of the requests and of the bank;
//! - `--in-process`: serve from a task of this process instead (the former setup);
//! - any other argument selects the scenarios whose name contains it.
//!
//! Prints, for each scenario, requests/s and the p50/p99 latency:
//! - mission submit (202) of a small mission;
//! - mission submit-and-wait (`?wait=true`, 200 with the result);
//! - bank reads by id, with 100 000 entries in the bank;
//! - bank listing (first page, Θ order with a cursor, a kind filter), same bank;
//! - bank queries by effect (`near=`, the 10 nearest, or within a tolerance),
//!   same bank, the entries' effects spread over [-6, 6]² × (-π, π].

mod common;

use common::server_binary;
use mdle_client::Client;
use mdle_server::engine::bank::{Candidate, Decision};
use mdle_server::store::Store;
use mdle_server::Config;
use mdle_wire::api::{BankQuery, BankSort};
use mdle_wire::doc::{
    AtomDoc, BankBody, BehaviorDoc, DecisionReason, Effect, EntryCore, EntryKind, ExprSrc,
    InterruptCounts, MissionDoc, Performance, ScaledAtomDoc,
};
use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};

const CLIENTS: usize = 32;

fn small_mission(i: usize) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": format!("bench-{i}"),
        "world": {"name": "empty", "obstacles": []},
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle",
                     "atoms": [{"name": "forward", "u": [1, 0], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "forward"}]}],
        "dt": 0.01, "max_time": 10, "bank": "off"
    }))
    .expect("mission")
}

/// Seed of the effects of the bank's entries.
const EFFECT_SEED: u64 = 8;

/// splitmix64 of `x`: a seeded, reproducible spread.
fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Entry `i`'s effect: uniform in [-6, 6]² × (-π, π], the reach of a PNMR
/// step with a sonar of range 6.
fn spread_effect(i: usize) -> Effect {
    let u = |k: u64| (mix(EFFECT_SEED ^ mix(i as u64 * 3 + k)) >> 11) as f64 / (1u64 << 53) as f64;
    Effect {
        dx: -6.0 + 12.0 * u(0),
        dy: -6.0 + 12.0 * u(1),
        dtheta: std::f64::consts::PI * (2.0 * u(2) - 1.0),
    }
}

fn decision(i: usize) -> Decision {
    let beta = 1.0 + i as f64 * 1e-3;
    let body = BankBody {
        atoms: vec![AtomDoc {
            name: "forward".into(),
            description: None,
            u: vec![ExprSrc::Number(1.0), ExprSrc::Number(0.0)],
            xi: Some(ExprSrc::Text("true".into())),
            t: 1.0,
        }],
        behavior: Some(BehaviorDoc {
            name: "forward".into(),
            description: None,
            atoms: vec![ScaledAtomDoc {
                atom: "forward".into(),
                alpha: Some(vec![1.0, 0.0]),
                beta: Some(beta),
            }],
            xi: None,
            t: Some(beta),
            repeat: false,
        }),
        partial_plan: None,
        start_readings: None,
    };
    Decision {
        kind: EntryKind::Behavior,
        name: "forward".into(),
        path: vec![0, 0, 0],
        reason: DecisionReason::Promoted,
        message: "bench".into(),
        candidate: Some(Candidate {
            structure: "bench|forward".into(),
            // No near-duplicate groups: every one of the entries is kept.
            group: [0.0, 0.0],
            core: EntryCore {
                key: format!("bench|forward|{i}"),
                body,
                performance: Performance {
                    duration: beta,
                    length: 1,
                    tau: 1.0,
                    theta: beta + 1.0,
                    switches: 1,
                    distance: beta,
                },
                effect: spread_effect(i),
                interrupts: InterruptCounts::default(),
                start_state: vec![0.0, 0.0, 0.0],
                start_time: 0.0,
                end_state: vec![beta, 0.0, 0.0],
                model: if i.is_multiple_of(2) {
                    "unicycle"
                } else {
                    "point2d"
                }
                .into(),
            },
        }),
    }
}

/// The server child's pid, for its CPU time (unset with `--in-process`).
static SERVER_PID: std::sync::OnceLock<u32> = std::sync::OnceLock::new();

/// CPU seconds used so far: (this process, the server process, the whole machine).
/// Linux `/proc`; zeros elsewhere.
fn cpu_times() -> (f64, f64, f64) {
    // utime + stime of /proc/PID/stat, in clock ticks (100 per second on Linux).
    let proc_cpu = |pid: &str| -> f64 {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| {
                let rest = s.rsplit_once(')')?.1.to_string();
                let f: Vec<&str> = rest.split_whitespace().collect();
                Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
            })
            .unwrap_or(0.0)
    };
    let machine = std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|s| {
            let line = s.lines().next()?.to_string();
            let v: Vec<f64> = line
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            // user nice system idle iowait irq softirq steal: busy = all but idle and iowait.
            Some((v.iter().take(8).sum::<f64>() - v.get(3)? - v.get(4)?) / 100.0)
        })
        .unwrap_or(0.0);
    let server = SERVER_PID
        .get()
        .map(|p| proc_cpu(&p.to_string()))
        .unwrap_or(0.0);
    (proc_cpu("self"), server, machine)
}

struct Figures {
    name: String,
    ok: usize,
    failed: usize,
    elapsed: Duration,
    latencies: Vec<Duration>,
    /// CPU seconds of (the load generator, the server, everything else on the machine).
    cpu: (f64, f64, f64),
}

impl Figures {
    fn print(&mut self) {
        self.latencies.sort();
        let q = |p: f64| {
            if self.latencies.is_empty() {
                Duration::ZERO
            } else {
                let i = ((self.latencies.len() as f64 - 1.0) * p).round() as usize;
                self.latencies[i]
            }
        };
        println!(
            "{:<44} {:>7} ok {:>4} failed {:>10.0} req/s   p50 {:>8.2} ms   p99 {:>8.2} ms",
            self.name,
            self.ok,
            self.failed,
            self.ok as f64 / self.elapsed.as_secs_f64(),
            q(0.50).as_secs_f64() * 1e3,
            q(0.99).as_secs_f64() * 1e3,
        );
        let per = |cpu: f64| cpu / self.ok.max(1) as f64 * 1e6;
        println!(
            "{:<44} cpu/request: server {:>6.0} µs, load generator {:>6.0} µs; other processes used {:.2} of {} cores",
            "",
            per(self.cpu.1),
            per(self.cpu.0),
            self.cpu.2 / self.elapsed.as_secs_f64(),
            std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        );
    }
}

/// Runs `total` requests from `CLIENTS` concurrent tasks.
async fn load<F, Fut>(name: &str, total: usize, f: F) -> Figures
where
    F: Fn(usize) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = bool> + Send,
{
    let f = Arc::new(f);
    let next = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let cpu0 = cpu_times();
    let start = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..CLIENTS {
        let f = f.clone();
        let next = next.clone();
        tasks.push(tokio::spawn(async move {
            let mut lat = Vec::new();
            let mut failed = 0;
            loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= total {
                    break;
                }
                let t = Instant::now();
                if f(i).await {
                    lat.push(t.elapsed());
                } else {
                    failed += 1;
                }
            }
            (lat, failed)
        }));
    }
    let mut latencies = Vec::new();
    let mut failed = 0;
    for t in tasks {
        let (l, f) = t.await.expect("client task");
        latencies.extend(l);
        failed += f;
    }
    let cpu1 = cpu_times();
    let (me, server) = (cpu1.0 - cpu0.0, cpu1.1 - cpu0.1);
    Figures {
        cpu: (me, server, (cpu1.2 - cpu0.2 - me - server).max(0.0)),
        name: name.to_string(),
        ok: latencies.len(),
        failed,
        elapsed: start.elapsed(),
        latencies,
    }
}

/// The server under test: a child process running the release binary, or a
/// task of this process (`--in-process`).
enum Server {
    Process(std::process::Child),
    Task(
        tokio::sync::oneshot::Sender<()>,
        tokio::task::JoinHandle<Result<(), mdle_server::LaunchError>>,
    ),
}

impl Server {
    async fn stop(self) {
        match self {
            Server::Process(mut child) => {
                // SIGTERM: the graceful shutdown of the binary.
                let _ = std::process::Command::new("kill")
                    .arg(child.id().to_string())
                    .status();
                let _ = tokio::task::spawn_blocking(move || child.wait()).await;
            }
            Server::Task(stop, task) => {
                let _ = stop.send(());
                let _ = task.await;
            }
        }
    }
}

async fn start_server(url: &str, in_process: bool) -> (Server, String) {
    if in_process {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let base = format!("http://{}", listener.local_addr().expect("addr"));
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let config = Config {
            database_url: url.to_string(),
            queue_capacity: 100_000,
            ..Config::default()
        };
        let task = tokio::spawn(mdle_server::launch(config, listener, async {
            let _ = stopped.await;
        }));
        return (Server::Task(stop, task), base);
    }
    let binary = server_binary();
    let port = common::fixtures::free_port();
    let listen = format!("127.0.0.1:{port}");
    let child = std::process::Command::new(&binary)
        .args([
            "serve",
            "--listen",
            &listen,
            "--database",
            url,
            "--queue",
            "100000",
        ])
        .env_remove("RUST_LOG")
        .env_remove("MDLE_TOKEN")
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("start {}: {e}", binary.display()));
    println!("server: {} (pid {})", binary.display(), child.id());
    let _ = SERVER_PID.set(child.id());
    (Server::Process(child), format!("http://{listen}"))
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let in_process = args.iter().any(|a| a == "--in-process");
    let filters: Vec<&str> = args
        .iter()
        .filter(|a| !a.starts_with("--"))
        .map(String::as_str)
        .collect();
    let selected = |name: &str| filters.is_empty() || filters.iter().any(|f| name.contains(f));
    let scale = if quick { 10 } else { 1 };
    let entries = 100_000 / scale;
    let path = std::env::temp_dir().join(format!("mdle-bench-{}.db", std::process::id()));
    let url = format!("sqlite://{}", path.display());
    println!(
        "command: cargo bench --bench service{}",
        if args.iter().any(|a| a != "--bench") {
            format!(
                " -- {}",
                args.iter()
                    .filter(|a| *a != "--bench")
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        } else {
            String::new()
        }
    );
    println!(
        "machine: {} cores; {CLIENTS} concurrent clients; database {}; server {}",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0),
        path.display(),
        if in_process {
            "in this process"
        } else {
            "in its own process"
        }
    );

    // Fill the bank through the store (one transaction per 5000 entries).
    let t = Instant::now();
    {
        let store = Store::connect(&url).await.expect("store");
        let (row, _) = store
            .insert_mission(&small_mission(0), None)
            .await
            .expect("mission");
        let mut i = 0;
        while i < entries {
            let batch: Vec<Decision> = (i..(i + 5000).min(entries)).map(decision).collect();
            store.apply_decisions(row.id, &batch).await.expect("apply");
            i += batch.len();
        }
        store.close().await;
    }
    println!(
        "filled the bank with {entries} entries in {:.1} s",
        t.elapsed().as_secs_f64()
    );

    let (server, base) = start_server(&url, in_process).await;
    let client = Client::new(base);
    let t = Instant::now();
    while client.health().await.is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "server did not start"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }

    let c = client.clone();
    load("warm-up (GET /healthz)", 2000 / scale, move |_| {
        let c = c.clone();
        async move { c.health().await.is_ok() }
    })
    .await;

    let name = "POST /v1/missions (202, small mission)";
    if selected(name) {
        // The documents are built before the clock starts, as a load tool sends
        // prepared bodies; serialising each is still the client's work.
        let docs: Arc<Vec<MissionDoc>> = Arc::new((0..2000 / scale).map(small_mission).collect());
        let c = client.clone();
        load(name, 2000 / scale, move |i| {
            let c = c.clone();
            let docs = docs.clone();
            async move { c.submit(&docs[i], false, None).await.is_ok() }
        })
        .await
        .print();
        // Let the queue drain before measuring anything else.
        let t = Instant::now();
        let queued = client.health().await.map(|h| h.queued).unwrap_or(0);
        while client.health().await.map(|h| h.queued > 0).unwrap_or(false) {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        println!(
            "{:<44} {queued} missions still queued at the end; the workers ran them in {:.2} s more",
            "",
            t.elapsed().as_secs_f64()
        );
    }
    let name = "POST /v1/missions?wait=true (200, result)";
    if selected(name) {
        let docs: Arc<Vec<MissionDoc>> = Arc::new((0..1000 / scale).map(small_mission).collect());
        let c = client.clone();
        load(name, 1000 / scale, move |i| {
            let c = c.clone();
            let docs = docs.clone();
            async move {
                matches!(
                    c.submit(&docs[i], true, None).await,
                    Ok(mdle_client::client::Submitted::Finished(_))
                )
            }
        })
        .await
        .print();
    }

    let n = entries as u64;
    let name = format!("GET /v1/bank/{{id}} ({entries} entries)");
    if selected(&name) {
        let c = client.clone();
        load(&name, 20_000 / scale, move |i| {
            let c = c.clone();
            // A cheap deterministic spread over the ids.
            let id = 1 + (i as u64).wrapping_mul(2_654_435_761) % n;
            async move { c.bank_entry(id as i64).await.is_ok() }
        })
        .await
        .print();
    }
    let name = "GET /v1/bank?limit=50 (newest first)";
    if selected(name) {
        let c = client.clone();
        load(name, 2000 / scale, move |_| {
            let c = c.clone();
            async move { c.bank(&BankQuery::default()).await.is_ok() }
        })
        .await
        .print();
    }
    let name = "GET /v1/bank?sort=theta&limit=50&cursor=...";
    if selected(name) {
        let cursor = client
            .bank(&BankQuery {
                sort: Some(BankSort::Theta),
                limit: Some(500),
                ..Default::default()
            })
            .await
            .expect("page")
            .next;
        let c = client.clone();
        load(name, 2000 / scale, move |_| {
            let c = c.clone();
            let cursor = cursor.clone();
            async move {
                c.bank(&BankQuery {
                    sort: Some(BankSort::Theta),
                    limit: Some(50),
                    cursor,
                    ..Default::default()
                })
                .await
                .is_ok()
            }
        })
        .await
        .print();
    }
    let name = "GET /v1/bank?model=point2d&sort=theta";
    if selected(name) {
        let c = client.clone();
        load(name, 2000 / scale, move |_| {
            let c = c.clone();
            async move {
                c.bank(&BankQuery {
                    model: Some("point2d".into()),
                    sort: Some(BankSort::Theta),
                    ..Default::default()
                })
                .await
                .is_ok()
            }
        })
        .await
        .print();
    }

    // No entry matches: before the (kind, theta, id) index this walked the
    // whole Θ order.
    let name = "GET /v1/bank?kind=partial_plan&sort=theta (none)";
    if selected(name) {
        let c = client.clone();
        load(name, 2000 / scale, move |_| {
            let c = c.clone();
            async move {
                c.bank(&BankQuery {
                    kind: Some(EntryKind::PartialPlan),
                    sort: Some(BankSort::Theta),
                    ..Default::default()
                })
                .await
                .is_ok_and(|p| p.items.is_empty())
            }
        })
        .await
        .print();
    }

    // Queries by effect, from seeded points over a PNMR step's reach: the
    // 10 nearest unicycle entries (the box doubles from 0.25 until it holds
    // them), and every entry within 0.5 (about 29 of the 50 000 unicycle
    // entries: 100 000 effects over a volume of 12 x 12 x 2π, a ball of 0.52).
    for (name, tolerance, limit) in [
        (
            "GET /v1/bank?near=dx,dy,dtheta&model=unicycle&limit=10",
            None,
            10,
        ),
        (
            "GET /v1/bank?near=dx,dy,dtheta&model=unicycle&tolerance=0.5",
            Some(0.5),
            50,
        ),
    ] {
        if !selected(name) {
            continue;
        }
        let c = client.clone();
        load(name, 5000 / scale, move |i| {
            let c = c.clone();
            let at = spread_effect(1_000_000 + i);
            async move {
                c.bank_near(
                    Some("unicycle"),
                    [at.dx, at.dy, at.dtheta],
                    tolerance,
                    Some(limit),
                )
                .await
                .is_ok_and(|items| tolerance.is_some() || items.len() == limit as usize)
            }
        })
        .await
        .print();
    }

    server.stop().await;
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
}
