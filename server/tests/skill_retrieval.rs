//! Retrieval by situation against a scan of every skill (docs/bank.md,
//! "Retrieval by situation"), on SQLite and, when `MDLE_TEST_POSTGRES`
//! names a server, PostgreSQL: two stores on one database (two replicas),
//! one writing skills (and retiring some) while the other answers from its
//! index in memory; every answer must be the one a brute-force scan of the
//! stored situations by `mdle_wire::skill::distance` gives.

use mdle_server::engine::bank::{Candidate, Decision};
use mdle_server::store::{Finish, Store};
use mdle_wire::api::{BankEntry, BankQuery, MissionStatus};
use mdle_wire::doc::{
    BankBody, DecisionReason, Effect, EntryCore, EntryKind, Execution, MissionDoc, Outcome,
    Performance,
};
use mdle_wire::planner::{PlannerReport, SkillSpan};
use mdle_wire::skill::{distance, layout_key, Situation};
use std::sync::atomic::{AtomicU32, Ordering};

/// A shared SQLite file and, when configured, a PostgreSQL database.
fn databases() -> Vec<String> {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let file = std::env::temp_dir().join(format!("mdle-skills-{}-{n}.db", std::process::id()));
    let mut urls = vec![format!("sqlite://{}", file.display())];
    match std::env::var("MDLE_TEST_POSTGRES") {
        Ok(server) if !server.is_empty() => urls.push(format!(
            "{}/skills_{}_{n}",
            server.trim_end_matches('/'),
            std::process::id()
        )),
        _ => {
            assert!(
                std::env::var("MDLE_REQUIRE_POSTGRES").as_deref() != Ok("1"),
                "MDLE_REQUIRE_POSTGRES=1 but MDLE_TEST_POSTGRES names no server"
            );
            eprintln!("PostgreSQL not tested: MDLE_TEST_POSTGRES is not set");
        }
    }
    urls
}

fn cleanup(url: &str) {
    if let Some(path) = url.strip_prefix("sqlite://") {
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{path}{suffix}"));
        }
    }
}

/// A small deterministic generator (splitmix64).
fn unit(seed: u64, k: u64) -> f64 {
    let mut z = (seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15)).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Situation `i`: 16 rays of range 6 (every seventh 8 rays), a boundary
/// over an arc, readings on a coarse grid (ties happen), the goal anywhere.
fn situation(seed: u64, i: usize) -> Situation {
    let u = |k: u64| unit(seed, i as u64 * 64 + k);
    let rays = if i % 7 == 3 { 8 } else { 16 };
    let start = (u(0) * rays as f64) as usize;
    let arc = 1 + (u(1) * (rays as f64 - 2.0)) as usize;
    let readings = (0..rays)
        .map(|k| {
            if (k + rays - start) % rays < arc {
                (1.0 + (u(3 + k as u64) * 10.0).floor() * 0.5).min(6.0)
            } else {
                6.0
            }
        })
        .collect();
    Situation {
        layout: layout_key(rays, 6.0),
        readings,
        goal_bearing: std::f64::consts::PI * ((u(30) * 16.0).floor() / 8.0 - 1.0),
        goal_distance: 2.0 + (u(31) * 20.0).floor(),
    }
}

fn doc() -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "skills", "robot": {"model": "unicycle"}, "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle", "atoms": [{"name": "move", "u": [1, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "move"}]}]
    }))
    .unwrap()
}

/// Skill `i`'s promotion: model `point2d` for every fifth, else `unicycle`.
fn decision(i: usize) -> Decision {
    Decision {
        kind: EntryKind::PartialPlan,
        name: "detour".into(),
        path: vec![2 * i, 2 * i + 1],
        reason: DecisionReason::Promoted,
        message: String::new(),
        candidate: Some(Candidate {
            structure: format!("test|skill|{i}"),
            group: [0.0, 0.0],
            core: EntryCore {
                key: format!("test|skill|{i}"),
                body: BankBody {
                    atoms: vec![],
                    behavior: None,
                    partial_plan: None,
                    start_readings: None,
                },
                performance: Performance {
                    theta: 11.0,
                    ..Default::default()
                },
                effect: Effect {
                    dx: 3.0,
                    dy: 1.0,
                    dtheta: 0.2,
                },
                interrupts: Default::default(),
                start_state: vec![0.0, 0.0, 0.0],
                start_time: 0.0,
                end_state: vec![3.0, 1.0, 0.2],
                model: if i.is_multiple_of(5) {
                    "point2d"
                } else {
                    "unicycle"
                }
                .into(),
            },
        }),
    }
}

