//! Retrieval of skills by situation (not a timed test): `GET /v1/bank?situation=`
//! as the store answers it, with 100 000 skills of one model and sensor layout
//! in a SQLite file (docs/bank.md, "Retrieval by situation").
//!
//! Run: `cargo bench --bench skill_retrieval` (optionally `-- --quick`: a
//! tenth of the skills). Fills the bank through `Store::finish_mission` (the
//! path a planner mission's skills take: situation, layout, features index),
//! then times queries at situations drawn like the stored ones (stored:
//! seed 1, queries: seed 2): the first (it loads the situation index), then
//! 2000 for those within 0.1 and 2000 for the 10 nearest. Prints the fill
//! time, p50, p99 and the mean count found, and the load average (the
//! machine may be shared).

use mdle_server::engine::bank::{Candidate, Decision};
use mdle_server::store::{Finish, Store};
use mdle_wire::api::{BankQuery, MissionStatus};
use mdle_wire::doc::{
    AtomDoc, BankBody, BehaviorDoc, BehaviorItem, DecisionReason, Effect, EntryCore, EntryKind,
    Execution, ExprSrc, InterruptCounts, MissionDoc, Outcome, PartialPlanDoc, Performance,
    ScaledAtomDoc,
};
use mdle_wire::planner::{PlannerReport, SkillSpan};
use mdle_wire::skill::{layout_key, Situation};
use std::time::Instant;

/// Seed of the stored situations.
const STORED_SEED: u64 = 1;
/// Seed of the queried situations.
const QUERY_SEED: u64 = 2;

fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn unit(seed: u64, k: u64) -> f64 {
    (mix(seed ^ mix(k)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Situation `i` of stream `seed`: a 16-ray ring of range 6 that reads a
/// boundary (1-6 m) over a random arc of rays and nothing elsewhere, the
/// goal at a random bearing, 2-40 m away (what a PNMR robot meets).
fn situation(seed: u64, i: usize) -> Situation {
    let u = |k: u64| unit(seed, i as u64 * 64 + k);
    let start = (u(0) * 16.0) as usize;
    let arc = 1 + (u(1) * 12.0) as usize;
    let near = 1.0 + 4.0 * u(2);
    let readings = (0..16)
        .map(|k| {
            let j = (k + 16 - start) % 16;
            if j < arc {
                (near + 0.6 * u(3 + k as u64)).min(6.0)
            } else {
                6.0
            }
        })
        .collect();
    Situation {
        layout: layout_key(16, 6.0),
        readings,
        goal_bearing: std::f64::consts::PI * (2.0 * u(30) - 1.0),
        goal_distance: 2.0 + 38.0 * u(31),
    }
}

fn mission() -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "skill-bench",
        "robot": {"model": "unicycle"},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle", "atoms": [{"name": "move", "u": [1, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "move"}]}]
    }))
    .expect("a mission")
}

