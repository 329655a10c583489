//! Compact results (docs/limits.md, "Storage"): the heavy parts of a
//! mission's execution — its events, its trajectory and its planner report —
//! are stored as one zstd-compressed blob beside the light rest (outcome,
//! performance, final state), and decompressed only when a result is read.
//!
//! Nothing is decimated. The trajectory is stored as its binary `f64`s, not as
//! JSON text, so it reads back bit for bit as the engine produced it; before
//! compression each of its four columns (`t`, `x`, `y`, `θ`) is XORed with
//! its previous sample and byte-shuffled (every value's first byte, then
//! every second byte...), which turns the slowly varying samples of a
//! trajectory into long runs zstd compresses well. The events and the
//! planner report (and, for a mission with `machines`, each machine's
//! execution) are JSON inside the same frame.
//!
//! Layout: the magic `MDZ1`, then one zstd frame of: the sample count n
//! (u64, little-endian), 4·8·n bytes of shuffled columns, then the JSON of
//! [`Tail`].

use super::error::{Result, StoreError};
use mdle_wire::doc::{Event, Execution, MachineExecution};
use mdle_wire::planner::PlannerReport;
use serde::{Deserialize, Serialize};
use std::io::Read;

/// The first bytes of a stored blob (format version 1).
const MAGIC: &[u8; 4] = b"MDZ1";

/// zstd's level for results: 3, its default. On the heavy parts of PNMR
/// field results (331 KB of JSON each) it gives 36 KB in 0.75 ms where gzip
/// -9 gives 47.5 KB in 11.7 ms, and decompresses in 0.21 ms against 0.72 ms
/// (`cargo bench --bench storage`, docs/benchmarks.md "Storage").
pub const LEVEL: i32 = 3;

/// Largest decompressed blob read back: a stored result is bounded by
/// `MAX_RESULT_BYTES` of JSON before it is stored, and its binary form is
/// smaller; anything larger is a corrupt blob, refused without allocating it.
const MAX_DECOMPRESSED: u64 = 2 * mdle_wire::limits::MAX_RESULT_BYTES as u64;

/// The heavy parts after the trajectory, as JSON.
#[derive(Serialize, Deserialize)]
struct Tail {
    events: Vec<Event>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    planner: Option<PlannerReport>,
    /// A mission with `machines`: each machine's execution, heavy parts and all.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    machines: Vec<MachineExecution>,
}

/// What is stored for an execution: the light JSON (the execution without
/// its events, trajectory and planner report) and the compressed heavy parts.
pub(super) struct Compacted {
    /// The `result` column: JSON of the light parts.
    pub(super) light: String,
    /// The `parts` column: [`MAGIC`] and a zstd frame.
    pub(super) parts: Vec<u8>,
}

/// Splits `e` (events included) into its stored light and compressed parts.
pub(super) fn compact(e: &Execution, events: &[Event]) -> Result<Compacted> {
    let light = e.clone_light();
    let mut payload = Vec::with_capacity(8 + 32 * e.trajectory.len() + 256 * events.len());
    payload.extend_from_slice(&(e.trajectory.len() as u64).to_le_bytes());
    shuffle_into(&e.trajectory, &mut payload);
    let tail = TailRef {
        events,
        planner: e.planner.as_ref(),
        machines: &e.machines,
    };
    // Serializing wire types to a Vec cannot fail (no maps with non-string keys).
    serde_json::to_writer(&mut payload, &tail).unwrap_or_default();
    let mut parts = MAGIC.to_vec();
    let frame = compress(&payload)
        .map_err(|e| StoreError::Corrupt(format!("compressing a result: {e}")))?;
    parts.extend_from_slice(&frame);
    Ok(Compacted {
        light: super::codec::to_json(&light),
        parts,
    })
}

/// One zstd frame of `payload` at [`LEVEL`], with its content checksum, so
/// that a damaged blob fails to read instead of reading back wrong.
fn compress(payload: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut c = zstd::bulk::Compressor::new(LEVEL)?;
    c.include_checksum(true)?;
    c.compress(payload)
}