/// Stores skills `from..to` as one planner mission's, its library `cap`.
async fn promote(store: &Store, from: usize, to: usize, cap: u32) {
    let (row, _) = store.insert_mission(&doc(), None).await.unwrap();
    let skills = (from..to)
        .map(|k| SkillSpan {
            partial_plans: [2 * k, 2 * k + 1],
            name: "detour".into(),
            situation: situation(1, k),
        })
        .collect();
    let mut f = Finish {
        id: row.id,
        status: MissionStatus::Succeeded,
        outcome: Some(Outcome::Completed),
        message: None,
        execution: Some(Execution {
            outcome: Some(Outcome::Completed),
            planner: Some(PlannerReport {
                kind: "pnmr".into(),
                skills,
                skill_library: Some(cap),
                ..Default::default()
            }),
            ..Default::default()
        }),
        decisions: (from..to).map(decision).collect(),
        world_memory: None,
        bank_used: Vec::new(),
        owner: None,
    };
    store.finish_mission(&mut f).await.unwrap();
}

/// Every bank entry, page by page.
async fn every_entry(store: &Store) -> Vec<BankEntry> {
    let mut out = Vec::new();
    let mut q = BankQuery::default();
    for _ in 0..100 {
        let page = store.bank(&q, 500).await.unwrap();
        out.extend(page.items);
        match page.next {
            Some(c) => q.cursor = Some(c),
            None => return out,
        }
    }
    panic!("more pages than entries");
}

/// The ids a scan of every retrievable skill gives, nearest first.
fn scan(
    all: &[BankEntry],
    q: &Situation,
    model: Option<&str>,
    tol: Option<f64>,
    limit: usize,
) -> Vec<i64> {
    let mut v: Vec<(f64, i64)> = all
        .iter()
        .filter(|e| !e.retired && model.is_none_or(|m| m == e.core.model))
        .filter_map(|e| e.situation.as_ref().map(|s| (distance(q, s), e.id)))
        .filter(|(d, _)| d.is_finite() && tol.is_none_or(|t| *d <= t))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v.into_iter().take(limit).map(|x| x.1).collect()
}

/// Compares `store`'s answers with the scan at 40 query situations (half
/// of them stored ones), for the 10 nearest and within 0.15, with and
/// without a model filter. Returns how many skills the answers held.
async fn check(store: &Store, all: &[BankEntry], label: &str) -> usize {
    let mut held = 0;
    for k in 0..40 {
        let s = if k % 2 == 0 {
            situation(2, k)
        } else {
            situation(1, k * 37)
        };
        for model in [None, Some("unicycle")] {
            let q = BankQuery {
                model: model.map(String::from),
                ..Default::default()
            };
            for (tol, limit) in [(None, 10), (Some(0.15), 500)] {
                let got: Vec<i64> = store
                    .bank_situation(&q, &s, tol, limit as u32)
                    .await
                    .unwrap()
                    .items
                    .iter()
                    .map(|e| e.id)
                    .collect();
                let want = scan(all, &s, model, tol, limit);
                assert_eq!(
                    got, want,
                    "{label}: query {k}, model {model:?}, tolerance {tol:?}"
                );
                held += got.len();
            }
        }
    }
    held
}

/// Replica `b` answers from its index while replica `a` writes: after a
/// first load, after more skills, and after retirements.
#[tokio::test]
async fn retrieval_by_situation_is_a_scan_of_every_retrievable_skill() {
    for url in databases() {
        let a = Store::connect(&url).await.unwrap();
        let b = Store::connect(&url).await.unwrap();
        promote(&a, 0, 1000, u32::MAX).await;
        let all = every_entry(&a).await;
        assert_eq!(all.iter().filter(|e| e.situation.is_some()).count(), 1000);
        assert!(check(&b, &all, &format!("{url}, 1000 skills")).await > 0);
        promote(&a, 1000, 2000, u32::MAX).await;
        promote(&a, 2000, 3000, u32::MAX).await;
        let all = every_entry(&a).await;
        check(&b, &all, &format!("{url}, 3000 skills")).await;
        check(&a, &all, &format!("{url}, 3000 skills, the writer")).await;
        // A library of 300 per model and layout: the mission's end retires
        // the oldest beyond it (no gains measured, no uses), at most 1000
        // per model and layout: about 1000 of unicycle's 2 100 16-ray
        // skills, 230 of point2d's 530, 50 of unicycle's 350 8-ray ones.
        promote(&a, 3000, 3100, 300).await;
        let all = every_entry(&a).await;
        let retired = all.iter().filter(|e| e.retired).count();
        assert!(retired >= 1000, "{url}: {retired} retired");
        check(&b, &all, &format!("{url}, after retirements")).await;
        // A fresh store loads the same.
        let c = Store::connect(&url).await.unwrap();
        check(&c, &all, &format!("{url}, a fresh store")).await;
        a.close().await;
        b.close().await;
        c.close().await;
        cleanup(&url);
    }
}
