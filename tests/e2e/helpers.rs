//! The real server on 127.0.0.1:0, driven through `mdle_client`.

use mdle_client::Client;
use mdle_server::Config;
use mdle_wire::api::{MissionResult, MissionStatus};
use mdle_wire::doc::MissionDoc;
use std::path::PathBuf;
use std::time::Duration;
use tokio::sync::oneshot;

/// A running server and a client of it.
pub struct TestApp {
    pub client: Client,
    stop: Option<oneshot::Sender<()>>,
    task: Option<tokio::task::JoinHandle<()>>,
}

/// A configuration for tests: a throwaway database, two workers. The
/// database is SQLite in memory, or a new PostgreSQL database of its own
/// when `MDLE_E2E_POSTGRES` gives a server (`postgres://user@host:port`):
/// `.ci/test` runs the suite both ways.
pub fn test_config() -> Config {
    Config {
        database_url: test_database(),
        workers: 2,
        ..Config::default()
    }
}

/// A new throwaway database URL (see [`test_config`]).
pub fn test_database() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    match std::env::var("MDLE_E2E_POSTGRES") {
        Ok(server) if !server.is_empty() => format!(
            "{}/e2e_{}_{}",
            server.trim_end_matches('/'),
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ),
        _ => "sqlite::memory:".into(),
    }
}

impl TestApp {
    /// A server with an in-memory database.
    pub async fn spawn() -> TestApp {
        TestApp::spawn_with(test_config()).await
    }

    /// A server with `config`.
    pub async fn spawn_with(config: Config) -> TestApp {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind 127.0.0.1:0");
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            mdle_server::launch(config, listener, async {
                let _ = rx.await;
            })
            .await
            .expect("server failed");
        });
        let base = format!("http://{addr}");
        let client = Client::new(base.clone());
        for _ in 0..100 {
            if client.health().await.is_ok() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        TestApp {
            client,

            stop: Some(tx),
            task: Some(task),
        }
    }

    /// Stops the server gracefully and waits for it.
    pub async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.task.take() {
            tokio::time::timeout(Duration::from_secs(30), t)
                .await
                .expect("server did not stop in time")
                .expect("server task panicked");
        }
    }

    /// Polls a mission until it ends.
    pub async fn wait_final(&self, id: i64, within: Duration) -> MissionResult {
        let until = tokio::time::Instant::now() + within;
        loop {
            let r = self.client.mission(id).await.expect("get mission");
            if r.status.is_final() {
                return r;
            }
            assert!(
                tokio::time::Instant::now() < until,
                "mission {id} still {:?} after {within:?}",
                r.status
            );
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
    }

    /// Polls a mission until it runs.
    pub async fn wait_running(&self, id: i64) {
        for _ in 0..400 {
            let r = self.client.mission(id).await.expect("get mission");
            if r.status == MissionStatus::Running {
                return;
            }
            assert!(
                !r.status.is_final(),
                "mission {id} ended before it was seen running"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        panic!("mission {id} never ran");
    }
}

/// The repository's `examples/` folder.
pub fn examples_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples")
}

/// An example document as JSON.
pub fn example_json(name: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(examples_dir().join(name)).expect("example exists");
    serde_json::from_str(&text).expect("example is JSON")
}

/// An example document (parsed from the text: signals keep their order).
pub fn example(name: &str) -> MissionDoc {
    let text = std::fs::read_to_string(examples_dir().join(name)).expect("example exists");
    serde_json::from_str(&text).expect("example is a mission document")
}

/// A mission that runs for a few seconds of wall-clock time in a debug build:
/// a unicycle turning on the spot with a small step, in an empty world.
pub fn long_mission(max_time: f64) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "spin",
        "world": {"name": "empty", "obstacles": []},
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "spin", "model": "unicycle",
                     "atoms": [{"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "spinning", "repeat": true, "t": max_time, "atoms": [{"atom": "turn"}]}]}],
        // Long enough to act on while it runs, within the engine's step cap
        // (horizon / dt <= 20 000 000).
        "dt": (max_time / 1.5e7).max(0.001),
        "max_time": max_time,
        "bank": "off"
    }))
    .unwrap()
}

/// A small valid mission: one atom, 1 s.
pub fn small_mission() -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "small",
        "world": {"name": "empty", "obstacles": []},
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

/// A unique temporary database path.
pub fn temp_db(tag: &str) -> (PathBuf, String) {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let path = std::env::temp_dir().join(format!("mdle-e2e-{tag}-{}-{n}.db", std::process::id()));
    let url = format!("sqlite://{}", path.display());
    (path, url)
}

/// Removes a database file and its WAL companions.
pub fn remove_db(path: &std::path::Path) {
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
}
