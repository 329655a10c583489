//! World model update (§6.5.3): what the planner keeps of a world (the
//! obstacle-free disks it explored and the partial plans of its successful
//! plans) and the plan it builds from them by the three shortcut rules:
//! (i) a disk contained in another is redundant; (ii) the straight line from
//! C_i to C_{i+2} lies in B_i ∪ B_{i+1}; (iii) longer straight lines from C_i
//! to C_{i+j+k} lying in the union of the disks. Rules (ii) and (iii) are one
//! test here — a segment lies in the union of the disks — applied to every
//! pair of kept centres (and the new start and goal); the cheapest chain of
//! such segments in Θ is the new plan.

use super::super::geometry::Point;
use super::local::Disk;
pub use mdle_wire::planner::{StoredPlan, WorldMemory};

/// Most disks kept per world (the largest win).
pub const MAX_DISKS: usize = 240;
/// Most links kept per world (the latest win).
pub const MAX_LINKS: usize = 400;
/// Most successful plans kept per world (the latest win).
pub const MAX_PLANS: usize = 2;

/// The planner's reading and update of a [`WorldMemory`] (§6.5.3).
pub trait Remember {
    /// The disks, as [`Disk`]s.
    fn disk_list(&self) -> Vec<Disk>;
    /// The links, as point pairs.
    fn link_list(&self) -> Vec<(Point, Point)>;
    /// Adds explored disks (rule (i) drops the contained ones), the executed
    /// straight moves and, when the mission succeeded, its plan.
    fn merge(&mut self, disks: &[Disk], links: &[[f64; 4]], plan: Option<StoredPlan>);
}

impl Remember for WorldMemory {
    fn disk_list(&self) -> Vec<Disk> {
        self.disks
            .iter()
            .filter(|d| d.iter().all(|v| v.is_finite()) && d[2] > 0.0)
            .map(|d| Disk {
                x: d[0],
                y: d[1],
                r: d[2],
            })
            .collect()
    }

    fn link_list(&self) -> Vec<(Point, Point)> {
        self.links
            .iter()
            .filter(|l| l.iter().all(|v| v.is_finite()))
            .map(|l| (Point::new(l[0], l[1]), Point::new(l[2], l[3])))
            .collect()
    }

    fn merge(&mut self, disks: &[Disk], links: &[[f64; 4]], plan: Option<StoredPlan>) {
        for l in links {
            let known = self.links.iter().any(|k| {
                (k[0] - l[0]).hypot(k[1] - l[1]) < 1e-3 && (k[2] - l[2]).hypot(k[3] - l[3]) < 1e-3
            });
            if !known {
                self.links.push(*l);
            }
        }
        let n = self.links.len();
        if n > MAX_LINKS {
            self.links.drain(..n - MAX_LINKS);
        }
        let mut all = self.disk_list();
        all.extend(disks.iter().copied().filter(|d| d.r > 0.0));
        self.disks = prune(all, MAX_DISKS)
            .into_iter()
            .map(Disk::to_array)
            .collect();
        if let Some(p) = plan {
            self.plans.push(p);
            let n = self.plans.len();
            if n > MAX_PLANS {
                self.plans.drain(..n - MAX_PLANS);
            }
        }
        self.version = 1;
        self.missions += 1;
    }
}

/// Rule (i): drops every disk contained in another; keeps the `cap` largest.
pub fn prune(mut disks: Vec<Disk>, cap: usize) -> Vec<Disk> {
    disks.sort_by(|a, b| b.r.total_cmp(&a.r));
    let mut kept: Vec<Disk> = Vec::new();
    for d in disks {
        let inside = kept
            .iter()
            .any(|k| (k.c() - d.c()).norm() + d.r <= k.r + 1e-9);
        if !inside {
            kept.push(d);
            if kept.len() >= cap {
                break;
            }
        }
    }
    kept
}

