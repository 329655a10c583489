//! Example 6.2.3: steering a unicycle through waypoints with one turn-move-turn
//! partial plan per leg,
//! `Γ^p_i = ((±s, |θ_i1|/s) σ_turn (s, d_i/s) σ_move (±s, |θ_i2|/s) σ_turn)`,
//! θ_i1 and θ_i2 wrapped to (-π, π]; a turn of zero angle is left out.

use mdle_wire::doc::{BehaviorItem, PartialPlanDoc, ScaledAtomDoc};

use crate::angle::wrap;

/// The three legs' measures of one partial plan: (θ1, d, θ2).
pub fn leg(from: (f64, f64, f64), to: [f64; 3]) -> (f64, f64, f64) {
    let (dx, dy) = (to[0] - from.0, to[1] - from.1);
    let d = dx.hypot(dy);
    if d == 0.0 {
        return (0.0, 0.0, wrap(to[2] - from.2));
    }
    let dir = dy.atan2(dx);
    (wrap(dir - from.2), d, wrap(to[2] - dir))
}

/// One partial plan per leg from `start` through `waypoints`. `move_atom` and
/// `turn_atom` are the alphabet's atoms (name, T^a) with `u = [1, 0]` and
/// `[0, 1]`; β is set so that β T^a is the leg's duration at `speed`.
pub fn partial_plans(
    start: (f64, f64, f64),
    waypoints: &[[f64; 3]],
    speed: f64,
    (move_atom, move_t): (&str, f64),
    (turn_atom, turn_t): (&str, f64),
) -> Vec<PartialPlanDoc> {
    let mut from = start;
    let mut out = Vec::new();
    for (i, w) in waypoints.iter().enumerate() {
        let (th1, d, th2) = leg(from, *w);
        let mut behaviors = Vec::new();
        let turn = |th: f64| {
            let s = th.signum() * speed;
            BehaviorItem::Atomic(ScaledAtomDoc {
                atom: turn_atom.to_string(),
                alpha: Some(vec![s, s]),
                beta: Some(th.abs() / speed / turn_t),
            })
        };
        if th1 != 0.0 {
            behaviors.push(turn(th1));
        }
        if d > 0.0 {
            behaviors.push(BehaviorItem::Atomic(ScaledAtomDoc {
                atom: move_atom.to_string(),
                alpha: Some(vec![speed, speed]),
                beta: Some(d / speed / move_t),
            }));
        }
        if th2 != 0.0 {
            behaviors.push(turn(th2));
        }
        if behaviors.is_empty() {
            // Already there: a zero turn would be left out, so nothing to do.
            from = (w[0], w[1], w[2]);
            continue;
        }
        out.push(PartialPlanDoc {
            name: format!("leg{}", i + 1),
            description: None,
            behaviors,
            xi: None,
            t: None,
            repeat: false,
            goal: None,
        });
        from = (w[0], w[1], w[2]);
    }
    out
}
