//! The PNMR alphabet (§6.5, docs/planners.md): `move`, its reversed twin `move_back`
//! and `turn`, every moving atom guarded by the collision interrupt ξ_nc of
//! eq. (11), and the partial plans built from them (turn-move, move, and the
//! reversal of Remark 6.5.2).

use super::super::language::Atom;
use crate::angle::wrap;
use crate::ksm::Driven;
use mdle_wire::doc::{AtomDoc, BehaviorItem, ExprSrc, NodeKind, PartialPlanDoc, ScaledAtomDoc};
use std::f64::consts::TAU;
use std::sync::Arc;

/// Name of the forward move atom σ_move = ((1, 0), ξ_nc^front, 1).
pub const MOVE: &str = "move";
/// Name of the reversed twin σ_move⁻ = ((−1, 0), ξ_nc^rear, 1): (α, β)σ_move⁻
/// runs the controls of (−α, β)σ_move, guarded by the rays that look the way
/// it goes.
pub const MOVE_BACK: &str = "move_back";
/// Name of the turn atom σ_turn = ((0, 1), true, 1); turning in place cannot
/// bring the robot's disk closer to anything, so it needs no ξ_nc.
pub const TURN: &str = "turn";

/// One scaled atom of a generated partial plan: (α, β)σ.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Atom name.
    pub atom: String,
    /// α.
    pub alpha: [f64; 2],
    /// β (every PNMR atom has T^a = 1 s, so β is the duration in seconds).
    pub beta: f64,
}

impl Step {
    /// `(±ω, |ψ|/ω)σ_turn`: turn by ψ at rate ω.
    pub fn turn(psi: f64, omega: f64) -> Step {
        Step {
            atom: TURN.into(),
            alpha: [1.0, psi.signum() * omega],
            beta: psi.abs() / omega,
        }
    }
    /// `(v, d/v)σ_move`: move forward by d at speed v.
    pub fn forward(d: f64, v: f64) -> Step {
        Step {
            atom: MOVE.into(),
            alpha: [v, 1.0],
            beta: d / v,
        }
    }
    fn doc(&self) -> BehaviorItem {
        BehaviorItem::Atomic(ScaledAtomDoc {
            atom: self.atom.clone(),
            alpha: Some(self.alpha.to_vec()),
            beta: Some(self.beta),
        })
    }
}

/// Θ(Γ^p) = T + τ|Γ^p| of a word of scaled atoms, eq. (5), as planned.
pub fn theta(steps: &[Step], tau: f64) -> f64 {
    steps.iter().map(|s| s.beta).sum::<f64>() + tau * steps.len() as f64
}

/// The ring sensor the planner reads and the collision interrupts built on it.
#[derive(Clone, Debug)]
pub struct Ring {
    /// Sensor name (rays are `name_k`).
    pub name: String,
    /// Number of rays.
    pub count: usize,
    /// Reach of the rays.
    pub max_range: f64,
    /// Ray names, cached.
    pub rays: Vec<String>,
}

impl Ring {
    /// Angle of ray `k` relative to the heading.
    pub fn angle(&self, k: usize) -> f64 {
        TAU * k as f64 / self.count as f64
    }

    /// ξ_nc of eq. (11) for motion along the heading (`front`) or against it.
    /// Ray k at angle φ from the direction of motion (|φ| < 90°) reading d
    /// sees a boundary point d|sin φ| to the side and d cos φ ahead; ξ_nc
    /// falls when such a point lies in the swept corridor (side < c, c =
    /// robot radius + ε) less than c + `brake` ahead, i.e. when
    /// `d ≤ min(c / |sin φ|, (c + brake) / cos φ)`: a point within c of the
    /// robot's centre always makes it fall. With no such ray, the ring's minimum.
    pub fn xi_nc(&self, front: bool, clearance: f64, brake: f64) -> String {
        let terms: Vec<String> = (0..self.count)
            .filter_map(|k| {
                let a = self.angle(k) + if front { 0.0 } else { std::f64::consts::PI };
                let (s, c) = a.sin_cos();
                if c <= 1e-9 {
                    return None;
                }
                let side = if s.abs() > 1e-9 {
                    clearance / s.abs()
                } else {
                    f64::INFINITY
                };
                let thr = side.min((clearance + brake) / c);
                Some(format!("{} > {thr:?}", self.rays[k]))
            })
            .collect();
        if terms.is_empty() {
            format!("{} > {clearance:?}", self.name)
        } else {
            terms.join(" && ")
        }
    }
}

