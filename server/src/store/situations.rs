//! The situation index (docs/bank.md, "Retrieval by situation"): every
//! retrievable skill's situation in memory, per sensor layout, ordered by
//! goal bearing, so that `GET /v1/bank?situation=` is an exact search that
//! reads a fraction of them. The store keeps it in step with the database
//! (`sql/skill_index.rs`); this module holds no SQL.
//!
//! A query walks the skills outward from its own goal bearing, both ways
//! round the circle. [`mdle_wire::skill::goal_bound`] (the bearing and goal-distance terms of
//! the distance) bounds each skill's distance from below, and the bearing
//! term only grows as the walk goes on, so a walk stops once it passes the
//! current `limit`-th nearest (or the tolerance). A skill's readings are
//! compared only when neither that bound nor the one of its eight sector
//! means (a lower bound of the readings' term) already excludes it, and
//! then with an early stop once their sum of squares passes the bound. The answer is the
//! one a scan of every skill by [`mdle_wire::skill::distance`] gives.

use mdle_wire::skill::{
    bearing_term, goal_term, parse_layout, ring_distance, Situation, GOAL_DISTANCE_WEIGHT,
};
use std::collections::{BinaryHeap, HashMap};

/// Slack of a walk's stopping test: more than any rounding of the bearing
/// term (about 1e-16), far less than any distance that matters.
const WALK_SLACK: f64 = 1e-9;

/// One retrievable skill of a layout: its situation (readings capped at the
/// range) and what a query may filter on.
#[derive(Clone, Debug)]
pub struct Skill {
    /// The bank entry's id.
    pub id: i64,
    /// The ring's readings, ray 0 first.
    pub readings: Box<[f64]>,
    /// Goal bearing, rad.
    pub goal_bearing: f64,
    /// Goal distance.
    pub goal_distance: f64,
    /// The entry's model.
    pub model: String,
    /// The entry's kind (`partial_plan` for every skill so far).
    pub kind: String,
    /// The stored alphabet it came from.
    pub alphabet_id: Option<i64>,
    /// The stored world it came from.
    pub world_id: Option<i64>,
}

/// What a query keeps besides the distance (`BankQuery`'s filters).
#[derive(Clone, Debug, Default)]
pub struct Filter<'a> {
    /// Only this model.
    pub model: Option<&'a str>,
    /// Only this kind.
    pub kind: Option<&'a str>,
    /// Only from this alphabet.
    pub alphabet_id: Option<i64>,
    /// Only from this world.
    pub world_id: Option<i64>,
}

impl Filter<'_> {
    fn keeps(&self, s: &Tag) -> bool {
        self.model.is_none_or(|m| m == s.0)
            && self.kind.is_none_or(|k| k == s.1)
            && self.alphabet_id.is_none_or(|a| Some(a) == s.2)
            && self.world_id.is_none_or(|w| Some(w) == s.3)
    }
}

/// What a filter reads of a skill: (model, kind, alphabet_id, world_id).
type Tag = (String, String, Option<i64>, Option<i64>);

/// What a walk reads of each skill, in walk order, apart from its readings.
#[derive(Clone, Copy, Debug)]
struct Hot {
    bearing: f64,
    goal: f64,
    id: i64,
    /// Index of the skill's [`Tag`] in `Ring::tags`.
    tag: u32,
}

/// The skills of one layout, sorted by (goal bearing, id), with their
/// readings copied into one array in that order (`count` per skill), so a
/// walk reads memory in sequence.
#[derive(Debug, Default)]
struct Ring {
    range: f64,
    count: usize,
    skills: Vec<Skill>,
    readings: Vec<f64>,
    /// [`SECTORS`] sector means of each skill's readings over the range.
    sectors: Vec<f64>,
    hot: Vec<Hot>,
    /// The distinct tags of the skills (a filter is judged once per tag).
    tags: Vec<Tag>,
}

/// Sectors of the ring whose mean readings bound the readings' term from
/// below (a sector of n_j rays whose means differ by δ adds at least
/// n_j·δ² to the sum of squares, by Cauchy–Schwarz).
const SECTORS: usize = 8;

/// The sector means of `readings` (capped) over `r`, and the rays of each.
fn sector_means(r: f64, readings: &[f64]) -> ([f64; SECTORS], [f64; SECTORS]) {
    let n = readings.len();
    let (mut sum, mut rays) = ([0.0; SECTORS], [0.0; SECTORS]);
    for (k, x) in readings.iter().enumerate() {
        let j = SECTORS * k / n;
        sum[j] += x.min(r) / r;
        rays[j] += 1.0;
    }
    for j in 0..SECTORS {
        if rays[j] > 0.0 {
            sum[j] /= rays[j];
        }
    }
    (sum, rays)
}

