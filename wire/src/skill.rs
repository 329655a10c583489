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
    let ss: f64 = a
        .readings
        .iter()
        .zip(&b.readings)
        .map(|(x, y)| ((x.min(r) - y.min(r)) / r).powi(2))
        .sum();
    let rms = (ss / n as f64).sqrt();
    let bearing = diff(a.goal_bearing, b.goal_bearing) / std::f64::consts::PI;
    let goal = ((a.goal_distance - b.goal_distance).abs() / r).min(1.0);
    rms + bearing + GOAL_DISTANCE_WEIGHT * goal
}

/// Index features of a situation: the goal bearing and the mean of the
/// capped, normalised readings of each quarter of the ring (rays k with
/// ⌊4k/n⌋ = j). They bound [`distance`] from below: with n_min the fewest
/// rays of a quarter, every |Δq_j| ≤ rms · √(n / n_min) and |Δ bearing| ≤
/// π · distance, so the box of [`Features::reach`] round a query holds every
/// situation within that distance of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Features {
    /// Goal bearing, rad.
    pub bearing: f64,
    /// Quarter means of readings / R, each in [0, 1].
    pub quarters: [f64; 4],
}

impl Features {
    /// The features of `s`, if its layout is a ring with as many readings.
    pub fn of(s: &Situation) -> Option<Features> {
        let (n, r) = parse_layout(&s.layout)?;
        if s.readings.len() != n {
            return None;
        }
        let mut sum = [0.0; 4];
        let mut cnt = [0usize; 4];
        for (k, d) in s.readings.iter().enumerate() {
            let j = 4 * k / n;
            sum[j] += d.min(r) / r;
            cnt[j] += 1;
        }
        let mut quarters = [0.0; 4];
        for j in 0..4 {
            quarters[j] = if cnt[j] == 0 {
                1.0
            } else {
                sum[j] / cnt[j] as f64
            };
        }
        Some(Features {
            bearing: s.goal_bearing,
            quarters,
        })
    }

    /// Half-widths `(bearing, quarter)` of the box holding every situation
    /// within `radius` of one with `n` rays (a quarter with no ray, n < 4,
    /// holds 1 for every situation and needs no bound).
    pub fn reach(n: usize, radius: f64) -> (f64, f64) {
        let fewest = (n / 4).max(1) as f64;
        (
            std::f64::consts::PI * radius,
            radius * (n as f64 / fewest).sqrt(),
        )
    }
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

    /// The feature box holds every situation within the radius: random
    /// pairs, the bound checked against the exact distance.
    #[test]
    fn the_feature_box_bounds_the_distance_from_below() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in [3usize, 4, 7, 16] {
            for _ in 0..500 {
                let a = sit(
                    (0..n).map(|_| 6.0 * rnd()).collect(),
                    6.0 * rnd() - 3.0,
                    0.0,
                );
                let b = sit(
                    (0..n).map(|_| 6.0 * rnd()).collect(),
                    6.0 * rnd() - 3.0,
                    0.0,
                );
                let d = distance(&a, &b);
                let (fa, fb) = (Features::of(&a).unwrap(), Features::of(&b).unwrap());
                let (hb, hq) = Features::reach(n, d);
                assert!(diff(fa.bearing, fb.bearing) <= hb + 1e-12);
                for j in 0..4 {
                    assert!(
                        (fa.quarters[j] - fb.quarters[j]).abs() <= hq + 1e-12,
                        "n {n}"
                    );
                }
            }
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
