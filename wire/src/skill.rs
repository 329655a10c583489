//! Skills and the situations they solved (docs/bank.md, "Skills").
//!
//! A **skill** is a bank entry made of several consecutive partial plans of a
//! planner mission that resolved a local situation (a detour: from where the
//! robot stopped getting nearer the goal to where it was nearer again). Its
//! **situation** is what the robot's ring read when the skill began, relative
//! to the heading, with the ring's layout, and where the goal lay. Later
//! missions retrieve skills by the [`distance`] between situations.

use crate::angle::diff;
use serde::{Deserialize, Serialize};

/// What the robot's sensors read when a skill began.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Situation {
    /// The sensor layout, `ring:<count>:<max_range>` ([`layout_key`]): ray k
    /// points 2πk/count from the heading, counter-clockwise, and reads at
    /// most max_range.
    pub layout: String,
    /// The ring's readings, ray 0 (the heading) first.
    pub readings: Vec<f64>,
    /// Bearing of the goal from the heading, rad in (-π, π] (left positive).
    pub goal_bearing: f64,
    /// Distance from the robot's centre to the goal's centre.
    pub goal_distance: f64,
}

/// The layout key of a ring of `count` rays reading at most `max_range`.
pub fn layout_key(count: usize, max_range: f64) -> String {
    format!("ring:{count}:{max_range}")
}

/// The ray count and range of a layout key, if it is one.
pub fn parse_layout(key: &str) -> Option<(usize, f64)> {
    let rest = key.strip_prefix("ring:")?;
    let (n, r) = rest.split_once(':')?;
    let n: usize = n.parse().ok()?;
    let r: f64 = r.parse().ok()?;
    (n > 0 && n <= 4096 && r.is_finite() && r > 0.0).then_some((n, r))
}

/// Weight of the goal-distance term of [`distance`]: the goal's distance
/// matters less than where the walls and the goal are (a detour round a wall
/// is the same detour a little farther from the goal).
pub const GOAL_DISTANCE_WEIGHT: f64 = 0.25;

/// The distance between two situations, 0 for equal ones, +∞ for different
/// layouts:
///
///   rms_k((a_k − b_k) / R) + |Δ goal_bearing| / π + 0.25 · min(1, |Δ goal_distance| / R)
///
/// with readings capped at the range R, the bearing difference wrapped to
/// [0, π]. Each term lies in [0, 1]: a distance of 0.1 is walls a tenth of
/// the range away from each other on average, or the goal 18° apart.
pub fn distance(a: &Situation, b: &Situation) -> f64 {
    let Some((n, r)) = parse_layout(&a.layout) else {
        return f64::INFINITY;
    };
    if a.layout != b.layout || a.readings.len() != n || b.readings.len() != n {
        return f64::INFINITY;
    }
    ring_distance(
        r,
        (&a.readings, a.goal_bearing, a.goal_distance),
        (&b.readings, b.goal_bearing, b.goal_distance),
    )
}

/// [`distance`] between two situations of one ring of range `r`, each given
/// as (readings, goal bearing, goal distance), with readings of equal count:
/// the same arithmetic, for an index that keeps its situations unpacked.
pub fn ring_distance(r: f64, a: (&[f64], f64, f64), b: (&[f64], f64, f64)) -> f64 {
    let ss: f64 =
        a.0.iter()
            .zip(b.0)
            .map(|(x, y)| ((x.min(r) - y.min(r)) / r).powi(2))
            .sum();
    let rms = (ss / a.0.len() as f64).sqrt();
    rms + bearing_term(a.1, b.1) + GOAL_DISTANCE_WEIGHT * goal_term(r, a.2, b.2)
}

/// The goal-bearing term of [`distance`]: |Δ bearing| wrapped to [0, π], over π.
pub fn bearing_term(a: f64, b: f64) -> f64 {
    diff(a, b) / std::f64::consts::PI
}

/// The goal-distance term of [`distance`] before its weight: min(1, |Δ| / R).
pub fn goal_term(r: f64, a: f64, b: f64) -> f64 {
    ((a - b).abs() / r).min(1.0)
}

/// A lower bound of [`ring_distance`] from the goals alone: its last two
/// terms, as it adds them. Rounding is monotone and the readings' term is
/// never negative, so `goal_bound(..) <= ring_distance(..)` holds in floating
/// point too, not only in exact arithmetic.
pub fn goal_bound(r: f64, a: (f64, f64), b: (f64, f64)) -> f64 {
    bearing_term(a.0, b.0) + GOAL_DISTANCE_WEIGHT * goal_term(r, a.1, b.1)
}

