//! The paper's examples (`examples/*.json`), checked against values derived by
//! hand from the paper's text and the closed-form kinematics, not against what
//! the engine printed.

mod common;

use common::{atoms, load, run};
use mdle_server::engine::bank;
use mdle_wire::doc::{DecisionReason, EntryKind, MissionDoc, NodeKind, Outcome, Reason};
use std::collections::BTreeMap;
use std::f64::consts::PI;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Example 6.2.2, Γ1 (Fig. 6.1), derived by hand. The range ray reads
/// `200 - x` towards W1; forward at 5 u/s is interrupted when it reaches 10,
/// i.e. at x = 190, t = 38. The turn is 90 s at 1 deg/s. Heading -90°: W2 is
/// 130 away, out of range until 100; the interrupt comes at y = -120 after
/// 24 s. Heading 180° and then 90°: nothing in sight, forward runs its full
/// 100 s. The fourth turn is cut at t = 600 by T^p after 68 s.
#[test]
fn gamma1_events_reasons_and_levels() {
    let (_, ex) = run(&load("wander-gamma1.json"));
    assert_eq!(ex.outcome, Some(Outcome::Completed));
    let expected: [(&str, f64, f64, Reason, Option<u8>); 8] = [
        ("forward", 0.0, 38.0, Reason::Interrupt, Some(0)),
        ("turn", 38.0, 128.0, Reason::Timer, Some(0)),
        ("forward", 128.0, 152.0, Reason::Interrupt, Some(0)),
        ("turn", 152.0, 242.0, Reason::Timer, Some(0)),
        ("forward", 242.0, 342.0, Reason::Timer, Some(0)),
        ("turn", 342.0, 432.0, Reason::Timer, Some(0)),
        ("forward", 432.0, 532.0, Reason::Timer, Some(0)),
        ("turn", 532.0, 600.0, Reason::Parent, Some(2)),
    ];
    let got = atoms(&ex);
    assert_eq!(got.len(), expected.len(), "{got:#?}");
    for (e, (name, s, t, r, l)) in got.iter().zip(expected) {
        assert_eq!(e.name, name);
        // Interrupt instants located to 1e-9 s; a few of them accumulate.
        assert!(close(e.start, s, 1e-8) && close(e.end, t, 1e-8), "{e:?}");
        assert_eq!((e.reason, e.level), (r, l), "{e:?}");
    }
    let pp = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::PartialPlan)
        .expect("pp event");
    assert_eq!((pp.reason, pp.level), (Reason::Timer, Some(2)));
    assert_eq!(pp.end, 600.0);
    // Final pose: (-310, 380), heading 90° - 68° = 22°.
    let f = &ex.final_state;
    assert!(
        close(f[0], -310.0, 1e-6) && close(f[1], 380.0, 1e-6),
        "{f:?}"
    );
    assert!(close(
        mdle_server::engine::angle::wrap(f[2]),
        22f64.to_radians(),
        1e-9
    ));
    // T(Γ) = 600, |Γ| = 2 (two atomic behaviors as written), Θ = 602 (τ = 1).
    assert!(close(ex.performance.duration, 600.0, 1e-9));
    assert_eq!(ex.performance.length, 2);
    assert!(close(ex.performance.theta, 602.0, 1e-9));
    assert_eq!(ex.performance.switches, 8);
}

