//! How the behavior bank grows, and whether it transfers (§6.3, §6.5).
//!
//! `cargo run --release -p mdle-server --example bank_growth -- --fields 100 --seed S`
//!
//! The real service runs in this process (in-memory SQLite, one worker) and
//! is driven through `mdle_client`, so the bank rule, its thresholds, the
//! near-duplicate groups, the planner's bank pool and `times_used` are the
//! service's own. Every mission is a first PNMR mission (inline world, no
//! world memory) on a seeded field of `mdle_engine::fields` (the benchmark's
//! generator and oracle, `fields::mission_doc`: a 1 m robot with a 16-ray
//! sonar of range 6 and a goal disk of radius 1). Four classes of field, in
//! turn: `clutter-dense` (clutter: circles, rotated boxes, segments),
//! `traps` (U traps open toward the start or sideways), `thin-walls` (walls
//! at grazing angles, barriers with one narrow gap), `slalom` (walls across
//! the field with one gap each). Field k of a run is of class k mod 4, the
//! (k div 4)-th field of that class's stream that the oracle solves.
//!
//! Growth: `--fields N` missions in N fields, once with the bank's default
//! thresholds and groups and once with every threshold and tolerance 0 (the
//! former rule: exact duplicates only). Printed: the bank's size every tenth
//! of the run, decisions by reason, entries reused (`times_used` ≥ 1) and
//! seen more than once.
//!
//! Transfer (`--transfer K`): a bank learned in 50 fields (default rule),
//! then the first mission in each of K new fields per class run twice with
//! bank mode `off` (so the bank stays as learned): with the learned bank and
//! with an empty one, same planner, same field. Printed per class: Θ with the
//! learned bank / Θ with the empty bank (mean, median), how many missions
//! drew on the bank, reached counts; and the same field run by the engine
//! with a pool chosen by effect (`near=` around the displacements a PNMR step
//! makes) instead of the service's 200 entries of lowest Θ.

use mdle_client::client::Submitted;
use mdle_client::Client;
use mdle_server::engine::bank::structure_of;
use mdle_server::engine::document::{self, PoolEntry, Resolved};
use mdle_server::engine::fields::{self, Class, Field, MissionOptions};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_server::Config;
use mdle_wire::api::{BankEntry, BankQuery, MissionResult};
use mdle_wire::doc::{MissionDoc, Outcome};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::time::Instant;

/// The planner's guide (`--guide map|potential`; the engine's default when absent).
static GUIDE: std::sync::OnceLock<Option<mdle_wire::doc::Guide>> = std::sync::OnceLock::new();

/// The classes of a run, in turn.
const CLASSES: [Class; 4] = [
    Class::ClutterDense,
    Class::Traps,
    Class::ThinWalls,
    Class::Slalom,
];

/// The first `n` fields of a run for `seed`: field k is of class
/// `CLASSES[k % 4]`, the (k / 4)-th field of that class the oracle solves.
fn run_fields(seed: u64, n: usize) -> Vec<(Class, Field)> {
    let mut per_class: Vec<std::vec::IntoIter<fields::Sample>> = CLASSES
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let count = (n + CLASSES.len() - 1 - i) / CLASSES.len();
            let (samples, _) = fields::solvable_fields(c, seed, count);
            assert_eq!(
                samples.len(),
                count,
                "no {count} solvable {c} fields for seed {seed}"
            );
            samples.into_iter()
        })
        .collect();
    (0..n)
        .map(|k| {
            let i = k % CLASSES.len();
            let s = per_class[i].next().expect("counted above");
            (CLASSES[i], s.field)
        })
        .collect()
}

/// The benchmark's PNMR mission on `field`, with the bank options `bank`
/// (`"append"`, `"off"` or an object of thresholds).
fn mission(name: String, field: &Field, bank: serde_json::Value) -> MissionDoc {
    let mut options = MissionOptions::default();
    options.planner.guide = GUIDE.get().copied().flatten();
    let doc = fields::mission_doc(field, &name, &options);
    let mut v = serde_json::to_value(&doc).expect("a mission serializes");
    v["bank"] = bank;
    serde_json::from_value(v).expect("benchmark mission")
}

