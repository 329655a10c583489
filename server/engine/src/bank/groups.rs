//! Where a promoted candidate goes in the bank (docs/bank.md): counted into
//! the entry of its canonical key (`duplicate`), else into the nearest entry
//! of its structure whose effect is within the mission's group tolerances
//! (`near_duplicate`), else stored as a new entry. The store finds the
//! entries (the exact match, the entries of the structure near the effect)
//! and writes what is decided here.

use super::Candidate;
use mdle_wire::api::effect_distance;
use mdle_wire::doc::{DecisionReason, Effect};

/// An entry of the bank the store found for a candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    /// Its id.
    pub id: i64,
    /// Its Θ.
    pub theta: f64,
    /// Its effect.
    pub effect: Effect,
}

/// Where a promoted candidate goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Placement {
    /// Stored as a new entry (`promoted`).
    New,
    /// Counted into entry `id` (`times_seen + 1`): `reason` is `duplicate`
    /// or `near_duplicate`; `replaces` when the candidate's Θ is lower, so
    /// that its execution now represents the entry.
    Join {
        /// The entry.
        id: i64,
        /// `duplicate` or `near_duplicate`.
        reason: DecisionReason,
        /// Whether the candidate's body, measures and source replace the entry's.
        replaces: bool,
        /// The logged reason, for a human.
        message: String,
    },
}

impl Candidate {
    /// Whether its mission gathers near-duplicates at all (a tolerance above 0).
    pub fn groups(&self) -> bool {
        self.group[0] > 0.0 || self.group[1] > 0.0
    }

    /// Whether an effect is within its group tolerances: the planar
    /// displacement within `group[0]`, the turn within `group[1]`.
    pub fn within_group(&self, other: &Effect) -> bool {
        let (me, o) = (&self.core.effect, other);
        let planar = (o.dx - me.dx).hypot(o.dy - me.dy);
        let turn = effect_distance([0.0, 0.0, o.dtheta], [0.0, 0.0, me.dtheta]);
        planar <= self.group[0] && turn <= self.group[1]
    }
}

/// The near-duplicate of `c` among `nearby` (entries of its structure the
/// store found around its effect): the nearest within its tolerances, ties by
/// lowest id; with its distance.
pub fn nearest<'a>(c: &Candidate, nearby: &'a [Found]) -> Option<(&'a Found, f64)> {
    if !c.groups() {
        return None;
    }
    let me = [c.core.effect.dx, c.core.effect.dy, c.core.effect.dtheta];
    nearby
        .iter()
        .filter(|f| c.within_group(&f.effect))
        .map(|f| {
            let d = effect_distance([f.effect.dx, f.effect.dy, f.effect.dtheta], me);
            (f, d)
        })
        .min_by(|(a, da), (b, db)| da.total_cmp(db).then(a.id.cmp(&b.id)))
}

/// Where promoted candidate `c` goes, given the entry of its canonical key
/// (`exact`) and the entries of its structure near its effect (`nearby`).
pub fn place(c: &Candidate, exact: Option<&Found>, nearby: &[Found]) -> Placement {
    let lower = |theta: f64| c.core.performance.theta < theta;
    if let Some(e) = exact {
        let replaces = lower(e.theta);
        return Placement::Join {
            id: e.id,
            reason: DecisionReason::Duplicate,
            replaces,
            message: format!(
                "same canonical key as bank entry {}; {}",
                e.id,
                if replaces {
                    "this execution has a lower Θ and replaces its body"
                } else {
                    "the stored entry keeps its lower or equal Θ"
                }
            ),
        };
    }
    let Some((near, dist)) = nearest(c, nearby) else {
        return Placement::New;
    };
    let replaces = lower(near.theta);
    Placement::Join {
        id: near.id,
        reason: DecisionReason::NearDuplicate,
        replaces,
        message: format!(
            "same structure as bank entry {}, effect {dist:.3e} from it (within {} and {} rad); {}",
            near.id,
            c.group[0],
            c.group[1],
            if replaces {
                "this execution has a lower Θ and now represents the group"
            } else {
                "the representative keeps its lower or equal Θ"
            }
        ),
    }
}

/// The decision when another writer stored the candidate's key first (the
/// store's backstop of its lock): a `duplicate` of entry `id`.
pub fn stored_meanwhile(id: i64) -> (DecisionReason, String) {
    (
        DecisionReason::Duplicate,
        format!("same canonical key as bank entry {id}, stored meanwhile"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::{BankBody, EntryCore, InterruptCounts, Performance};

    fn candidate(effect: Effect, theta: f64, group: [f64; 2]) -> Candidate {
        Candidate {
            structure: "s".into(),
            group,
            core: EntryCore {
                key: "k".into(),
                body: BankBody {
                    atoms: vec![],
                    behavior: None,
                    partial_plan: None,
                    start_readings: None,
                },
                performance: Performance {
                    theta,
                    ..Default::default()
                },
                effect,
                interrupts: InterruptCounts::default(),
                start_state: vec![],
                start_time: 0.0,
                end_state: vec![],
                model: "unicycle".into(),
            },
        }
    }

    fn effect(dx: f64, dy: f64, dtheta: f64) -> Effect {
        Effect { dx, dy, dtheta }
    }

    fn found(id: i64, theta: f64, e: Effect) -> Found {
        Found {
            id,
            theta,
            effect: e,
        }
    }

    #[test]
    fn the_exact_match_wins_and_a_lower_theta_replaces_it() {
        let c = candidate(effect(1.0, 0.0, 0.0), 5.0, [0.1, 0.1]);
        let exact = found(7, 6.0, effect(1.0, 0.0, 0.0));
        let near = [found(3, 1.0, effect(1.0, 0.0, 0.0))];
        match place(&c, Some(&exact), &near) {
            Placement::Join {
                id,
                reason,
                replaces,
                ..
            } => {
                assert_eq!((id, reason, replaces), (7, DecisionReason::Duplicate, true));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_nearest_within_both_tolerances_is_the_group_ties_by_id() {
        let c = candidate(effect(1.0, 0.0, 0.0), 5.0, [0.1, 0.05]);
        let nearby = [
            // Too far in the plane, too much turn, then two at one distance.
            found(1, 9.0, effect(1.2, 0.0, 0.0)),
            found(2, 9.0, effect(1.0, 0.0, 0.2)),
            found(5, 4.0, effect(1.05, 0.0, 0.0)),
            found(4, 4.0, effect(0.95, 0.0, 0.0)),
        ];
        match place(&c, None, &nearby) {
            Placement::Join {
                id,
                reason,
                replaces,
                ..
            } => assert_eq!(
                (id, reason, replaces),
                (4, DecisionReason::NearDuplicate, false)
            ),
            other => panic!("{other:?}"),
        }
        // The turn is compared across ±π.
        let c = candidate(effect(0.0, 0.0, 3.1), 5.0, [0.1, 0.05]);
        let across = [found(8, 9.0, effect(0.0, 0.0, -3.15))];
        assert!(matches!(
            place(&c, None, &across),
            Placement::Join { id: 8, .. }
        ));
    }

    #[test]
    fn without_tolerances_or_neighbours_it_is_new() {
        let c = candidate(effect(1.0, 0.0, 0.0), 5.0, [0.0, 0.0]);
        let nearby = [found(1, 9.0, effect(1.0, 0.0, 0.0))];
        assert_eq!(place(&c, None, &nearby), Placement::New);
        let c = candidate(effect(1.0, 0.0, 0.0), 5.0, [0.1, 0.1]);
        assert_eq!(place(&c, None, &[]), Placement::New);
    }
}