/// The bank after Γ1, by the rule of §6.3: every atomic behavior that ran to
/// its end is promoted (their interrupts count as level 0): forward β=38,
/// turn β=90 (three times: deduplicated), forward β=24, forward β=100 (twice).
/// The last turn was cut by its partial plan's timer: refused, not finished.
/// The partial plan ran to its own timer with level-0 interrupts only: promoted.
#[test]
fn gamma1_bank_decisions() {
    let (m, ex) = run(&load("wander-gamma1.json"));
    let d = bank::decide(&m, &ex).expect("bank rule");
    assert_eq!(d.len(), 9);
    let refused: Vec<_> = d
        .iter()
        .filter(|x| x.reason != DecisionReason::Promoted)
        .collect();
    assert_eq!(refused.len(), 1);
    assert_eq!(
        (refused[0].name.as_str(), refused[0].reason),
        ("turn", DecisionReason::NotFinished)
    );
    let mut by_key: BTreeMap<String, Vec<&bank::Candidate>> = BTreeMap::new();
    for c in d.iter().filter_map(|x| x.candidate.as_ref()) {
        by_key.entry(c.core.key.clone()).or_default().push(c);
    }
    assert_eq!(by_key.len(), 5, "{:#?}", by_key.keys());
    let mut betas: Vec<(String, f64, usize)> = by_key
        .values()
        .filter(|cs| cs[0].core.body.behavior.is_some())
        .map(|cs| {
            let b = cs[0].core.body.behavior.as_ref().unwrap();
            assert_eq!(b.atoms.len(), 1);
            (b.atoms[0].atom.clone(), b.atoms[0].beta.unwrap(), cs.len())
        })
        .collect();
    betas.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let want = [
        ("forward", 24.0, 1),
        ("forward", 38.0, 1),
        ("forward", 100.0, 2),
        ("turn", 90.0, 3),
    ];
    assert_eq!(betas.len(), want.len());
    for (g, w) in betas.iter().zip(want) {
        assert_eq!(g.0, w.0);
        assert!(close(g.1, w.1, 1e-7), "{g:?}");
        assert_eq!(g.2, w.2, "{g:?}");
    }
    // Θ of forward β=38: T = 38, |π| = 1, τ = 1.
    let f38 = by_key
        .values()
        .flatten()
        .find(|c| close(c.core.performance.duration, 38.0, 1e-7))
        .unwrap();
    assert!(close(f38.core.performance.theta, 39.0, 1e-7));
    // Its effect: 190 forward in its start frame.
    assert!(close(f38.core.effect.dx, 190.0, 1e-6) && close(f38.core.effect.dy, 0.0, 1e-9));
    // The partial plan: the unrolled word of 8 atoms, its timer its duration.
    let pp = d.iter().find(|x| x.kind == EntryKind::PartialPlan).unwrap();
    assert_eq!(pp.reason, DecisionReason::Promoted);
    let c = pp.candidate.as_ref().unwrap();
    assert_eq!(c.core.performance.length, 8);
    assert!(close(c.core.performance.theta, 608.0, 1e-7));
    assert_eq!(c.core.interrupts.level0, 2);
    assert_eq!(c.core.interrupts.level1, 0);
}

/// Replaying a cleaned entry from its source start reproduces the source end.
#[test]
fn gamma1_replay_reproduces_end_poses() {
    let doc = load("wander-gamma1.json");
    let (m, ex) = run(&doc);
    for d in bank::decide(&m, &ex).expect("bank rule") {
        let Some(c) = d.candidate else { continue };
        let replay = bank::replay_document(
            &doc,
            &c.core.body,
            c.core.start_state.clone(),
            c.core.start_time,
        );
        let (_, rx) = run(&replay);
        assert_eq!(rx.outcome, Some(Outcome::Completed), "{}", d.name);
        for k in 0..3 {
            assert!(
                close(rx.final_state[k], c.core.end_state[k], 1e-6),
                "{}: {:?} vs {:?}",
                d.name,
                rx.final_state,
                c.core.end_state
            );
        }
        // No interrupt fires earlier than in the source: same duration.
        assert!(
            close(rx.performance.duration, c.core.performance.duration, 1e-8),
            "{}",
            d.name
        );
    }
}