/// [`Tail`] by reference, for writing.
#[derive(Serialize)]
struct TailRef<'a> {
    events: &'a [Event],
    #[serde(skip_serializing_if = "Option::is_none")]
    planner: Option<&'a PlannerReport>,
    #[serde(skip_serializing_if = "<[MachineExecution]>::is_empty")]
    machines: &'a [MachineExecution],
}

/// The heavy parts read back from a stored blob.
pub(super) struct Heavy {
    pub(super) events: Vec<Event>,
    pub(super) trajectory: Vec<[f64; 4]>,
    pub(super) planner: Option<PlannerReport>,
    pub(super) machines: Vec<MachineExecution>,
}

/// Reads a blob written by [`compact`]; a corrupt one is [`StoreError::Corrupt`]
/// naming mission `id`.
pub(super) fn expand(id: i64, blob: &[u8]) -> Result<Heavy> {
    let corrupt = |m: String| StoreError::Corrupt(format!("mission {id} result parts: {m}"));
    let frame = blob
        .strip_prefix(MAGIC)
        .ok_or_else(|| corrupt("not a compact result".into()))?;
    let mut payload = Vec::new();
    zstd::stream::read::Decoder::new(frame)
        .map_err(|e| corrupt(e.to_string()))?
        .take(MAX_DECOMPRESSED + 1)
        .read_to_end(&mut payload)
        .map_err(|e| corrupt(e.to_string()))?;
    if payload.len() as u64 > MAX_DECOMPRESSED {
        return Err(corrupt("larger than any stored result".into()));
    }
    let n = payload
        .get(..8)
        .and_then(|b| <[u8; 8]>::try_from(b).ok())
        .map(u64::from_le_bytes)
        .ok_or_else(|| corrupt("truncated".into()))?;
    let traj_bytes =
        n.checked_mul(32)
            .filter(|b| *b <= payload.len() as u64 - 8)
            .ok_or_else(|| corrupt("trajectory longer than the blob".into()))? as usize;
    let trajectory = unshuffle(&payload[8..8 + traj_bytes], n as usize);
    let tail: Tail =
        serde_json::from_slice(&payload[8 + traj_bytes..]).map_err(|e| corrupt(e.to_string()))?;
    Ok(Heavy {
        events: tail.events,
        trajectory,
        planner: tail.planner,
        machines: tail.machines,
    })
}

/// Appends the four columns of `samples`, each XORed with its previous value
/// and byte-shuffled.
fn shuffle_into(samples: &[[f64; 4]], out: &mut Vec<u8>) {
    let n = samples.len();
    let mut column = vec![0u64; n];
    for c in 0..4 {
        let mut prev = 0u64;
        for (i, s) in samples.iter().enumerate() {
            let bits = s[c].to_bits();
            column[i] = bits ^ prev;
            prev = bits;
        }
        for byte in 0..8 {
            out.extend(column.iter().map(|v| (v >> (8 * byte)) as u8));
        }
    }
}

/// The inverse of [`shuffle_into`] on `bytes` (exactly 32·n of them).
fn unshuffle(bytes: &[u8], n: usize) -> Vec<[f64; 4]> {
    let mut out = vec![[0.0f64; 4]; n];
    for c in 0..4 {
        let col = &bytes[c * 8 * n..(c + 1) * 8 * n];
        let mut prev = 0u64;
        for (i, sample) in out.iter_mut().enumerate() {
            let mut v = 0u64;
            for byte in 0..8 {
                v |= u64::from(col[byte * n + i]) << (8 * byte);
            }
            prev ^= v;
            sample[c] = f64::from_bits(prev);
        }
    }
    out
}

/// The light parts of an execution, copied.
trait CloneLight {
    fn clone_light(&self) -> Execution;
}