/// The sectors' lower bound of the readings' term (their rms over `r`).
fn sectors_bound(mine: &[f64; SECTORS], rays: &[f64; SECTORS], theirs: &[f64], n: usize) -> f64 {
    let ss: f64 = (0..SECTORS)
        .map(|j| rays[j] * (mine[j] - theirs[j]).powi(2))
        .sum();
    (ss / n as f64).sqrt()
}

/// |a − b| wrapped to [0, π] without a remainder, for bearings in [−π, π]
/// (the exact [`bearing_term`] otherwise), over π: equal to the bearing
/// term but for rounding, which the walk's slack covers.
fn quick_bearing_term(a: f64, b: f64) -> f64 {
    use std::f64::consts::PI;
    if a.abs() > PI || b.abs() > PI {
        return bearing_term(a, b);
    }
    let d = (a - b).abs();
    (if d > PI { 2.0 * PI - d } else { d }) / PI
}

impl Ring {
    /// Sorts the skills and lays out their readings again.
    fn settle(&mut self) {
        self.skills.sort_by(|a, b| {
            a.goal_bearing
                .total_cmp(&b.goal_bearing)
                .then(a.id.cmp(&b.id))
        });
        self.readings.clear();
        self.readings.reserve(self.skills.len() * self.count);
        self.sectors.clear();
        self.sectors.reserve(self.skills.len() * SECTORS);
        self.hot.clear();
        self.tags.clear();
        let mut tags: HashMap<Tag, u32> = HashMap::new();
        for s in &self.skills {
            let tag = (s.model.clone(), s.kind.clone(), s.alphabet_id, s.world_id);
            let next = tags.len() as u32;
            let tag = *tags.entry(tag).or_insert(next);
            self.hot.push(Hot {
                bearing: s.goal_bearing,
                goal: s.goal_distance,
                id: s.id,
                tag,
            });
            self.readings.extend_from_slice(&s.readings);
            self.sectors
                .extend_from_slice(&sector_means(self.range, &s.readings).0);
        }
        let mut by_index: Vec<(u32, Tag)> = tags.into_iter().map(|(t, i)| (i, t)).collect();
        by_index.sort_by_key(|x| x.0);
        self.tags = by_index.into_iter().map(|x| x.1).collect();
    }

    /// The readings of skill `i`.
    fn readings_of(&self, i: usize) -> &[f64] {
        &self.readings[i * self.count..(i + 1) * self.count]
    }
}

/// Whether readings `a` and `b` (capped at `r`) are farther than `rms`
/// (root mean square of the differences over `r`) — a test that stops
/// adding once the sum passes. The partial sums only grow, so "farther"
/// is never said of readings that are not (the caller leaves a slack).
fn readings_beyond(r: f64, a: &[f64], b: &[f64], rms: f64) -> bool {
    let most = rms * rms * a.len() as f64;
    let mut ss = 0.0;
    for (xs, ys) in a.chunks(4).zip(b.chunks(4)) {
        for (x, y) in xs.iter().zip(ys) {
            ss += ((x - y) / r).powi(2);
        }
        if ss > most {
            return true;
        }
    }
    false
}

/// Every retrievable skill's situation, by layout, as of a version of the
/// database's change log (`skill_index_version`).
#[derive(Debug, Default)]
pub struct SituationIndex {
    /// The change-log version this index reflects; `None` before it is
    /// first loaded.
    pub version: Option<i64>,
    rings: HashMap<String, Ring>,
    /// Layout of each skill held, by id (for removals).
    layouts: HashMap<i64, String>,
}

/// A candidate of the `limit` nearest: ordered by (distance, id), so the
/// heap's top is the one a nearer skill displaces.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Near(f64, i64);

impl Eq for Near {}
impl PartialOrd for Near {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Near {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

impl SituationIndex {
    /// Number of skills held.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.layouts.len()
    }

    /// Whether no skill is held.
    #[cfg(test)]
    pub fn is_empty(&self) -> bool {
        self.layouts.is_empty()
    }

    /// Forgets every skill (before a full load).
    pub fn clear(&mut self) {
        self.rings.clear();
        self.layouts.clear();
    }