/// Example 6.2.1. Small object for 30 s: σ1 (approach) runs 1 s at a time at
/// speed 0.5 and σ2 is skipped; at t = 30 the object is large: σ1's ξ falls
/// together with its timer (the interrupt wins), σ1 is skipped from then on and
/// σ2 retreats. T^b = 60 ends the behavior. x(t) = 0.5 t up to 30, then back to 0.
#[test]
fn frog_approaches_small_and_retreats_from_large() {
    let (m, ex) = run(&load("frog.json"));
    assert_eq!(ex.outcome, Some(Outcome::Completed));
    assert!(close(ex.final_time, 60.0, 1e-12));
    let a = atoms(&ex);
    let ran = |name: &str| {
        a.iter()
            .filter(|e| e.name == name && e.reason != Reason::Skipped)
            .count()
    };
    let skipped = |name: &str| {
        a.iter()
            .filter(|e| e.name == name && e.reason == Reason::Skipped)
            .count()
    };
    assert_eq!((ran("approach"), ran("retreat")), (30, 30));
    // σ2 is skipped after each of the first 29 approaches (the 30th is followed by
    // a retreat at t = 30); σ1 is skipped before each of the last 29 retreats.
    assert_eq!((skipped("approach"), skipped("retreat")), (29, 29));
    let at30 = a
        .iter()
        .find(|e| e.name == "approach" && e.end == 30.0)
        .unwrap();
    assert_eq!((at30.reason, at30.level), (Reason::Interrupt, Some(0)));
    for e in a
        .iter()
        .filter(|e| e.name == "approach" && e.reason != Reason::Skipped)
    {
        assert!(e.end <= 30.0 + 1e-12);
    }
    for e in a
        .iter()
        .filter(|e| e.name == "retreat" && e.reason != Reason::Skipped)
    {
        assert!(e.start >= 30.0 - 1e-12);
    }
    // Closest approach: x = 15 at t = 30 (the trajectory keeps event instants).
    let max_x = ex.trajectory.iter().map(|r| r[1]).fold(f64::MIN, f64::max);
    assert!(close(max_x, 15.0, 1e-9), "{max_x}");
    assert!(close(ex.final_state[0], 0.0, 1e-9) && ex.final_state[1] == 0.0);
    let b = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::Behavior)
        .unwrap();
    assert_eq!((b.reason, b.level), (Reason::Timer, Some(1)));
    // The bank: π promoted, cleaned to approach β=30 then retreat β=30.
    let d = bank::decide(&m, &ex).expect("bank rule");
    let pi = d.iter().find(|x| x.kind == EntryKind::Behavior).unwrap();
    let c = pi.candidate.as_ref().expect("promoted");
    let w = &c.core.body.behavior.as_ref().unwrap().atoms;
    assert_eq!(w.len(), 2);
    assert_eq!(
        (w[0].atom.as_str(), w[1].atom.as_str()),
        ("approach", "retreat")
    );
    assert!(close(w[0].beta.unwrap(), 30.0, 1e-9) && close(w[1].beta.unwrap(), 30.0, 1e-9));
    // 58 skips and the interrupt at t = 30.
    assert_eq!(c.core.interrupts.level0, 59);
    assert!(close(c.core.performance.theta, 62.0, 1e-9));
}

/// Lesioned pretectum (S_pretectum = 0): σ2 is always inhibited, σ1 always
/// active: the frog approaches the large object too, x = 0.5 t up to t = 60.
#[test]
fn lesioned_frog_approaches_both() {
    let (_, ex) = run(&load("frog-lesion.json"));
    let a = atoms(&ex);
    assert_eq!(
        a.iter()
            .filter(|e| e.name == "retreat" && e.reason != Reason::Skipped)
            .count(),
        0
    );
    assert_eq!(
        a.iter()
            .filter(|e| e.name == "approach" && e.reason != Reason::Skipped)
            .count(),
        60
    );
    assert!(close(ex.final_state[0], 30.0, 1e-9));
    for r in &ex.trajectory {
        assert!(close(r[1], 0.5 * r[0], 1e-9), "{r:?}");
    }
}

