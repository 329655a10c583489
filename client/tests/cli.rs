//! The `mdle` binary as a user runs it (docs/http.md, "The `mdle` CLI"),
//! against a scripted HTTP server on 127.0.0.1 (std only): error messages a
//! person understands, a 422 printed once field by field, `--all` and
//! `--cursor` on listings, `watch` over an event stream whose CRLFs are
//! split across writes, `cancel`, `svg`, rounded poses and the bank summary.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

/// One scripted answer: status line, content type, body pieces (written
/// with a flush between them).
#[derive(Clone)]
struct Answer {
    status: &'static str,
    content_type: &'static str,
    pieces: Vec<Vec<u8>>,
}

fn json(status: &'static str, body: serde_json::Value) -> Answer {
    Answer {
        status,
        content_type: "application/json",
        pieces: vec![serde_json::to_vec(&body).unwrap()],
    }
}

/// Serves `route(method, path_and_query)` for up to `max` requests on a
/// thread; returns the base URL and the requests seen.
fn fake_server(
    max: usize,
    route: impl Fn(&str, &str) -> Answer + Send + 'static,
) -> (String, Arc<Mutex<Vec<String>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming().take(max) {
            let Ok(mut stream) = stream else { continue };
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut line = String::new();
            if reader.read_line(&mut line).is_err() {
                continue;
            }
            let mut parts = line.split_whitespace();
            let method = parts.next().unwrap_or("").to_string();
            let target = parts.next().unwrap_or("").to_string();
            let mut length = 0usize;
            // Headers: bounded by the request.
            loop {
                let mut h = String::new();
                if reader.read_line(&mut h).unwrap_or(0) == 0 || h == "\r\n" {
                    break;
                }
                if let Some(v) = h.to_ascii_lowercase().strip_prefix("content-length:") {
                    length = v.trim().parse().unwrap_or(0);
                }
            }
            let mut body = vec![0u8; length];
            let _ = reader.read_exact(&mut body);
            log.lock().unwrap().push(format!("{method} {target}"));
            let a = route(&method, &target);
            let total: usize = a.pieces.iter().map(Vec::len).sum();
            let head = format!(
                "HTTP/1.1 {}\r\ncontent-type: {}\r\ncontent-length: {total}\r\nconnection: close\r\n\r\n",
                a.status, a.content_type
            );
            let _ = stream.write_all(head.as_bytes());
            for p in &a.pieces {
                let _ = stream.write_all(p);
                let _ = stream.flush();
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        }
    });
    (base, seen)
}

fn mdle(server: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mdle"))
        .args(["--server", server])
        .args(args)
        .env_remove("MDLE_TOKEN")
        .output()
        .expect("run mdle")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn record(id: i64, status: &str) -> serde_json::Value {
    serde_json::json!({"id": id, "name": format!("m{id}"), "status": status, "outcome": null,
        "message": null, "performance": null, "world_id": null, "alphabet_id": null,
        "created_at": "2026-12-15T15:00:00.000Z", "started_at": null, "finished_at": null})
}

fn result(id: i64) -> serde_json::Value {
    serde_json::json!({"id": id, "name": "spin", "status": "succeeded", "outcome": "completed",
        "message": null,
        "performance": {"duration": 1.0, "length": 1, "tau": 1.0, "theta": 2.0, "switches": 1, "distance": 0.0},
        "world_id": null, "alphabet_id": null,
        "created_at": "2026-12-15T15:00:00.000Z", "started_at": null, "finished_at": null,
        // 7π/2 is the heading -π/2 once wrapped; 1/3 is 0.3333.
        "final_state": [1.0 / 3.0, -0.00001, 7.0 * std::f64::consts::PI / 2.0],
        "final_time": 1.0, "events": [], "trajectory": [],
        "planner": null, "promoted": [], "bank_log": [], "bank_log_next": null,
        "bank_summary": {"promoted": 2, "duplicate": 1, "not_finished": 3},
        "document": {"name": "spin", "robot": {"model": "unicycle"}, "start": [0, 0, 0]}})
}

#[test]
fn a_server_that_does_not_answer_is_connection_refused() {
    // A port nobody listens on: bind, read the port, close.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let server = format!("http://127.0.0.1:{port}");
    let out = mdle(&server, &["health"]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains(&format!("connection refused at {server}")),
        "{err}"
    );
    assert!(!err.contains("error sending request"), "{err}");
}

#[test]
fn a_missing_file_and_bad_values_are_said_plainly() {
    let out = mdle("http://127.0.0.1:9", &["submit", "/no/such/mission.json"]);
    let err = text(&out.stderr);
    assert!(err.contains("cannot read /no/such/mission.json:"), "{err}");
    assert!(!err.contains("unexpected answer"), "{err}");
    // value enums: clap lists what is allowed.
    let out = mdle("http://127.0.0.1:9", &["bank", "--kind", "nope"]);
    let err = text(&out.stderr);
    assert!(
        err.contains("behavior") && err.contains("partial-plan"),
        "{err}"
    );
    let out = mdle("http://127.0.0.1:9", &["missions", "--status", "done"]);
    assert!(text(&out.stderr).contains("succeeded"));
}

#[test]
fn a_422_is_printed_once_field_by_field() {
    let (base, _) = fake_server(1, |_, _| {
        json(
            "422 Unprocessable Entity",
            serde_json::json!({"error": {"code": "invalid_document",
                "message": "dt: must be at least 1e-6; max_time: must be positive",
                "details": [{"path": "dt", "message": "must be at least 1e-6"},
                            {"path": "max_time", "message": "must be positive"}]}}),
        )
    });
    let dir = std::env::temp_dir().join(format!("mdle-cli-{}.json", std::process::id()));
    std::fs::write(
        &dir,
        r#"{"name": "m", "robot": {"model": "unicycle"}, "start": [0, 0, 0]}"#,
    )
    .unwrap();
    let out = mdle(&base, &["submit", dir.to_str().unwrap(), "--no-wait"]);
    let _ = std::fs::remove_file(&dir);
    let err = text(&out.stderr);
    assert_eq!(
        err,
        "mdle: 422 invalid_document:\n  dt: must be at least 1e-6\n  max_time: must be positive\n"
    );
}

#[test]
fn all_follows_every_cursor_and_cursor_starts_at_one() {
    let route = |_: &str, target: &str| {
        if target.contains("cursor=i2") {
            json(
                "200 OK",
                serde_json::json!({"items": [record(1, "failed")], "next": null}),
            )
        } else {
            json(
                "200 OK",
                serde_json::json!({"items": [record(3, "queued"), record(2, "succeeded")], "next": "i2"}),
            )
        }
    };
    let (base, seen) = fake_server(3, route);
    let out = mdle(&base, &["missions", "--all", "--limit", "2"]);
    let s = text(&out.stdout);
    for id in ["m3", "m2", "m1"] {
        assert!(s.contains(id), "{s}");
    }
    assert!(!s.contains("more:"), "{s}");
    let out = mdle(&base, &["missions", "--cursor", "i2"]);
    let s = text(&out.stdout);
    assert!(s.contains("m1") && !s.contains("m3"), "{s}");
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 3, "{seen:?}");
    assert!(seen[1].contains("cursor=i2") && seen[2].contains("cursor=i2"));
}