/// Whether the segment a-b lies in the union of the disks shrunk by `margin`:
/// the parameter intervals of the segment inside each disk cover [0, 1].
pub fn segment_in_union(a: Point, b: Point, disks: &[Disk], margin: f64) -> bool {
    let ab = b - a;
    let len = ab.norm();
    let mut iv: Vec<(f64, f64)> = Vec::new();
    for d in disks {
        let r = d.r - margin;
        if r <= 0.0 {
            continue;
        }
        if len <= 1e-12 {
            if (a - d.c()).norm() <= r {
                return true;
            }
            continue;
        }
        // |a + s ab − c|² = r²
        let f = a - d.c();
        let qa = ab.norm_squared();
        let qb = 2.0 * f.dot(&ab);
        let qc = f.norm_squared() - r * r;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc <= 0.0 {
            continue;
        }
        let sq = disc.sqrt();
        let (s0, s1) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
        if s1 < 0.0 || s0 > 1.0 {
            continue;
        }
        iv.push((s0.max(0.0), s1.min(1.0)));
    }
    if len <= 1e-12 {
        return false;
    }
    iv.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = 0.0f64;
    for (s0, s1) in iv {
        if s0 > reach + 1e-12 {
            return false;
        }
        reach = reach.max(s1);
        if reach >= 1.0 {
            return true;
        }
    }
    reach >= 1.0
}

