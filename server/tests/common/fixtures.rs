//! Mission documents and a free port shared by the server's process-level
//! tests (`server/tests/common`) and the root package's benches
//! (`benches/common`, by path): they need only `mdle_wire` and `serde_json`.

use mdle_wire::doc::MissionDoc;

/// A port free on 127.0.0.1 now, for a server process a test starts.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A short bank-on mission: a point going east for `k` s (`k` programs,
/// `i` tells copies apart by name only).
pub fn east_mission(k: usize, i: usize) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": format!("east-{k}-{i}"),
        "world": {"name": "empty", "obstacles": []},
        "robot": {"model": "point2d", "radius": 0, "sensors": []},
        "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d",
                     "atoms": [{"name": "east", "u": [1, 0], "xi": "true", "t": k}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "east"}]}],
        "dt": 0.01, "max_time": 20, "bank": "append"
    }))
    .expect("a mission document")
}

/// A mission that runs for seconds of wall clock in a debug build: a
/// unicycle spinning on the spot for `max_time` with a small step, bank off.
pub fn spin_mission(name: &str, max_time: f64) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": name,
        "world": {"name": "empty", "obstacles": []},
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "spin", "model": "unicycle",
                     "atoms": [{"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "spinning", "repeat": true, "t": max_time, "atoms": [{"atom": "turn"}]}]}],
        "dt": 0.0001,
        "max_time": max_time,
        "bank": "off"
    }))
    .expect("a mission document")
}
