//! `mdle keys create|list|revoke` against the real server (started in this
//! test on 127.0.0.1:0; docs/http.md, "Keys and scopes"): the secret printed
//! once, the listing without it, a submission as the key naming it, a
//! refusal printed as 403, a revocation that the next command meets as 401.
//! On SQLite, and on PostgreSQL with `MDLE_E2E_POSTGRES`.

use std::process::{Command, Output};

fn mdle(server: &str, token: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mdle"))
        .args(["--server", server, "--token", token])
        .args(args)
        .env_remove("MDLE_TOKEN")
        .output()
        .expect("run mdle")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// SQLite in memory, or a database of its own on the PostgreSQL server that
/// `MDLE_E2E_POSTGRES` names (as the end-to-end tests).
fn database() -> String {
    match std::env::var("MDLE_E2E_POSTGRES") {
        Ok(server) if !server.is_empty() => format!(
            "{}/cli_keys_{}",
            server.trim_end_matches('/'),
            std::process::id()
        ),
        _ => "sqlite::memory:".into(),
    }
}

#[test]
fn keys_are_made_listed_used_and_revoked_from_the_command_line() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let listener = rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let config = mdle_server::Config {
        database_url: database(),
        token: Some("boot".into()),
        workers: 1,
        ..Default::default()
    };
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = rt.spawn(async move {
        let _ = mdle_server::launch(config, listener, async {
            let _ = stopped.await;
        })
        .await;
    });

    let made = mdle(
        &base,
        "boot",
        &["--json", "keys", "create", "ci", "--scope", "submit"],
    );
    assert!(made.status.success(), "{}", text(&made.stderr));
    let v: serde_json::Value = serde_json::from_slice(&made.stdout).unwrap();
    let secret = v["secret"].as_str().unwrap().to_string();
    let id = v["id"].as_i64().unwrap();
    assert!(secret.starts_with(&format!("mdle_{id}_")), "{secret}");

    let human = mdle(
        &base,
        "boot",
        &["keys", "create", "reader", "--scope", "read"],
    );
    let out = text(&human.stdout);
    assert!(
        out.contains("scopes read") && out.contains("secret (shown once"),
        "{out}"
    );

    let listed = mdle(&base, "boot", &["keys", "list"]);
    let out = text(&listed.stdout);
    assert!(
        out.contains("ci") && out.contains("reader") && out.contains("submit"),
        "{out}"
    );
    assert!(!out.contains(secret.rsplit('_').next().unwrap()), "{out}");

    let mission = format!("{}/../examples/frog.json", env!("CARGO_MANIFEST_DIR"));
    let sub = mdle(&base, &secret, &["submit", &mission]);
    let out = text(&sub.stdout);
    assert!(
        out.contains(&format!("by       key {id} (ci)")),
        "{out}{}",
        text(&sub.stderr)
    );
    let missions = mdle(&base, &secret, &["missions"]);
    assert!(text(&missions.stdout).contains("KEY"));

    // The submit key may not list keys: a 403, said once.
    let refused = mdle(&base, &secret, &["keys", "list"]);
    assert!(!refused.status.success());
    assert!(
        text(&refused.stderr).contains("403 forbidden"),
        "{}",
        text(&refused.stderr)
    );

    let revoked = mdle(&base, "boot", &["keys", "revoke", &id.to_string()]);
    assert!(text(&revoked.stdout).contains(&format!("key {id} revoked")));
    let after = mdle(&base, &secret, &["missions"]);
    assert!(!after.status.success());
    let err = text(&after.stderr);
    assert!(
        err.contains("401 unauthorized") && err.contains("revoked"),
        "{err}"
    );
    assert!(!err.contains(secret.rsplit('_').next().unwrap()));

    let _ = stop.send(());
    let _ = rt.block_on(server);
}
