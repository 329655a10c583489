//! Storage benchmark (not a timed test; docs/benchmarks.md, "Storage"):
//! what a PNMR mission costs on disk, and what compact results cost in time.
//!
//! Run: `cargo bench --bench storage [-- --missions N --example FILE
//! --baseline PATH]`. The release `mdle-server` runs `N` missions (default
//! 1 000 of `examples/pnmr-field.json`, bank on) on a fresh SQLite file, two
//! workers; one client submits them one after the other (no wait: the
//! submit latency is the `POST` while the workers run the earlier ones),
//! then reads each result back (`GET /v1/missions/{id}`, every part), then
//! deletes every other mission and waits for the vacuum. It prints:
//! - the file's bytes per mission, and what each part of the rows takes;
//! - submit and `GET` latencies (p50, p99);
//! - the file before and after deleting half;
//! - gzip against zstd on the results' heavy parts (bytes, time).
//!
//! `--baseline PATH` runs the same missions with another `mdle-server`
//! binary first (a build from before compact results: it has no `DELETE`,
//! so only sizes and latencies are compared); `--baseline-only` stops there.

mod common;

use common::fixtures::free_port;
use common::server_binary;
use mdle_client::Client;
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::MissionDoc;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Args {
    missions: usize,
    example: PathBuf,
    baseline: Option<PathBuf>,
    baseline_only: bool,
}

fn args() -> Args {
    let mut a = Args {
        missions: 1000,
        example: Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pnmr-field.json"),
        baseline: None,
        baseline_only: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--missions" => a.missions = it.next().and_then(|v| v.parse().ok()).unwrap_or(1000),
            "--example" => a.example = it.next().map(PathBuf::from).unwrap_or(a.example),
            "--baseline" => a.baseline = it.next().map(PathBuf::from),
            "--baseline-only" => a.baseline_only = true,
            _ => {}
        }
    }
    a
}

/// One `mdle-server` process on a SQLite file.
struct Server {
    child: Child,
    client: Client,
}