    /// Sets the skills of the given ids as the database now has them: each
    /// `(id, Some(layout, skill))` is held (replacing what was), each
    /// `(id, None)` (retired, or not a skill) is dropped. Order-free and
    /// idempotent, so a change seen twice does no harm.
    pub fn apply(&mut self, changes: Vec<(i64, Option<(String, Skill)>)>) {
        let mut dropped: HashMap<String, Vec<i64>> = HashMap::new();
        let mut added: HashMap<String, Vec<Skill>> = HashMap::new();
        for (id, now) in changes {
            if let Some(layout) = self.layouts.remove(&id) {
                dropped.entry(layout).or_default().push(id);
            }
            if let Some((layout, skill)) = now {
                let Some((count, range)) = parse_layout(&layout) else {
                    continue;
                };
                if skill.readings.len() != count {
                    continue;
                }
                self.layouts.insert(id, layout.clone());
                let ring = self.rings.entry(layout.clone()).or_insert_with(|| Ring {
                    range,
                    count,
                    ..Default::default()
                });
                ring.range = range;
                let mut skill = skill;
                for r in skill.readings.iter_mut() {
                    *r = r.min(range);
                }
                added.entry(layout).or_default().push(skill);
            }
        }
        let mut touched = std::collections::HashSet::new();
        for (layout, ids) in dropped {
            if let Some(ring) = self.rings.get_mut(&layout) {
                let ids: std::collections::HashSet<i64> = ids.into_iter().collect();
                ring.skills.retain(|s| !ids.contains(&s.id));
                touched.insert(layout);
            }
        }
        for (layout, skills) in added {
            if let Some(ring) = self.rings.get_mut(&layout) {
                ring.skills.extend(skills);
                touched.insert(layout);
            }
        }
        for layout in touched {
            if let Some(ring) = self.rings.get_mut(&layout) {
                ring.settle();
            }
        }
        self.rings.retain(|_, r| !r.skills.is_empty());
    }

