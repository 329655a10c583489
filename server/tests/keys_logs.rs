//! The `mdle-server` binary's logs with API keys (docs/http.md, "Keys and
//! scopes"): the access line of a request names its key id, and no line ever
//! holds a secret, whether the key was good, malformed, unknown or revoked;
//! `--private` without `--token` refuses to start.

mod common;

use common::fixtures::free_port;
use mdle_client::Client;
use mdle_wire::keys::Scope;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[test]
fn access_lines_name_the_key_id_and_never_a_secret() {
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mdle-server"))
        .arg("serve")
        .args(["--listen", &addr, "--database", "sqlite::memory:"])
        .args(["--token", "boot-token", "--private", "--log-format", "json"])
        .env("RUST_LOG", "info,sqlx=warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mdle-server");
    let log = Arc::new(Mutex::new(Vec::<String>::new()));
    let sink = log.clone();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            sink.lock().unwrap().push(line);
        }
    });
    for _ in 0..300 {
        if TcpStream::connect(&addr).is_ok() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let base = format!("http://{addr}");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (key, gone) = rt.block_on(async {
        let admin = Client::new(base.clone()).with_token(Some("boot-token".into()));
        let key = admin.create_key("ci", &[Scope::Submit]).await.unwrap();
        let gone = admin.create_key("old", &[Scope::Read]).await.unwrap();
        admin.revoke_key(gone.id).await.unwrap();
        let http = reqwest::Client::new();
        let secret = key.secret.rsplit('_').next().unwrap();
        let get = |rid: &'static str, bearer: String| {
            http.get(format!("{base}/v1/missions"))
                .header("x-request-id", rid)
                .bearer_auth(bearer)
                .send()
        };
        assert_eq!(
            get("k-good", key.secret.clone()).await.unwrap().status(),
            200
        );
        // Malformed (one digit short), unknown (another id), revoked.
        let short = format!("mdle_{}_{}", key.id, &secret[..63]);
        assert_eq!(get("k-short", short).await.unwrap().status(), 401);
        let unknown = format!("mdle_999_{secret}");
        assert_eq!(get("k-unknown", unknown).await.unwrap().status(), 401);
        assert_eq!(
            get("k-revoked", gone.secret.clone())
                .await
                .unwrap()
                .status(),
            401
        );
        // A page with the key in its cookie.
        let page = http
            .get(format!("{base}/missions"))
            .header("x-request-id", "k-page")
            .header("cookie", format!("mdle_key={}", key.secret))
            .send()
            .await
            .unwrap();
        assert_eq!(page.status(), 200);
        (key, gone)
    });
    std::thread::sleep(Duration::from_millis(300));
    let _ = child.kill();
    let _ = child.wait();
    let lines = log.lock().unwrap().clone();
    let parsed: Vec<serde_json::Value> = lines
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    let access = |rid: &str| {
        parsed
            .iter()
            .find(|v| v["request_id"] == rid && v["target"] == "mdle::access")
            .unwrap_or_else(|| panic!("no access line for {rid}: {lines:#?}"))
            .clone()
    };
    assert_eq!(access("k-good")["key"], key.id, "{:?}", access("k-good"));
    assert_eq!(access("k-good")["status"], 200);
    for rid in ["k-short", "k-unknown", "k-revoked"] {
        let a = access(rid);
        assert_eq!(a["status"], 401, "{a}");
        assert!(
            a.get("key").is_none(),
            "no key is named for a refused bearer: {a}"
        );
    }
    assert_eq!(access("k-page")["status"], 200);
    // The keys made and revoked are logged by id.
    assert!(lines.iter().any(|l| l.contains("API key made")));
    assert!(lines.iter().any(|l| l.contains("API key revoked")));
    for secret in [&key.secret, &gone.secret] {
        let hex = secret.rsplit('_').next().unwrap();
        // Any long piece of the secret, not only the whole.
        for piece in [&hex[..32], &hex[32..]] {
            assert!(
                lines.iter().all(|l| !l.contains(piece)),
                "a secret in the logs"
            );
        }
    }
    assert!(lines.iter().all(|l| !l.contains("boot-token")));
}

#[test]
fn private_needs_the_bootstrap_token() {
    let out = Command::new(env!("CARGO_BIN_EXE_mdle-server"))
        .args(["serve", "--private", "--database", "sqlite::memory:"])
        .env_remove("MDLE_TOKEN")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--private needs --token"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_mdle-server"))
        .args(["serve", "--token", "t", "--key-queue-share", "0"])
        .args(["--database", "sqlite::memory:"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--key-queue-share"));
}
