//! API key benchmark (not a timed test; docs/http.md, "Keys and scopes"):
//! the latency of one small authenticated read (`GET /v1/missions?limit=1`)
//! with no bearer, the bootstrap token and an API key, first with one key in
//! the store, then with 1 000 (the first and the last key made), so that many
//! keys are seen not to slow a request (each is read by its id). The server
//! runs in this process on a SQLite file; requests go one at a time.
//!
//! Run: `cargo bench --bench keys` (prints p50 and p99 of each, asserts nothing).

use mdle_client::Client;
use mdle_wire::keys::Scope;
use std::time::{Duration, Instant};

const REQUESTS: usize = 2000;

/// p50 and p99 of `REQUESTS` sequential reads by `client`, in µs.
async fn measure(client: &Client) -> (f64, f64) {
    let mut times = Vec::with_capacity(REQUESTS);
    for _ in 0..REQUESTS {
        let t = Instant::now();
        client.missions(None, Some(1), None).await.expect("read");
        times.push(t.elapsed());
    }
    times.sort_unstable();
    let at = |q: f64| times[((times.len() as f64 * q) as usize).min(times.len() - 1)];
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    (us(at(0.5)), us(at(0.99)))
}

fn main() {
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let dir = std::env::temp_dir().join(format!("mdle-bench-keys-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let config = mdle_server::Config {
            database_url: format!("sqlite://{}", dir.join("keys.db").display()),
            token: Some("boot".into()),
            workers: 1,
            ..Default::default()
        };
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let base = format!("http://{}", listener.local_addr().expect("addr"));
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(mdle_server::launch(config, listener, async {
            let _ = stopped.await;
        }));
        let anonymous = Client::new(base.clone());
        for _ in 0..100 {
            if anonymous.health().await.is_ok() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let admin = Client::new(base.clone()).with_token(Some("boot".into()));
        let first = admin.create_key("k0", &[Scope::Read]).await.expect("key");
        let with = |secret: &str| Client::new(base.clone()).with_token(Some(secret.to_string()));
        println!("GET /v1/missions?limit=1, {REQUESTS} sequential requests, p50 / p99 in µs");
        let show =
            |what: &str, (p50, p99): (f64, f64)| println!("{what:<34} {p50:>8.0} {p99:>8.0}");
        show("no bearer", measure(&anonymous).await);
        show("bootstrap token", measure(&admin).await);
        show(
            "API key (1 key stored)",
            measure(&with(&first.secret)).await,
        );
        let mut last = first.clone();
        for i in 1..1000 {
            last = admin
                .create_key(&format!("k{i}"), &[Scope::Read])
                .await
                .expect("key");
        }
        show(
            "first key (1 000 keys stored)",
            measure(&with(&first.secret)).await,
        );
        show(
            "last key (1 000 keys stored)",
            measure(&with(&last.secret)).await,
        );
        let _ = stop.send(());
        let _ = server.await;
        let _ = std::fs::remove_dir_all(&dir);
    });
}