/// The planner's alphabet, compiled against the mission's scope.
#[derive(Clone)]
pub struct Alphabet {
    /// The definitions (reported in `atoms`, read back by the bank rule).
    pub docs: Vec<AtomDoc>,
    /// Compiled atoms (the PNMR ones first, then any bank atoms added).
    pub atoms: Vec<Arc<Atom>>,
}

impl Alphabet {
    /// σ_move, σ_move⁻ and σ_turn with ξ_nc at `clearance` (and `brake` ahead;
    /// σ_move⁻ at `back`, no brake).
    /// With a proximity sensor `(name, floor)`, σ_move's ξ_nc also requires
    /// `name > floor`: eq. (11) read literally (no boundary point within ε of
    /// the robot's disk, in any direction), which also catches the thin walls
    /// that slip between the rays. σ_move⁻ only retraces paths already run, so
    /// its rear rays suffice, with a narrower corridor and no brake: a retrace
    /// must get back to where a move began, which may lie within the brake of
    /// a boundary behind it (a move away from a wall) or just inside the
    /// corridor of a point beside it, or the retrace falls short and what
    /// follows it runs from the wrong place.
    pub fn new(
        sim: &dyn Driven,
        ring: &Ring,
        (clearance, brake, back): (f64, f64, f64),
        proximity: Option<(&str, f64)>,
    ) -> Result<Alphabet, String> {
        let mut front = ring.xi_nc(true, clearance, brake);
        if let Some((name, floor)) = proximity {
            front = format!("{front} && {name} > {floor:?}");
        }
        let atom = |name: &str, u: [f64; 2], xi: Option<String>, description: &str| AtomDoc {
            name: name.into(),
            description: Some(description.into()),
            u: u.iter().map(|&v| ExprSrc::Number(v)).collect(),
            xi: xi.map(ExprSrc::Text),
            t: 1.0,
        };
        let docs = vec![
            atom(
                MOVE,
                [1.0, 0.0],
                Some(front),
                "PNMR move, guarded by the collision interrupt ξ_nc (eq. 11) on the forward rays",
            ),
            atom(
                MOVE_BACK,
                [-1.0, 0.0],
                Some(ring.xi_nc(false, back, 0.0)),
                "PNMR reversed move (−α scaling of move, Remark 6.5.2), ξ_nc on the rear rays",
            ),
            atom(TURN, [0.0, 1.0], None, "PNMR turn in place"),
        ];
        let atoms = sim
            .mission()
            .build_atoms(&docs)
            .map_err(|e| format!("the PNMR alphabet does not compile: {e}"))?;
        Ok(Alphabet { docs, atoms })
    }

    /// Adds atom definitions (from a bank entry); returns the names they got,
    /// reusing an identical definition already present, otherwise `prefix_name`.
    pub fn add(&mut self, sim: &dyn Driven, defs: &[AtomDoc], prefix: &str) -> Option<Vec<String>> {
        let mut names = Vec::new();
        let mut new_docs = Vec::new();
        for d in defs {
            let same = |o: &AtomDoc| o.u == d.u && o.xi == d.xi && o.t == d.t;
            if let Some(o) = self.docs.iter().chain(new_docs.iter()).find(|o| same(o)) {
                names.push(o.name.clone());
                continue;
            }
            let mut d2 = d.clone();
            d2.name = format!("{prefix}_{}", d.name);
            names.push(d2.name.clone());
            new_docs.push(d2);
        }
        if !new_docs.is_empty() {
            let mut all = self.docs.clone();
            all.extend(new_docs.iter().cloned());
            // The whole alphabet must stay valid (unique, independent atoms).
            let atoms = sim.mission().build_atoms(&all).ok()?;
            self.docs = all;
            self.atoms = atoms;
        }
        Some(names)
    }
}

/// A partial plan document from a word of scaled atoms (each an atomic behavior).
pub fn partial_plan_doc(name: String, steps: &[Step], description: &str) -> PartialPlanDoc {
    PartialPlanDoc {
        name,
        description: Some(description.into()),
        behaviors: steps.iter().map(Step::doc).collect(),
        xi: None,
        t: None,
        repeat: false,
        goal: None,
    }
}