fn decision(i: usize) -> Decision {
    let body = BankBody {
        atoms: vec![AtomDoc {
            name: "move".into(),
            description: None,
            u: vec![ExprSrc::Number(1.0), ExprSrc::Number(0.0)],
            xi: None,
            t: 1.0,
        }],
        behavior: None,
        partial_plan: Some(PartialPlanDoc {
            name: "skill".into(),
            description: None,
            behaviors: vec![BehaviorItem::Behavior(BehaviorDoc {
                name: "move".into(),
                description: None,
                atoms: vec![ScaledAtomDoc {
                    atom: "move".into(),
                    alpha: Some(vec![1.0, 0.0]),
                    beta: Some(1.0 + i as f64 * 1e-4),
                }],
                xi: None,
                t: None,
                repeat: false,
            })],
            xi: None,
            t: None,
            repeat: false,
            goal: None,
        }),
        start_readings: None,
    };
    Decision {
        kind: EntryKind::PartialPlan,
        name: "detour".into(),
        path: vec![2 * i, 2 * i + 1],
        reason: DecisionReason::Promoted,
        message: "bench".into(),
        candidate: Some(Candidate {
            structure: format!("bench|skill|{i}"),
            group: [0.0, 0.0],
            core: EntryCore {
                key: format!("bench|skill|{i}"),
                body,
                performance: Performance {
                    duration: 10.0,
                    length: 1,
                    tau: 1.0,
                    theta: 11.0,
                    switches: 1,
                    distance: 10.0,
                },
                effect: Effect {
                    dx: 3.0,
                    dy: 1.0,
                    dtheta: 0.2,
                },
                interrupts: InterruptCounts::default(),
                start_state: vec![0.0, 0.0, 0.0],
                start_time: 0.0,
                end_state: vec![3.0, 1.0, 0.2],
                model: "unicycle".into(),
            },
        }),
    }
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

#[tokio::main]
async fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let entries = if quick { 10_000 } else { 100_000 };
    let path = std::env::temp_dir().join(format!("mdle-skill-bench-{}.db", std::process::id()));
    let url = format!("sqlite://{}", path.display());
    println!(
        "command: cargo bench --bench skill_retrieval{}; stored situations seed {STORED_SEED}, queries seed {QUERY_SEED}",
        if quick { " -- --quick" } else { "" }
    );
    let store = Store::connect(&url).await.expect("store");
    let t = Instant::now();
    let mut i = 0;
    while i < entries {
        let n = 5000.min(entries - i);
        let (row, _) = store
            .insert_mission(&mission(), None)
            .await
            .expect("mission");
        let decisions: Vec<Decision> = (i..i + n).map(decision).collect();
        let skills = (i..i + n)
            .map(|k| SkillSpan {
                partial_plans: [2 * k, 2 * k + 1],
                name: "detour".into(),
                situation: situation(STORED_SEED, k),
            })
            .collect();
        let execution = Execution {
            outcome: Some(Outcome::Completed),
            planner: Some(PlannerReport {
                kind: "pnmr".into(),
                skills,
                skill_library: Some(u32::MAX),
                ..Default::default()
            }),
            ..Default::default()
        };
        let mut f = Finish {
            id: row.id,
            status: MissionStatus::Succeeded,
            outcome: Some(Outcome::Completed),
            message: None,
            execution: Some(execution),
            decisions,
            world_memory: None,
            bank_used: Vec::new(),
            owner: None,
        };
        store.finish_mission(&mut f).await.expect("finish");
        i += n;
    }
    println!(
        "filled the bank with {entries} skills (layout ring:16:6) in {:.1} s, database {}",
        t.elapsed().as_secs_f64(),
        path.display()
    );
    let load = |when: &str| {
        let l = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
        println!(
            "load average {when}: {}",
            l.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
        );
    };
    load("before the queries");
    let q = BankQuery {
        model: Some("unicycle".into()),
        ..Default::default()
    };
    let rss = || {
        std::fs::read_to_string("/proc/self/status")
            .unwrap_or_default()
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:").map(|v| v.trim().to_string()))
            .unwrap_or_default()
    };
    let before = rss();
    let t = Instant::now();
    store
        .bank_situation(&q, &situation(3, 0), None, 10)
        .await
        .expect("query");
    println!(
        "first query (loads the situation index): {:.1} ms; resident memory {before} before, {} after",
        t.elapsed().as_secs_f64() * 1e3,
        rss()
    );
    for (what, tolerance, limit, queries) in [
        ("within 0.1", Some(0.1), 500, 2000),
        ("10 nearest", None, 10, 2000),
    ] {
        let mut ms = Vec::new();
        let mut found = 0usize;
        for k in 0..queries {
            let s = situation(QUERY_SEED, k);
            let t = Instant::now();
            let page = store
                .bank_situation(&q, &s, tolerance, limit)
                .await
                .expect("query");
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            found += page.items.len();
        }
        let p50 = percentile(&mut ms, 0.5);
        let p99 = percentile(&mut ms, 0.99);
        println!(
            "situation query, {what}: p50 {p50:.2} ms, p99 {p99:.2} ms, {:.1} skills found on average ({queries} queries)",
            found as f64 / queries as f64
        );
    }
    load("after the queries");
    store.close().await;
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
}