#[test]
fn watch_reads_split_crlf_events_and_prints_a_rounded_summary() {
    let route = |_: &str, target: &str| {
        if target.starts_with("/v1/missions/5/events") {
            let result = serde_json::to_string(&result(5)).unwrap();
            Answer {
                status: "200 OK",
                content_type: "text/event-stream",
                pieces: vec![
                    b"event: status\r\nid: 0\r\ndata: {\"status\":\"running\"}\r\n\r".to_vec(),
                    b"\nevent: result\r\nid: 1\r\ndata: ".to_vec(),
                    format!("{result}\r\n\r").into_bytes(),
                    b"\nevent: end\r\ndata: {}\r\n\r\n".to_vec(),
                ],
            }
        } else {
            json("200 OK", result(5))
        }
    };
    let (base, seen) = fake_server(2, route);
    let out = mdle(&base, &["watch", "5"]);
    let s = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        s.contains("state (0.3333, 0.0000, -1.5708)"),
        "a rounded pose, the heading wrapped: {s}"
    );
    assert!(
        s.contains("bank     1 duplicate, 3 not finished, 2 promoted"),
        "{s}"
    );
    // The result came in the stream: no second request for it.
    assert_eq!(seen.lock().unwrap().len(), 1);
}

#[test]
fn cancel_says_what_happens_and_svg_writes_a_file() {
    let route = |_: &str, target: &str| {
        if target.ends_with("/cancel") {
            json(
                "202 Accepted",
                serde_json::json!({"id": 4, "status": "cancelling",
                    "message": "its worker stops it at the next step; it ends `cancelled`"}),
            )
        } else {
            Answer {
                status: "200 OK",
                content_type: "image/svg+xml",
                pieces: vec![b"<svg xmlns=\"http://www.w3.org/2000/svg\"/>".to_vec()],
            }
        }
    };
    let (base, seen) = fake_server(2, route);
    let out = mdle(&base, &["cancel", "4"]);
    assert!(text(&out.stdout).starts_with("mission 4: cancelling"));
    let file = std::env::temp_dir().join(format!("mdle-cli-{}.svg", std::process::id()));
    let out = mdle(&base, &["svg", "bank", "3", "-o", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(std::fs::read_to_string(&file).unwrap().starts_with("<svg"));
    let _ = std::fs::remove_file(&file);
    let seen = seen.lock().unwrap();
    assert_eq!(seen[0], "POST /v1/missions/4/cancel");
    assert_eq!(seen[1], "GET /v1/bank/3/trajectory.svg");
}

#[test]
fn missions_delete_reports_each_and_stops_at_a_running_one() {
    let route = |method: &str, target: &str| match (method, target) {
        ("DELETE", "/v1/missions/4") => Answer {
            status: "204 No Content",
            content_type: "application/json",
            pieces: vec![],
        },
        ("DELETE", "/v1/missions/5") => json(
            "410 Gone",
            serde_json::json!({"error": {"code": "gone", "message": "mission 5 was deleted before", "details": null}}),
        ),
        _ => json(
            "409 Conflict",
            serde_json::json!({"error": {"code": "still_running",
                "message": "mission 6 has not ended: cancel it first, then delete it", "details": null}}),
        ),
    };
    let (base, seen) = fake_server(3, route);
    let out = mdle(&base, &["missions", "delete", "4", "5", "6", "7"]);
    assert!(!out.status.success());
    assert_eq!(
        text(&out.stdout),
        "mission 4: deleted\nmission 5: deleted before\n"
    );
    assert!(
        text(&out.stderr).contains("cancel it first"),
        "{}",
        text(&out.stderr)
    );
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 3, "stops at the running one: {seen:?}");
    assert_eq!(seen[2], "DELETE /v1/missions/6");
}
