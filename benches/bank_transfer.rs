//! Bank export and import benchmark (not a timed test): a server in this
//! process on a SQLite file in the temp directory; a seeded bank of N entries
//! is imported through `mdle_client` (`POST /v1/bank/import`, streamed), then
//! exported (`GET /v1/bank/export`) and imported again (every line unchanged).
//!
//! Run: `cargo bench --bench bank_transfer -- [--entries N] [--seed S]`
//! (defaults 100 000 and 1). The N lines are variations of the entries that
//! Example 6.2.2 (Γ1) promotes: each gets its own origin id and canonical key
//! and a β and Θ drawn from the seed, so every line is a distinct entry that
//! goes through the whole validation (shape, replay document, `prepare`).
//! Prints lines/s of each phase.

use futures::StreamExt;
use mdle_client::Client;
use mdle_server::Config;
use mdle_wire::transfer::{ExportEntry, ExportQuery};
use std::time::{Duration, Instant};

/// A small seeded generator (SplitMix64), so that runs are reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn arg(name: &str, default: u64) -> u64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

async fn export(c: &Client) -> Vec<u8> {
    let mut s = c.bank_export(&ExportQuery::default()).await.unwrap();
    let mut out = Vec::new();
    while let Some(chunk) = s.next().await {
        out.extend(chunk.unwrap());
    }
    out
}

#[tokio::main]
async fn main() {
    let n = arg("--entries", 100_000) as usize;
    let seed = arg("--seed", 1);
    let dir = std::env::temp_dir().join(format!("mdle-transfer-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spawn = |name: &str| {
        let config = Config {
            database_url: format!("sqlite://{}", dir.join(name).display()),
            ..Config::default()
        };
        async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
            let addr = listener.local_addr().unwrap();
            tokio::spawn(async move {
                mdle_server::launch(config, listener, std::future::pending::<()>())
                    .await
                    .unwrap()
            });
            let client = Client::new(format!("http://{addr}"));
            for _ in 0..200 {
                if client.health().await.is_ok() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            client
        }
    };

    // The templates: what Γ1 promotes on a first server.
    let first = spawn("first.db").await;
    let gamma1: mdle_wire::doc::MissionDoc = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/wander-gamma1.json"
        ))
        .unwrap(),
    )
    .unwrap();
    first.submit(&gamma1, true, None).await.unwrap();
    let text = String::from_utf8(export(&first).await).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let templates: Vec<ExportEntry> = lines.map(|l| serde_json::from_str(l).unwrap()).collect();

    let mut rng = Rng(seed);
    let mut body = Vec::with_capacity(n * 3000);
    body.extend_from_slice(header.as_bytes());
    body.push(b'\n');
    for i in 0..n {
        let mut e = templates[(rng.next() % templates.len() as u64) as usize].clone();
        e.origin_id = 1_000_000 + i as i64;
        e.core.key = format!("{}|bench{i}", e.core.key);
        e.core.performance.theta *= 0.5 + rng.unit();
        e.times_seen = 1 + (rng.next() % 5) as i64;
        body.extend(serde_json::to_vec(&e).unwrap());
        body.push(b'\n');
    }
    let mb = body.len() as f64 / 1e6;

    let target = spawn("target.db").await;
    let chunks: Vec<std::io::Result<Vec<u8>>> =
        body.chunks(64 * 1024).map(|c| Ok(c.to_vec())).collect();
    let t = Instant::now();
    let r = target
        .bank_import(futures::stream::iter(chunks))
        .await
        .unwrap();
    let import_s = t.elapsed().as_secs_f64();
    assert_eq!((r.inserted, r.failed), (n, 0), "{r:?}");
    println!(
        "import: {n} entries ({mb:.1} MB) in {import_s:.2} s = {:.0} entries/s",
        n as f64 / import_s
    );

    let t = Instant::now();
    let out = export(&target).await;
    let export_s = t.elapsed().as_secs_f64();
    println!(
        "export: {n} entries ({:.1} MB) in {export_s:.2} s = {:.0} entries/s",
        out.len() as f64 / 1e6,
        n as f64 / export_s
    );

    let chunks: Vec<std::io::Result<Vec<u8>>> =
        body.chunks(64 * 1024).map(|c| Ok(c.to_vec())).collect();
    let t = Instant::now();
    let r = target
        .bank_import(futures::stream::iter(chunks))
        .await
        .unwrap();
    let again_s = t.elapsed().as_secs_f64();
    assert_eq!(r.unchanged, n, "{r:?}");
    println!(
        "import again (all unchanged): {again_s:.2} s = {:.0} entries/s",
        n as f64 / again_s
    );
    let _ = std::fs::remove_dir_all(&dir);
}