/// Parses a `situation=` query value: `goal_bearing,goal_distance,r0,…,r{n-1}`
/// for the ring of `layout` (n readings). The message names what is wrong.
pub fn parse_query(layout: &str, value: &str) -> Result<Situation, String> {
    let Some((n, _)) = parse_layout(layout) else {
        return Err("layout must be ring:<count>:<max_range> (count 1..4096, range > 0)".into());
    };
    let nums: Result<Vec<f64>, _> = value.split(',').map(|v| v.trim().parse::<f64>()).collect();
    let nums = nums.map_err(|_| "situation must be comma-separated numbers".to_string())?;
    if nums.iter().any(|v| !v.is_finite()) {
        return Err("situation must be finite numbers".into());
    }
    if nums.len() != n + 2 {
        return Err(format!(
            "situation must be goal_bearing,goal_distance and {n} readings ({} numbers), got {}",
            n + 2,
            nums.len()
        ));
    }
    if nums[1] < 0.0 || nums[2..].iter().any(|v| *v < 0.0) {
        return Err("situation: goal_distance and readings must be >= 0".into());
    }
    Ok(Situation {
        layout: layout.to_string(),
        goal_bearing: crate::angle::wrap(nums[0]),
        goal_distance: nums[1],
        readings: nums[2..].to_vec(),
    })
}

/// The `situation=` query value of `s` (inverse of [`parse_query`]).
pub fn query_value(s: &Situation) -> String {
    let mut v = vec![s.goal_bearing.to_string(), s.goal_distance.to_string()];
    v.extend(s.readings.iter().map(|r| r.to_string()));
    v.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sit(readings: Vec<f64>, b: f64, g: f64) -> Situation {
        Situation {
            layout: layout_key(readings.len(), 6.0),
            readings,
            goal_bearing: b,
            goal_distance: g,
        }
    }

    /// Worked by hand: one ray of 4 differing by 3 of a range of 6 gives rms
    /// sqrt(0.25/4) = 0.25; bearings 3 and −3 are 2π − 6 apart; goal
    /// distances 10 and 16 are one range apart (capped at 1, weight 0.25).
    #[test]
    fn the_distance_adds_readings_bearing_and_goal() {
        let a = sit(vec![6.0, 6.0, 6.0, 6.0], 3.0, 10.0);
        let b = sit(vec![3.0, 6.0, 6.0, 6.0], -3.0, 16.0);
        let want = 0.25 + (std::f64::consts::TAU - 6.0) / std::f64::consts::PI + 0.25;
        assert!((distance(&a, &b) - want).abs() < 1e-12);
        assert_eq!(distance(&a, &a), 0.0);
        // Readings beyond the range count as the range.
        let c = sit(vec![9.0, 6.0, 6.0, 6.0], 3.0, 10.0);
        assert_eq!(distance(&a, &c), 0.0);
        let mut other = a.clone();
        other.layout = layout_key(4, 8.0);
        assert_eq!(distance(&a, &other), f64::INFINITY);
    }

    proptest::proptest! {
        /// The goals' bound is a true lower bound of the distance, in
        /// floating point (readings beyond the range, any bearings).
        #[test]
        fn the_goal_bound_is_below_the_distance(
            a in proptest::collection::vec(0.0..9.0f64, 16),
            b in proptest::collection::vec(0.0..9.0f64, 16),
            ba in -4.0..4.0f64, bb in -4.0..4.0f64,
            ga in 0.0..50.0f64, gb in 0.0..50.0f64,
        ) {
            let (x, y) = (sit(a, ba, ga), sit(b, bb, gb));
            let d = distance(&x, &y);
            proptest::prop_assert!(goal_bound(6.0, (ba, ga), (bb, gb)) <= d);
            proptest::prop_assert_eq!(
                d,
                ring_distance(6.0, (&x.readings, ba, ga), (&y.readings, bb, gb))
            );
        }
    }

    #[test]
    fn queries_parse_and_print() {
        let s = parse_query("ring:4:6", "0.5,10,1,2,3,4").unwrap();
        assert_eq!(s.readings, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(parse_query("ring:4:6", &query_value(&s)).unwrap(), s);
        assert!(parse_query("ring:4:6", "0.5,10,1,2,3")
            .unwrap_err()
            .contains("6 numbers"));
        assert!(parse_query("ring:4", "0.5").is_err());
        assert!(parse_query("ring:4:6", "a,b").is_err());
        assert!(parse_query("ring:4:6", "0,1,1,2,3,-4").is_err());
    }
}