    /// `(distance, id)` of the skills of `q`'s layout passing `filter`
    /// nearest `q`, nearest first (ties by id), at most `limit`, and with a
    /// `radius` only those within it. Exact: the same answer as ordering
    /// every skill by [`mdle_wire::skill::distance`] to `q`.
    pub fn nearest(
        &self,
        q: &Situation,
        filter: &Filter<'_>,
        limit: usize,
        radius: Option<f64>,
    ) -> Vec<(f64, i64)> {
        let Some(ring) = self.rings.get(&q.layout) else {
            return Vec::new();
        };
        if limit == 0 || q.readings.len() != ring.count {
            return Vec::new();
        }
        let radius = radius.unwrap_or(f64::INFINITY);
        let skills = &ring.hot;
        let n = skills.len();
        let start = skills.partition_point(|s| s.bearing < q.goal_bearing);
        let keeps: Vec<bool> = ring.tags.iter().map(|t| filter.keeps(t)).collect();
        let mut best: BinaryHeap<Near> = BinaryHeap::with_capacity(limit + 1);
        let bound = |best: &BinaryHeap<Near>| match best.peek() {
            Some(top) if best.len() >= limit => top.0.min(radius),
            _ => radius,
        };
        // The query's readings capped, as the skills' are.
        let mine: Vec<f64> = q.readings.iter().map(|r| r.min(ring.range)).collect();
        let (my_sectors, rays) = sector_means(ring.range, &mine);
        // The walks: `right` steps taken up from `start`, `left` down from
        // `start - 1`, both round the circle; together at most n steps.
        let (mut right, mut left) = (0usize, 0usize);
        let at = |steps: usize, up: bool| {
            if up {
                (start + steps) % n
            } else {
                (start + n - 1 - steps % n) % n
            }
        };
        // The bearing term of the next skill each way (None: that walk is
        // done), computed once per skill.
        let term = |steps: usize, up: bool| {
            quick_bearing_term(q.goal_bearing, skills[at(steps, up)].bearing)
        };
        let (mut next_r, mut next_l) = (Some(term(0, true)), Some(term(0, false)));
        while right + left < n {
            let up = match (next_r, next_l) {
                (Some(a), Some(b)) => a <= b,
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => break,
            };
            let t = if up { next_r } else { next_l }.unwrap_or(f64::INFINITY);
            let cut = bound(&best);
            if t > cut + WALK_SLACK {
                // Every skill further this way lies farther round (the
                // module's docs): this walk is done.
                if up {
                    next_r = None;
                } else {
                    next_l = None;
                }
                continue;
            }
            let i = at(if up { right } else { left }, up);
            if up {
                right += 1;
                next_r = Some(term(right, true));
            } else {
                left += 1;
                next_l = Some(term(left, false));
            }
            let s = &skills[i];
            // goal_bound with the bearing term at hand (less the slack).
            let lb = t - WALK_SLACK
                + GOAL_DISTANCE_WEIGHT * goal_term(ring.range, q.goal_distance, s.goal);
            if lb > cut || !keeps[s.tag as usize] {
                continue;
            }
            let room = cut - lb + WALK_SLACK;
            let sectors = &ring.sectors[i * SECTORS..(i + 1) * SECTORS];
            if sectors_bound(&my_sectors, &rays, sectors, ring.count) > room {
                continue;
            }
            let theirs = ring.readings_of(i);
            if readings_beyond(ring.range, &mine, theirs, room) {
                continue;
            }
            let d = ring_distance(
                ring.range,
                (&mine, q.goal_bearing, q.goal_distance),
                (theirs, s.bearing, s.goal),
            );
            if d > radius {
                continue;
            }
            let cand = Near(d, s.id);
            if best.len() < limit {
                best.push(cand);
            } else if best.peek().is_some_and(|top| cand < *top) {
                best.pop();
                best.push(cand);
            }
        }
        let mut out: Vec<(f64, i64)> = best.into_iter().map(|c| (c.0, c.1)).collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::skill::{distance, layout_key};

    fn skill(id: i64, s: &Situation, model: &str) -> (i64, Option<(String, Skill)>) {
        (
            id,
            Some((
                s.layout.clone(),
                Skill {
                    id,
                    readings: s.readings.clone().into(),
                    goal_bearing: s.goal_bearing,
                    goal_distance: s.goal_distance,
                    model: model.into(),
                    kind: "partial_plan".into(),
                    alphabet_id: None,
                    world_id: (id % 3 == 0).then_some(7),
                },
            )),
        )
    }

    fn situation(n: usize, v: &[f64], b: f64, g: f64) -> Situation {
        Situation {
            layout: layout_key(n, 6.0),
            readings: v.to_vec(),
            goal_bearing: b,
            goal_distance: g,
        }
    }

    /// Brute force: every held situation by the documented distance.
    fn scan(
        all: &[(i64, Situation, String)],
        q: &Situation,
        f: &Filter<'_>,
        limit: usize,
        radius: Option<f64>,
    ) -> Vec<(f64, i64)> {
        let mut v: Vec<(f64, i64)> = all
            .iter()
            .filter(|(id, _, m)| {
                f.model.is_none_or(|x| x == m) && f.world_id.is_none_or(|w| id % 3 == 0 && w == 7)
            })
            .map(|(id, s, _)| (distance(q, s), *id))
            .filter(|(d, _)| d.is_finite() && radius.is_none_or(|r| *d <= r))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.truncate(limit);
        v
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The walk finds what a scan of every skill finds, for the nearest
        /// and within a radius, with filters, after removals; bearings
        /// coarse so that ties and equal bearings occur.
        #[test]
        fn the_walk_finds_what_a_scan_finds(
            raw in proptest::collection::vec(
                (proptest::collection::vec(0u8..8, 4), -4i8..=4, 0u8..10, proptest::bool::ANY), 1..120),
            queries in proptest::collection::vec(
                (proptest::collection::vec(0u8..8, 4), -4i8..=4, 0u8..10), 1..6),
            limit in 1usize..12,
            radius in proptest::option::of(0.0..1.5f64),
            drop_every in 2i64..7,
        ) {
            let mut idx = SituationIndex::default();
            let mut all = Vec::new();
            let mut changes = Vec::new();
            for (i, (v, b, g, other)) in raw.iter().enumerate() {
                let v: Vec<f64> = v.iter().map(|x| f64::from(*x)).collect();
                let s = situation(4, &v, f64::from(*b) * 0.785, f64::from(*g));
                let model = if *other { "point2d" } else { "unicycle" };
                changes.push(skill(i as i64 + 1, &s, model));
                all.push((i as i64 + 1, s, model.to_string()));
            }
            idx.apply(changes);
            let gone: Vec<_> = all.iter().filter(|a| a.0 % drop_every == 0).map(|a| (a.0, None)).collect();
            idx.apply(gone);
            all.retain(|a| a.0 % drop_every != 0);
            proptest::prop_assert_eq!(idx.len(), all.len());
            for (v, b, g) in &queries {
                let v: Vec<f64> = v.iter().map(|x| f64::from(*x)).collect();
                let q = situation(4, &v, f64::from(*b) * 0.785, f64::from(*g));
                for f in [
                    Filter::default(),
                    Filter { model: Some("unicycle"), ..Default::default() },
                    Filter { world_id: Some(7), ..Default::default() },
                ] {
                    proptest::prop_assert_eq!(
                        idx.nearest(&q, &f, limit, radius),
                        scan(&all, &q, &f, limit, radius)
                    );
                }
            }
        }
    }

    /// Another layout finds nothing; a wrong count of readings nothing.
    #[test]
    fn other_layouts_find_nothing() {
        let mut idx = SituationIndex::default();
        let s = situation(4, &[1.0, 2.0, 3.0, 4.0], 0.0, 5.0);
        idx.apply(vec![skill(1, &s, "unicycle")]);
        assert_eq!(idx.nearest(&s, &Filter::default(), 5, None), vec![(0.0, 1)]);
        let mut other = s.clone();
        other.layout = layout_key(4, 8.0);
        assert!(idx.nearest(&other, &Filter::default(), 5, None).is_empty());
        idx.apply(vec![(1, None)]);
        assert!(idx.is_empty());
        assert!(idx.nearest(&s, &Filter::default(), 5, None).is_empty());
    }
}