impl CloneLight for Execution {
    fn clone_light(&self) -> Execution {
        Execution {
            outcome: self.outcome,
            message: self.message.clone(),
            performance: self.performance.clone(),
            final_state: self.final_state.clone(),
            final_time: self.final_time,
            events: Vec::new(),
            trajectory: Vec::new(),
            planner: None,
            machines: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn execution(trajectory: Vec<[f64; 4]>) -> Execution {
        Execution {
            final_time: 1.5,
            final_state: vec![1.0, 2.0, 0.5],
            trajectory,
            ..Execution::default()
        }
    }

    proptest! {
        /// Any trajectory, NaNs, infinities and negative zeros included,
        /// reads back bit for bit.
        #[test]
        fn a_trajectory_reads_back_bit_exactly(raw in proptest::collection::vec(any::<[u64; 4]>(), 0..200)) {
            let t: Vec<[f64; 4]> = raw.iter().map(|r| r.map(f64::from_bits)).collect();
            let c = compact(&execution(t.clone()), &[]).unwrap();
            let back = expand(7, &c.parts).unwrap();
            let bits = |v: &[[f64; 4]]| v.iter().map(|s| s.map(f64::to_bits)).collect::<Vec<_>>();
            prop_assert_eq!(bits(&back.trajectory), bits(&t));
        }
    }

    /// The light JSON holds no heavy part, and a smooth trajectory (samples
    /// of a unicycle at dt 0.01) compresses to well under its JSON text.
    #[test]
    fn the_light_part_is_light_and_the_heavy_part_small() {
        let t: Vec<[f64; 4]> = (0..10_000)
            .map(|k| {
                let t = k as f64 * 0.01;
                [
                    t,
                    2.0 * t.cos(),
                    2.0 * t.sin(),
                    t + std::f64::consts::FRAC_PI_2,
                ]
            })
            .collect();
        let e = execution(t.clone());
        let json = serde_json::to_vec(&e.trajectory).unwrap().len();
        let c = compact(&e, &[]).unwrap();
        let light: Execution = serde_json::from_str(&c.light).unwrap();
        assert!(light.trajectory.is_empty() && light.events.is_empty());
        assert_eq!(light.final_state, e.final_state);
        assert!(c.parts.len() * 3 < json, "{} of {json}", c.parts.len());
        assert_eq!(expand(1, &c.parts).unwrap().trajectory, t);
    }

    /// A damaged blob is a corrupt value naming the mission, never a panic.
    #[test]
    fn a_corrupt_blob_names_its_mission() {
        let good = compact(&execution(vec![[0.0, 1.0, 2.0, 3.0]; 50]), &[])
            .unwrap()
            .parts;
        let mut flipped = good.clone();
        let mid = flipped.len() / 2;
        flipped[mid] ^= 0xff;
        for bad in [
            b"".to_vec(),
            b"MDZ1".to_vec(),
            b"{\"json\": true}".to_vec(),
            good[..good.len() - 3].to_vec(),
            flipped,
        ] {
            match expand(42, &bad) {
                Err(StoreError::Corrupt(m)) => assert!(m.starts_with("mission 42 "), "{m}"),
                Err(e) => panic!("{e}"),
                Ok(_) => panic!("read a corrupt blob"),
            }
        }
    }

    /// A mission with `machines` keeps each machine's execution in the
    /// compressed parts, not the light JSON, and reads it back whole.
    #[test]
    fn each_machine_reads_back_from_the_parts() {
        let machine = |name: &str, x: f64| MachineExecution {
            name: name.into(),
            final_state: vec![x, 0.0, 0.0],
            final_time: 2.0,
            trajectory: vec![[0.0, 0.0, 0.0, 0.0], [2.0, x, 0.0, 0.0]],
            ..MachineExecution::default()
        };
        let mut e = execution(Vec::new());
        e.machines = vec![machine("a", 1.0), machine("b", -1.0)];
        let c = compact(&e, &[]).unwrap();
        let light: Execution = serde_json::from_str(&c.light).unwrap();
        assert!(light.machines.is_empty());
        assert_eq!(expand(3, &c.parts).unwrap().machines, e.machines);
    }
}
