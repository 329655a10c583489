//! Live views across replicas (docs/limits.md, "Many replicas"): what one
//! replica tells the others about the missions it runs, and what it asks of
//! the replica running a mission, as PostgreSQL `NOTIFY` payloads on one
//! channel.
//!
//! Why `LISTEN`/`NOTIFY` and not an events table: progress is ephemeral
//! (the stored events are written with the mission's end, in one
//! transaction), so nothing needs to be kept or cleaned up; a notification
//! reaches every listening replica at its commit with no polling; and a
//! running replica publishes a mission's progress only while another
//! replica watches it (`Watch`, renewed), so missions nobody follows cost
//! one message at their start and one at their end. What a dropped listener
//! misses is covered where it matters: a cancel is also stored
//! (`cancel_requested`, read with each lease renewal), and a watcher reads
//! the stored status when its watch is renewed, so it always sees the end.

use mdle_wire::api::{MissionStatus, Progress};
use mdle_wire::doc::Event;
use serde::{Deserialize, Serialize};

/// One message between replicas: who sends it (`r`, a replica id), about
/// which mission (`m`), and what.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Relay {
    /// The sender's replica id.
    pub r: String,
    /// The mission.
    pub m: i64,
    /// What it says.
    #[serde(flatten)]
    pub msg: Msg,
}

/// What a [`Relay`] says.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "k", rename_all = "snake_case")]
pub enum Msg {
    /// The running replica: the mission's status changed.
    Status { status: MissionStatus },
    /// The running replica: simulated time advanced (only while watched).
    Progress { p: Progress },
    /// The running replica: node `n` ended (only while watched).
    Node { n: u64, e: Event },
    /// The running replica: the mission's end is stored.
    Finished,
    /// A watching replica: send this mission's progress for a while.
    Watch,
    /// Any replica: cancel the mission.
    Cancel,
    /// Any replica: change the mission's live control interrupt vector.
    Civ { behavior: String, value: bool },
}

impl Relay {
    /// The payload, `None` when over PostgreSQL's bound (a huge node event:
    /// the watcher sees a gap in the node numbers, and the stored events
    /// once the mission ends).
    pub fn payload(&self) -> Option<String> {
        let text = serde_json::to_string(self).ok()?;
        (text.len() <= crate::store::MAX_NOTIFY_BYTES).then_some(text)
    }
}

/// A new replica id: random enough that a restarted process never takes
/// the leases of its previous life.
pub fn replica_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    if let Ok(t) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(t.as_nanos());
    }
    format!("{:016x}", h.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_and_oversized_ones_are_not_sent() {
        let m = Relay {
            r: "a".into(),
            m: 7,
            msg: Msg::Civ {
                behavior: "b".into(),
                value: false,
            },
        };
        let back: Relay = serde_json::from_str(&m.payload().unwrap()).unwrap();
        assert!(matches!(back.msg, Msg::Civ { value: false, .. }));
        assert_eq!((back.r.as_str(), back.m), ("a", 7));
        let finished = Relay {
            r: "a".into(),
            m: 8,
            msg: Msg::Finished,
        };
        let back: Relay = serde_json::from_str(&finished.payload().unwrap()).unwrap();
        assert!(matches!(back.msg, Msg::Finished));
        let huge = Relay {
            r: "x".repeat(9000),
            m: 1,
            msg: Msg::Status {
                status: MissionStatus::Running,
            },
        };
        assert!(huge.payload().is_none());
        assert_ne!(replica_id(), replica_id());
    }
}