impl Server {
    async fn start(exe: &Path, db: &Path, extra: &[&str]) -> Server {
        let port = free_port();
        let child = Command::new(exe)
            .args(["serve", "--listen", &format!("127.0.0.1:{port}")])
            .arg("--database")
            .arg(format!("sqlite://{}", db.display()))
            .args(["--queue", "4096", "--workers", "2"])
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mdle-server");
        let client = Client::new(format!("http://127.0.0.1:{port}"));
        let end = Instant::now() + Duration::from_secs(120);
        while client.health().await.is_err() {
            assert!(Instant::now() < end, "the server did not start");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Server { child, client }
    }

    /// Stops it (SIGTERM) and waits: the WAL is checkpointed into the file.
    fn stop(mut self) {
        let _ = Command::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The `q`-quantile of sorted latencies, ms.
fn quantile(sorted: &[Duration], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    ms(sorted[((sorted.len() as f64 - 1.0) * q).round() as usize])
}

fn file_bytes(db: &Path) -> u64 {
    std::fs::metadata(db).map(|m| m.len()).unwrap_or(0)
}

/// What one run measured.
struct Run {
    submit: Vec<Duration>,
    get: Vec<Duration>,
    bytes: u64,
    ids: Vec<i64>,
}

/// Submits `n` copies of `doc`, waits for their ends, reads each back.
async fn run(exe: &Path, db: &Path, doc: &MissionDoc, n: usize, extra: &[&str]) -> Run {
    let s = Server::start(exe, db, extra).await;
    let c = &s.client;
    let mut submit = Vec::with_capacity(n);
    let mut ids = Vec::with_capacity(n);
    let started = Instant::now();
    for _ in 0..n {
        let t = Instant::now();
        let id = c.submit(doc, false, None).await.expect("submit").id();
        submit.push(t.elapsed());
        ids.push(id);
    }
    // Ended when nothing is queued or running any more.
    loop {
        let mut waiting = 0;
        for status in [MissionStatus::Queued, MissionStatus::Running] {
            waiting += c
                .missions(Some(status), Some(1), None)
                .await
                .expect("list")
                .items
                .len();
        }
        if waiting == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let ran = started.elapsed();
    let mut get = Vec::with_capacity(n);
    for id in &ids {
        let t = Instant::now();
        let r = c.mission(*id).await.expect("get");
        get.push(t.elapsed());
        assert!(!r.trajectory.is_empty(), "mission {id} has no trajectory");
    }
    println!(
        "  {n} missions ran in {:.1} s; reading each back took {:.1} s",
        ran.as_secs_f64(),
        get.iter().map(Duration::as_secs_f64).sum::<f64>()
    );
    s.stop();
    submit.sort();
    get.sort();
    Run {
        submit,
        get,
        bytes: file_bytes(db),
        ids,
    }
}

/// Bytes of each part of the stored rows (SQL `LENGTH`, so without SQLite's
/// page overhead).
async fn parts(db: &Path) -> Vec<(&'static str, i64)> {
    use sqlx::ConnectOptions;
    let mut c = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(db)
        .read_only(true)
        .connect()
        .await
        .expect("open the file");
    let compact: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM pragma_table_info('missions') WHERE name = 'parts'",
    )
    .fetch_one(&mut c)
    .await
    .unwrap_or(0);
    let mut queries =
        vec![
        ("documents", "SELECT SUM(LENGTH(document)) FROM missions"),
        ("result (JSON)", "SELECT SUM(LENGTH(result)) FROM missions"),
        ("events table", "SELECT SUM(LENGTH(event)) FROM mission_events"),
        (
            "bank entries",
            "SELECT SUM(LENGTH(body) + LENGTH(performance) + LENGTH(effect) + LENGTH(interrupts) \
             + LENGTH(start_state) + LENGTH(end_state) + LENGTH(key)) FROM bank_entries",
        ),
        (
            "bank log",
            "SELECT SUM(LENGTH(name) + LENGTH(path) + LENGTH(message) + 40) FROM bank_log",
        ),
    ];
    if compact == 1 {
        queries.insert(
            2,
            ("parts (zstd)", "SELECT SUM(LENGTH(parts)) FROM missions"),
        );
    }
    let mut out = Vec::new();
    for (name, sql) in queries {
        let v: Option<i64> = sqlx::query_scalar(sql)
            .fetch_one(&mut c)
            .await
            .unwrap_or(None);
        out.push((name, v.unwrap_or(0)));
    }
    out
}

fn report(label: &str, r: &Run, n: usize, parts: &[(&str, i64)]) {
    println!(
        "{label}: file {:.1} MB, {:.1} KB per mission",
        r.bytes as f64 / 1e6,
        r.bytes as f64 / n as f64 / 1e3
    );
    for (name, bytes) in parts {
        println!(
            "    {name:<14} {:>9.1} KB per mission",
            *bytes as f64 / n as f64 / 1e3
        );
    }
    println!(
        "  submit p50 {:.2} ms, p99 {:.2} ms; GET p50 {:.2} ms, p99 {:.2} ms",
        quantile(&r.submit, 0.5),
        quantile(&r.submit, 0.99),
        quantile(&r.get, 0.5),
        quantile(&r.get, 0.99)
    );
}

/// Deletes every other mission and waits until the vacuum gave the pages
/// back; the file's bytes after.
async fn delete_half(exe: &Path, db: &Path, ids: &[i64]) -> (u64, Vec<Duration>) {
    let s = Server::start(exe, db, &["--sweep-interval", "0.5"]).await;
    let mut lat = Vec::new();
    for id in ids.iter().step_by(2) {
        let t = Instant::now();
        s.client.delete_mission(*id).await.expect("delete");
        lat.push(t.elapsed());
    }
    let end = Instant::now() + Duration::from_secs(120);
    loop {
        let h = s.client.health().await.expect("health");
        let st = h.storage.expect("storage in /healthz");
        if st.free_bytes == Some(0) && st.deleted_missions as usize == ids.len().div_ceil(2) {
            break;
        }
        assert!(Instant::now() < end, "no vacuum after the deletions");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    s.stop();
    lat.sort();
    (file_bytes(db), lat)
}

/// A copy of the compact store at `db` with every result rewritten in the
/// form before compact results (the whole execution as JSON in `result`,
/// its events in `mission_events`, no blob), which this server still reads;
/// then `GET` of each mission from both, alternately, so that the machine's
/// load weighs on both alike. Prints both files' bytes and both p50/p99.
async fn uncompressed_reads(exe: &Path, db: &Path, ids: &[i64]) {
    use sqlx::ConnectOptions;
    let copy = db.with_file_name("uncompressed.db");
    std::fs::copy(db, &copy).expect("copy the file");
    let s = Server::start(exe, db, &[]).await;
    let mut results = Vec::new();
    for id in ids {
        results.push(s.client.mission(*id).await.expect("get"));
    }
    s.stop();
    let mut c = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&copy)
        .connect()
        .await
        .expect("open the copy");
    // One transaction: the copy is rewritten at once, not one commit per row.
    sqlx::query("BEGIN").execute(&mut c).await.expect("begin");
    for r in &results {
        let mut whole = serde_json::json!({
            "outcome": r.outcome, "performance": r.performance, "final_state": r.final_state,
            "final_time": r.final_time, "events": [], "trajectory": r.trajectory
        });
        if let Some(p) = &r.planner {
            whole["planner"] = serde_json::to_value(p).expect("json");
        }
        sqlx::query("UPDATE missions SET result = $1, parts = NULL WHERE id = $2")
            .bind(whole.to_string())
            .bind(r.id)
            .execute(&mut c)
            .await
            .expect("rewrite");
        for (seq, e) in r.events.iter().enumerate() {
            sqlx::query("INSERT INTO mission_events (mission_id, seq, event) VALUES ($1, $2, $3)")
                .bind(r.id)
                .bind(seq as i64)
                .bind(serde_json::to_string(e).expect("json"))
                .execute(&mut c)
                .await
                .expect("insert an event");
        }
    }
    sqlx::query("COMMIT").execute(&mut c).await.expect("commit");
    sqlx::query("VACUUM")
        .execute(&mut c)
        .await
        .expect("vacuum the copy");
    drop(c);
    let (a, b) = (
        Server::start(exe, db, &[]).await,
        Server::start(exe, &copy, &[]).await,
    );
    let (mut compact, mut plain) = (Vec::new(), Vec::new());
    for id in ids {
        for (server, lat) in [(&a, &mut compact), (&b, &mut plain)] {
            let t = Instant::now();
            server.client.mission(*id).await.expect("get");
            lat.push(t.elapsed());
        }
    }
    a.stop();
    b.stop();
    compact.sort();
    plain.sort();
    println!(
        "GET, the same results read alternately: compact p50 {:.2} ms, p99 {:.2} ms; \
         uncompressed p50 {:.2} ms, p99 {:.2} ms (its file {:.1} KB per mission, vacuumed)",
        quantile(&compact, 0.5),
        quantile(&compact, 0.99),
        quantile(&plain, 0.5),
        quantile(&plain, 0.99),
        file_bytes(&copy) as f64 / ids.len().max(1) as f64 / 1e3
    );
    let _ = std::fs::remove_file(&copy);
}

/// gzip and zstd on the heavy parts of a few results, as the JSON they are
/// served as: mean bytes, compress and decompress time.
async fn codecs(exe: &Path, db: &Path, ids: &[i64]) {
    use std::io::{Read, Write};
    let s = Server::start(exe, db, &[]).await;
    let mut samples = Vec::new();
    for id in ids.iter().skip(1).step_by(2).take(40) {
        let r = s.client.mission(*id).await.expect("get");
        let heavy = serde_json::json!({
            "events": r.events, "trajectory": r.trajectory, "planner": r.planner
        });
        samples.push(serde_json::to_vec(&heavy).expect("json"));
    }
    s.stop();
    let n = samples.len().max(1) as f64;
    let raw: usize = samples.iter().map(Vec::len).sum();
    println!(
        "codecs on {} results' events, trajectory and planner report as JSON ({:.1} KB each):",
        samples.len(),
        raw as f64 / n / 1e3
    );
    for level in [6u32, 9] {
        let (mut bytes, mut c_t, mut d_t) = (0, Duration::ZERO, Duration::ZERO);
        for s in &samples {
            let t = Instant::now();
            let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(level));
            e.write_all(s).expect("gzip");
            let z = e.finish().expect("gzip");
            c_t += t.elapsed();
            let t = Instant::now();
            let mut back = Vec::new();
            flate2::read::GzDecoder::new(&z[..])
                .read_to_end(&mut back)
                .expect("gunzip");
            d_t += t.elapsed();
            bytes += z.len();
        }
        println!(
            "    gzip -{level}:  {:>6.1} KB, compress {:.2} ms, decompress {:.2} ms",
            bytes as f64 / n / 1e3,
            ms(c_t) / n,
            ms(d_t) / n
        );
    }
    for level in [1, 3, 9, 19] {
        let (mut bytes, mut c_t, mut d_t) = (0, Duration::ZERO, Duration::ZERO);
        for s in &samples {
            let t = Instant::now();
            let z = zstd::bulk::compress(s, level).expect("zstd");
            c_t += t.elapsed();
            let t = Instant::now();
            let back = zstd::bulk::decompress(&z, s.len()).expect("unzstd");
            d_t += t.elapsed();
            assert_eq!(back.len(), s.len());
            bytes += z.len();
        }
        println!(
            "    zstd -{level:<2}: {:>6.1} KB, compress {:.2} ms, decompress {:.2} ms",
            bytes as f64 / n / 1e3,
            ms(c_t) / n,
            ms(d_t) / n
        );
    }
}

fn fresh_db(label: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("mdle-bench-storage-{}-{label}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join("m.db")
}

#[tokio::main]
async fn main() {
    let a = args();
    let text = std::fs::read_to_string(&a.example).expect("read the example");
    let doc: MissionDoc = serde_json::from_str(&text).expect("a mission document");
    let n = a.missions;
    println!("storage benchmark: {n} missions of {}", a.example.display());
    if let Some(base) = &a.baseline {
        let db = fresh_db("baseline");
        let r = run(base, &db, &doc, n, &[]).await;
        report(
            "baseline (before compact results)",
            &r,
            n,
            &parts(&db).await,
        );
        let _ = std::fs::remove_dir_all(db.parent().expect("dir"));
        if a.baseline_only {
            return;
        }
    }
    let exe = server_binary();
    let db = fresh_db("compact");
    let r = run(&exe, &db, &doc, n, &[]).await;
    report("compact results", &r, n, &parts(&db).await);
    codecs(&exe, &db, &r.ids).await;
    uncompressed_reads(&exe, &db, &r.ids).await;
    let before = file_bytes(&db);
    let (after, lat) = delete_half(&exe, &db, &r.ids).await;
    println!(
        "deleting half: file {:.1} MB -> {:.1} MB ({:.0}% of before) once vacuumed; \
         DELETE p50 {:.2} ms, p99 {:.2} ms",
        before as f64 / 1e6,
        after as f64 / 1e6,
        100.0 * after as f64 / before.max(1) as f64,
        quantile(&lat, 0.5),
        quantile(&lat, 0.99)
    );
    let _ = std::fs::remove_dir_all(db.parent().expect("dir"));
}