/// The cheapest chain of straight segments from `start` to the goal disk
/// (centre, radius) through kept disk centres and link ends: a segment is
/// allowed when it lies in the union of the disks (rules (ii) and (iii); the
/// last one only until it enters the goal disk) or is a link, a move made in
/// full before. The cost of a segment of length d is its Θ as a turn-move
/// partial plan, `d / v + turn / ω + 2τ` (the turn from the incoming direction).
/// `None` when start or goal lies outside the explored region or no chain exists.
pub fn shortcut(
    disks: &[Disk],
    links: &[(Point, Point)],
    start: (f64, f64, f64),
    (goal, goal_r): (Point, f64),
    margin: f64,
    (v, omega, tau): (f64, f64, f64),
) -> Option<Vec<Point>> {
    let s = Point::new(start.0, start.1);
    let near = |a: Point, b: Point| (a - b).norm() <= 1e-6;
    let in_disks = |p: Point| disks.iter().any(|d| (p - d.c()).norm() <= d.r - margin);
    let on_link = |p: Point| links.iter().any(|l| near(p, l.0) || near(p, l.1));
    let reaches_goal = |p: Point| {
        disks
            .iter()
            .any(|d| (p - d.c()).norm() <= d.r - margin + goal_r)
    };
    let goal_link = links
        .iter()
        .any(|l| (l.0 - goal).norm() <= goal_r || (l.1 - goal).norm() <= goal_r);
    if !(in_disks(s) || on_link(s)) || !(reaches_goal(goal) || goal_link) {
        return None;
    }
    // The part of a segment toward the goal that must lie in the union.
    let clip = |a: Point, b: Point, to_goal: bool| -> Point {
        let l = (b - a).norm();
        if to_goal && l > goal_r {
            a + (b - a) * ((l - goal_r) / l)
        } else if to_goal {
            a
        } else {
            b
        }
    };
    let mut nodes = vec![s, goal];
    nodes.extend(disks.iter().map(Disk::c));
    for l in links {
        for p in [l.0, l.1] {
            if !nodes.iter().any(|q| near(*q, p)) {
                nodes.push(p);
            }
        }
    }
    let n = nodes.len();
    let linked = |a: Point, b: Point| {
        links
            .iter()
            .any(|l| (near(a, l.0) && near(b, l.1)) || (near(a, l.1) && near(b, l.0)))
    };
    let goal_linked = |a: Point| {
        links.iter().any(|l| {
            (near(a, l.0) && (l.1 - goal).norm() <= goal_r)
                || (near(a, l.1) && (l.0 - goal).norm() <= goal_r)
        })
    };
    // Dijkstra with the edge test done lazily.
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    let heading = |i: usize, prev: &[usize]| -> f64 {
        if i == 0 {
            start.2
        } else {
            let p = nodes[prev[i]];
            let q = nodes[i];
            (q.y - p.y).atan2(q.x - p.x)
        }
    };
    for _ in 0..n {
        let mut u = usize::MAX;
        for i in 0..n {
            if !done[i] && dist[i].is_finite() && (u == usize::MAX || dist[i] < dist[u]) {
                u = i;
            }
        }
        if u == usize::MAX {
            break;
        }
        done[u] = true;
        if u == 1 {
            break;
        }
        let h = heading(u, &prev);
        for w in 0..n {
            if done[w] {
                continue;
            }
            let d = (nodes[w] - nodes[u]).norm();
            if d <= 1e-9 {
                continue;
            }
            let dir = (nodes[w].y - nodes[u].y).atan2(nodes[w].x - nodes[u].x);
            let turn = crate::angle::wrap(dir - h).abs();
            let c = dist[u] + d / v + turn / omega + 2.0 * tau;
            if c >= dist[w] {
                continue;
            }
            let ok = if w == 1 {
                goal_linked(nodes[u])
                    || segment_in_union(nodes[u], clip(nodes[u], nodes[w], true), disks, margin)
            } else {
                linked(nodes[u], nodes[w]) || segment_in_union(nodes[u], nodes[w], disks, margin)
            };
            if ok {
                dist[w] = c;
                prev[w] = u;
            }
        }
    }
    if !dist[1].is_finite() {
        return None;
    }
    let mut path = vec![goal];
    let mut i = 1;
    for _ in 0..n {
        if i == 0 {
            break;
        }
        i = prev[i];
        path.push(nodes[i]);
    }
    path.reverse();
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(x: f64, y: f64, r: f64) -> Disk {
        Disk { x, y, r }
    }

    #[test]
    fn segment_across_two_overlapping_disks_is_inside() {
        let ds = [d(0.0, 0.0, 2.0), d(3.0, 0.0, 2.0)];
        assert!(segment_in_union(
            Point::new(-1.0, 0.0),
            Point::new(4.5, 0.0),
            &ds,
            0.0
        ));
        assert!(!segment_in_union(
            Point::new(-1.0, 0.0),
            Point::new(5.5, 0.0),
            &ds,
            0.0
        ));
        // Through the lens but off to the side it leaves the union.
        assert!(!segment_in_union(
            Point::new(0.0, 1.9),
            Point::new(3.0, 1.9),
            &ds,
            0.0
        ));
    }

    #[test]
    fn contained_disks_are_pruned() {
        let kept = prune(
            vec![d(0.0, 0.0, 1.0), d(0.5, 0.0, 3.0), d(10.0, 0.0, 1.0)],
            10,
        );
        assert_eq!(kept.len(), 2);
        assert!(kept.iter().all(|k| k.r != 1.0 || k.x == 10.0));
    }

    #[test]
    fn shortcut_cuts_a_chain_of_disks() {
        // A chain along a bent corridor: the straight line from start to goal
        // leaves the union, so the path bends once through a centre.
        let ds = [
            d(0.0, 0.0, 3.0),
            d(4.0, 0.0, 3.0),
            d(8.0, 0.0, 3.0),
            d(8.0, 4.0, 3.0),
            d(8.0, 8.0, 3.0),
        ];
        let p = shortcut(
            &ds,
            &[],
            (0.0, 0.0, 0.0),
            (Point::new(8.0, 8.0), 0.5),
            0.0,
            (1.0, 1.0, 1.0),
        )
        .unwrap();
        assert!(p.len() >= 3, "{p:?}");
        assert_eq!(p[0], Point::new(0.0, 0.0));
        assert_eq!(*p.last().unwrap(), Point::new(8.0, 8.0));
        for w in p.windows(2) {
            assert!(segment_in_union(w[0], w[1], &ds, 0.0));
        }
        assert!(shortcut(
            &ds,
            &[],
            (0.0, 0.0, 0.0),
            (Point::new(20.0, 0.0), 0.5),
            0.0,
            (1.0, 1.0, 1.0)
        )
        .is_none());
    }
}