/// The turn-move partial plan steering from `pose` to the point `to`
/// (Example 6.2.3 without its last turn): turn by ψ, move by d.
pub fn turn_move(pose: (f64, f64, f64), to: (f64, f64), v: f64, omega: f64) -> Vec<Step> {
    let (dx, dy) = (to.0 - pose.0, to.1 - pose.1);
    let d = dx.hypot(dy);
    let mut steps = Vec::new();
    if d <= 1e-9 {
        return steps;
    }
    let psi = wrap(dy.atan2(dx) - pose.2);
    if psi.abs() > 1e-9 {
        steps.push(Step::turn(psi, omega));
    }
    steps.push(Step::forward(d, v));
    steps
}

/// The pose reached by an open-loop word from `pose` when nothing interrupts it.
pub fn predict(pose: (f64, f64, f64), steps: &[Step]) -> (f64, f64, f64) {
    let (mut x, mut y, mut th) = pose;
    for s in steps {
        match s.atom.as_str() {
            TURN => th = wrap(th + s.alpha[1] * s.beta),
            MOVE => {
                x += s.alpha[0] * s.beta * th.cos();
                y += s.alpha[0] * s.beta * th.sin();
            }
            MOVE_BACK => {
                x -= s.alpha[0] * s.beta * th.cos();
                y -= s.alpha[0] * s.beta * th.sin();
            }
            _ => {}
        }
    }
    (x, y, th)
}

/// Remark 6.5.2: the reversal of the executed partial plan `p` — its executed
/// atoms in reverse order with −α scaling (σ_turn with −α; σ_move by σ_move⁻
/// with the same α, which is −α applied to U_move) and β set to the executed
/// durations, so that on the drift-free unicycle it retraces the path exactly.
/// `None` when an atom of it has no reversal in the PNMR alphabet.
pub fn reversal(sim: &dyn Driven, p: usize) -> Option<Vec<Step>> {
    let mut steps = Vec::new();
    for e in sim.events().iter().rev() {
        if e.kind != NodeKind::Atom || e.path.first() != Some(&p) {
            continue;
        }
        let dur = e.end - e.start;
        if dur <= 0.0 {
            continue;
        }
        let alpha = e.alpha.as_ref()?;
        let a = [*alpha.first()?, *alpha.get(1)?];
        let step = match e.name.as_str() {
            TURN => Step {
                atom: TURN.into(),
                alpha: [-a[0], -a[1]],
                beta: dur,
            },
            MOVE => Step {
                atom: MOVE_BACK.into(),
                alpha: a,
                beta: dur,
            },
            MOVE_BACK => Step {
                atom: MOVE.into(),
                alpha: a,
                beta: dur,
            },
            _ => return None,
        };
        steps.push(step);
    }
    Some(steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> Ring {
        Ring {
            name: "s".into(),
            count: 16,
            max_range: 8.0,
            rays: (0..16).map(|k| format!("s_{k}")).collect(),
        }
    }

    #[test]
    fn xi_nc_guards_the_swept_corridor_of_the_forward_rays() {
        let x = ring().xi_nc(true, 0.75, 0.5);
        let terms: Vec<&str> = x.split(" && ").collect();
        // Rays at 0, ±22.5°, ±45°, ±67.5°: seven terms, none for the side or rear rays.
        assert_eq!(terms.len(), 7, "{x}");
        assert!(terms.contains(&"s_0 > 1.25"), "{x}");
        // At 67.5° a hit is in the corridor when d sin φ < 0.75.
        let side = 0.75 / (3.0 * TAU / 16.0).sin();
        assert!(!x.contains("s_4 ") && !x.contains("s_12 "), "{x}");
        assert!(x.contains(&format!("s_3 > {side:?}")), "{x}");
        let back = ring().xi_nc(false, 0.75, 0.5);
        assert!(
            back.contains("s_8 > 1.25") && !back.contains("s_0 >"),
            "{back}"
        );
    }

    #[test]
    fn turn_move_reaches_its_point_and_predict_agrees() {
        let from = (1.0, 2.0, 0.3);
        let steps = turn_move(from, (4.0, 6.0), 2.0, 1.5);
        assert_eq!(steps.len(), 2);
        let end = predict(from, &steps);
        assert!((end.0 - 4.0).abs() < 1e-12 && (end.1 - 6.0).abs() < 1e-12);
        assert!((theta(&steps, 1.0) - (steps[0].beta + 2.5 + 2.0)).abs() < 1e-12);
        // Already facing it: move alone.
        assert_eq!(turn_move((0.0, 0.0, 0.0), (3.0, 0.0), 1.0, 1.0).len(), 1);
        assert!(turn_move((0.0, 0.0, 0.0), (0.0, 0.0), 1.0, 1.0).is_empty());
    }
}