/// Example 6.2.3 in closed form: each leg costs |θ1| + d + |θ2| seconds at
/// speed 1 and three scaled atoms; Θ = T + τ|Γ| must also lie within the
/// paper's bound 3n + n(4π + d_max).
#[test]
fn waypoints_theta_in_closed_form_and_within_bound() {
    let doc = load("steer-waypoints.json");
    let (_, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::Completed));
    let wrap = |a: f64| {
        let mut r = (a + PI).rem_euclid(2.0 * PI) - PI;
        if r <= -PI {
            r += 2.0 * PI;
        }
        r
    };
    let wps = [[10.0, 5.0, 1.0], [4.0, 12.0, 3.0], [-3.0, 2.0, -2.0]];
    let (mut pose, mut t, mut len, mut dmax) = ((0.0f64, 0.0f64, 0.0f64), 0.0, 0usize, 0.0f64);
    for w in wps {
        let (dx, dy) = (w[0] - pose.0, w[1] - pose.1);
        let d = dx.hypot(dy);
        let dir = dy.atan2(dx);
        let (t1, t2) = (wrap(dir - pose.2), wrap(w[2] - dir));
        t += t1.abs() + d + t2.abs();
        len += 3;
        dmax = dmax.max(d);
        pose = (w[0], w[1], w[2]);
    }
    let theta = t + len as f64;
    assert!(
        close(ex.performance.duration, t, 1e-9),
        "{} vs {t}",
        ex.performance.duration
    );
    assert_eq!(ex.performance.length, len);
    assert!(close(ex.performance.theta, theta, 1e-9));
    let n = wps.len() as f64;
    assert!(ex.performance.theta <= 3.0 * n + n * (4.0 * PI + dmax));
    // The robot ends on the last waypoint (open-loop turn/move are exact for RK4).
    let f = &ex.final_state;
    assert!(
        close(f[0], -3.0, 1e-9) && close(f[1], 2.0, 1e-9) && close(wrap(f[2]), -2.0, 1e-9),
        "{f:?}"
    );
}

/// Example 6.2.2, Γ2 (Fig. 6.2): at 50 u/s with a range sensor sampled at
/// 10 Hz the robot chatters between "move forward" and "turn right" at the
/// wall, its path runs along the wall, and it never touches it.
#[test]
fn gamma2_chatters_along_the_wall_without_collision() {
    let (_, ex) = run(&load("wander-gamma2.json"));
    assert_eq!(ex.outcome, Some(Outcome::Completed));
    assert!(close(ex.final_time, 60.0, 1e-12));
    let a = atoms(&ex);
    let switches = a.iter().filter(|e| e.reason == Reason::Interrupt).count();
    assert!(switches >= 20, "only {switches} interrupts");
    // Chattering: forward/turn alternating at the sensor's 0.1 s period.
    let short = a
        .iter()
        .filter(|e| e.reason == Reason::Interrupt && close(e.end - e.start, 0.1, 1e-9))
        .count();
    assert!(short >= 10, "only {short} 0.1 s switches");
    // Interrupts come from the 10 Hz samples: they sit on k/10 exactly.
    for e in a.iter().filter(|e| e.reason == Reason::Interrupt) {
        assert!(close(e.end * 10.0, (e.end * 10.0).round(), 1e-6), "{e:?}");
    }
    // Along W1 (x = 200): samples close to it over a long stretch of y.
    let near: Vec<&[f64; 4]> = ex
        .trajectory
        .iter()
        .filter(|r| r[1] > 185.0 && r[1] < 200.0)
        .collect();
    let (ymin, ymax) = near
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), r| (a.min(r[2]), b.max(r[2])));
    assert!(
        ymax - ymin > 80.0,
        "ran along the wall only over {}",
        ymax - ymin
    );
    for r in &ex.trajectory {
        assert!(r[1] < 200.0 && (r[2] > -130.0 || r[1] < -400.0), "{r:?}");
    }
}

/// Every shipped example runs to an outcome (the PNMR one is checked in its own tests).
#[test]
fn every_example_runs() {
    let dir = format!("{}/../examples", env!("CARGO_MANIFEST_DIR"));
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let doc: MissionDoc = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let (_, ex) = run(&doc);
        assert!(ex.outcome.is_some(), "{p:?}");
        assert!(!ex.trajectory.is_empty());
        n += 1;
    }
    assert!(n >= 6);
}