/// A service in this process on 127.0.0.1, in-memory database, one worker.
async fn service() -> Client {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind 127.0.0.1:0");
    let addr = listener.local_addr().expect("address");
    let config = Config {
        database_url: "sqlite::memory:".into(),
        workers: 1,
        ..Config::default()
    };
    tokio::spawn(async move {
        mdle_server::launch(config, listener, std::future::pending())
            .await
            .expect("server");
    });
    let client = Client::new(format!("http://{addr}"));
    for _ in 0..500 {
        if client.health().await.is_ok() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    client
}

async fn submit(client: &Client, doc: &MissionDoc) -> MissionResult {
    match client.submit(doc, true, None).await.expect("submitted") {
        Submitted::Finished(r) => *r,
        other => panic!("mission did not finish within the wait: {other:?}"),
    }
}

/// Every entry of the bank (pages of 500; bounded by the bank's size).
async fn all_entries(client: &Client) -> Vec<BankEntry> {
    let mut out = Vec::new();
    let mut cursor = None;
    loop {
        let page = client
            .bank(&BankQuery {
                limit: Some(500),
                cursor,
                ..Default::default()
            })
            .await
            .expect("bank page");
        out.extend(page.items);
        match page.next {
            Some(n) => cursor = Some(n),
            None => return out,
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

async fn growth(seed: u64, n: usize, rule: &str, bank: serde_json::Value, verbose: bool) {
    let client = service().await;
    let t0 = Instant::now();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let (mut reached, mut collisions) = (0, 0);
    let mut sizes = Vec::new();
    for (k, (class, field)) in run_fields(seed, n).iter().enumerate() {
        let doc = mission(format!("{class}-{k}"), field, bank.clone());
        let r = submit(&client, &doc).await;
        reached += usize::from(r.outcome == Some(Outcome::GoalReached));
        collisions += usize::from(r.outcome == Some(Outcome::Collision));
        for l in &r.bank_log {
            *reasons.entry(l.reason.as_str().to_string()).or_default() += 1;
        }
        if (k + 1) % (n / 10).max(1) == 0 {
            sizes.push((k + 1, all_entries(&client).await.len()));
        }
    }
    let entries = all_entries(&client).await;
    let used = entries.iter().filter(|e| e.times_used >= 1).count();
    let skills: Vec<&BankEntry> = entries.iter().filter(|e| e.situation.is_some()).collect();
    let skills_used = skills.iter().filter(|e| e.times_used >= 1).count();
    let retired = skills.iter().filter(|e| e.retired).count();
    println!(
        "skills: {} ({:.2} per mission), {skills_used} used by a later mission, {retired} retired; entries per mission {:.2}, share used later {:.3}",
        skills.len(),
        skills.len() as f64 / n as f64,
        entries.len() as f64 / n as f64,
        used as f64 / entries.len().max(1) as f64
    );
    let mut names: BTreeMap<String, usize> = BTreeMap::new();
    for e in &skills {
        let kind = e.name.split('-').take(2).collect::<Vec<_>>().join("-");
        *names.entry(kind).or_default() += 1;
    }
    println!("skill names: {names:?}");
    let seen2 = entries.iter().filter(|e| e.times_seen >= 2).count();
    let behaviors = entries
        .iter()
        .filter(|e| e.kind == mdle_wire::doc::EntryKind::Behavior)
        .count();
    let mut durations: Vec<f64> = entries
        .iter()
        .map(|e| e.core.performance.duration)
        .collect();
    let shortest = durations.iter().cloned().fold(f64::INFINITY, f64::min);
    let med = median(&mut durations);
    println!(
        "\n== growth, {rule}: {n} PNMR missions in {n} fields (seed {seed}), {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    println!("reached {reached}/{n}, collisions {collisions}");
    println!(
        "bank: {} entries ({behaviors} behaviors, {} partial plans); reused (times_used >= 1): {used}; seen more than once: {seen2}",
        entries.len(),
        entries.len() - behaviors
    );
    println!("entry duration: shortest {shortest:.3e} s, median {med:.3} s");
    let mut structures: BTreeMap<String, usize> = BTreeMap::new();
    for e in &entries {
        *structures.entry(structure_of(&e.core.key)).or_default() += 1;
    }
    let mut top: Vec<(&String, &usize)> = structures.iter().collect();
    top.sort_by(|a, b| b.1.cmp(a.1));
    println!("distinct structures: {}", structures.len());
    if verbose {
        for (s, n) in top.iter().take(8) {
            println!("  {n:>5}  {}", s.chars().take(220).collect::<String>());
        }
    }
    let sz: Vec<String> = sizes.iter().map(|(k, s)| format!("{k}:{s}")).collect();
    println!("size after missions: {}", sz.join(" "));
    let rs: Vec<String> = reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("decisions: {}", rs.join(", "));
}

async fn transfer(seed: u64, per_class: usize, bank: serde_json::Value) {
    let learned = service().await;
    let t0 = Instant::now();
    for (k, (class, field)) in run_fields(seed.wrapping_add(1000), 50).iter().enumerate() {
        let doc = mission(format!("learn-{class}-{k}"), field, bank.clone());
        submit(&learned, &doc).await;
    }
    let skills = all_entries(&learned)
        .await
        .iter()
        .filter(|e| e.situation.is_some())
        .count();
    println!("learned with bank {bank}: {skills} skills");
    let size = all_entries(&learned).await.len();
    let empty = service().await;
    let by_effect = effect_pool(&learned).await;
    println!(
        "\n== transfer: a bank learned in 50 fields (seed {}; {size} entries) against an empty bank, {} new fields per class (seed {})",
        seed.wrapping_add(1000),
        per_class,
        seed.wrapping_add(2000)
    );
    println!(
        "{:<10} {:>6} {:>8} {:>10} {:>10} {:>15} {:>6} {:>6}  by effect",
        "class", "fields", "reached", "Θ mean", "Θ median", "Θ range", "drew", "coll."
    );
    println!("(reached: with the learned bank / with the empty one; Θ: learned / empty over the fields both reached;");
    println!(
        " drew: missions whose planner ran at least one bank entry; coll.: collisions in all runs;"
    );
    println!(
        " last column: a pool of {} entries chosen by effect (near=), Θ / Θ empty mean/median (reached))",
        by_effect.len()
    );
    let tests = run_fields(seed.wrapping_add(2000), per_class * CLASSES.len());
    let mut all = Vec::new();
    for (class, name) in CLASSES.iter().enumerate() {
        let mut ratios = Vec::new();
        let (mut drew, mut reached_l, mut reached_e, mut collisions) = (0, 0, 0, 0);
        let (mut ratios_x, mut reached_x) = (Vec::new(), 0);
        for j in 0..per_class {
            let k = j * CLASSES.len() + class;
            let doc = mission(format!("test-{name}-{j}"), &tests[k].1, "off".into());
            let with = submit(&learned, &doc).await;
            let without = submit(&empty, &doc).await;
            let used = with
                .planner
                .as_ref()
                .is_some_and(|p| !p.bank_used.is_empty());
            drew += usize::from(used);
            reached_l += usize::from(with.outcome == Some(Outcome::GoalReached));
            reached_e += usize::from(without.outcome == Some(Outcome::GoalReached));
            let (a, b) = (
                with.performance.map(|p| p.theta).unwrap_or(f64::NAN),
                without.performance.map(|p| p.theta).unwrap_or(f64::NAN),
            );
            // Θ compares missions that did the same task: both reached the goal.
            let both = with.outcome == Some(Outcome::GoalReached)
                && without.outcome == Some(Outcome::GoalReached);
            if both {
                ratios.push(a / b);
            }
            collisions += usize::from(with.outcome == Some(Outcome::Collision))
                + usize::from(without.outcome == Some(Outcome::Collision));
            // The same field with a pool chosen by effect (engine, no service).
            let (o, t) = run_engine(&doc, by_effect.clone());
            collisions += usize::from(o == Some(Outcome::Collision));
            reached_x += usize::from(o == Some(Outcome::GoalReached));
            if o == Some(Outcome::GoalReached) && without.outcome == Some(Outcome::GoalReached) {
                ratios_x.push(t / b);
            }
        }
        all.extend(ratios.iter().copied());
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let (lo, hi) = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                (l.min(*r), h.max(*r))
            });
        let (mean, med, range) = if ratios.is_empty() {
            ("-".to_string(), "-".to_string(), "-".to_string())
        } else {
            (
                format!("{mean:.3}"),
                format!("{:.3}", median(&mut ratios)),
                format!("{lo:.3}-{hi:.3}"),
            )
        };
        let by_effect = if ratios_x.is_empty() {
            "-".to_string()
        } else {
            let m = ratios_x.iter().sum::<f64>() / ratios_x.len() as f64;
            format!("{m:.3}/{:.3} ({reached_x})", median(&mut ratios_x))
        };
        println!(
            "{name:<10} {per_class:>6} {:>8} {mean:>10} {med:>10} {range:>15} {drew:>6} {collisions:>6}  {by_effect}",
            format!("{reached_l}/{reached_e}"),
        );
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    println!(
        "{:<10} {:>6} {:>8} {mean:>10.3} {:>10.3}   ({:.1} s)",
        "all",
        CLASSES.len() * per_class,
        all.len(),
        median(&mut all),
        t0.elapsed().as_secs_f64()
    );
}

/// A pool chosen by effect instead of by Θ: for the displacements a PNMR
/// step makes (a turn-move to a point at distance d in direction φ of the
/// heading, ending heading φ: effect (d cos φ, d sin φ, φ)), the 3 nearest
/// entries of the learned bank (`near=`), d = 1..6 m, 12 directions.
async fn effect_pool(client: &Client) -> Vec<PoolEntry> {
    let mut ids = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for d in 1..=6 {
        for k in 0..12 {
            let phi = -PI + (k as f64 + 0.5) * PI / 6.0;
            let d = d as f64;
            let near = [d * phi.cos(), d * phi.sin(), phi];
            let items = client
                .bank_near(Some("unicycle"), near, None, Some(3))
                .await
                .expect("near query");
            for e in items {
                if ids.insert(e.id) {
                    out.push(PoolEntry {
                        id: e.id,
                        kind: e.kind,
                        body: e.core.body,
                        effect: e.core.effect,
                        performance: e.core.performance,
                    });
                }
            }
        }
    }
    out
}

/// The first mission of `doc` run by the engine itself with the bank pool
/// `pool` (what the service's resolver would hand the planner): (outcome, Θ).
fn run_engine(doc: &MissionDoc, pool: Vec<PoolEntry>) -> (Option<Outcome>, f64) {
    let resolved = Resolved {
        bank_pool: pool,
        ..Default::default()
    };
    let m = document::prepare(doc, &resolved).expect("valid mission");
    let ex = mission::simulate(&m, RunOptions::default());
    (ex.outcome, ex.performance.theta)
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--fields")
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let seed: u64 = arg(&args, "--seed")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let guide = arg(&args, "--guide").map(|g| {
        serde_json::from_value(serde_json::Value::String(g)).expect("--guide map or potential")
    });
    GUIDE.set(guide).expect("set once");
    let per_class: usize = arg(&args, "--transfer")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    println!(
        "command: cargo run --release -p mdle-server --example bank_growth -- {}",
        args[1..].join(" ")
    );
    if !args.iter().any(|a| a == "--no-growth") {
        let verbose = args.iter().any(|a| a == "--verbose");
        growth(
            seed,
            n,
            "default thresholds and groups",
            "append".into(),
            verbose,
        )
        .await;
        if args.iter().any(|a| a == "--skills-only") {
            growth(
                seed,
                n,
                "skills only (bank option steps false)",
                serde_json::json!({"steps": false}),
                verbose,
            )
            .await;
        }
        if args.iter().any(|a| a == "--raw") {
            let raw = serde_json::json!({"min_duration": 0, "min_displacement": 0, "min_turn": 0,
                                         "group_displacement": 0, "group_turn": 0});
            growth(
                seed,
                n,
                "every threshold and tolerance 0 (exact duplicates only)",
                raw,
                verbose,
            )
            .await;
        }
    }
    if per_class > 0 {
        let bank = if args.iter().any(|a| a == "--skills-only") {
            serde_json::json!({"steps": false})
        } else {
            "append".into()
        };
        transfer(seed, per_class, bank).await;
    }
}
