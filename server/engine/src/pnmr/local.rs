//! Planning in the obstacle-free disk (§6.4, §6.5.1): the ring readings, the
//! obstacle-free disk B_ofd, the Coulomb-like potential field whose resultant
//! picks the control point on the disk's circumference, and the velocity
//! scaling g(f_a, f_r).

use super::super::geometry::Point;
use super::alphabet::Ring;
use crate::ksm::Driven;
use std::f64::consts::TAU;

/// The ring readings at one pose: what the planner knows of the obstacles.
#[derive(Clone, Debug)]
pub struct Scan {
    /// Pose (x, y, θ) where the rays were read.
    pub pose: (f64, f64, f64),
    /// Reading of each ray (max_range when nothing is in reach).
    pub d: Vec<f64>,
    /// World angle of each ray.
    pub angle: Vec<f64>,
    /// Reach of the rays.
    pub max_range: f64,
}

impl Scan {
    /// Reads the ring through the mission's scope (`sim.value("sonar_3")`).
    pub fn read(sim: &dyn Driven, ring: &Ring) -> Scan {
        let pose = sim.pose();
        let d = ring
            .rays
            .iter()
            .map(|n| sim.value(n).unwrap_or(ring.max_range))
            .collect();
        let angle = (0..ring.count).map(|k| pose.2 + ring.angle(k)).collect();
        Scan {
            pose,
            d,
            angle,
            max_range: ring.max_range,
        }
    }

    /// The robot's position.
    pub fn at(&self) -> Point {
        Point::new(self.pose.0, self.pose.1)
    }

    /// Boundary points the rays detected (the point charges of §6.5.1).
    pub fn hits(&self) -> impl Iterator<Item = (usize, Point)> + '_ {
        let o = self.at();
        self.d
            .iter()
            .zip(&self.angle)
            .enumerate()
            .filter(|(_, (d, _))| **d < self.max_range)
            .map(move |(k, (d, a))| (k, o + *d * Point::new(a.cos(), a.sin())))
    }

    /// The smallest reading.
    pub fn min(&self) -> f64 {
        self.d.iter().copied().fold(self.max_range, f64::min)
    }

    /// The smallest reading of the rays within `half_width` (radians) of the
    /// world direction `dir`, or of the nearest ray when none is.
    pub fn clear_along(&self, dir: f64, half_width: f64) -> f64 {
        let mut best = (f64::INFINITY, self.max_range);
        let mut m = f64::INFINITY;
        for (d, a) in self.d.iter().zip(&self.angle) {
            let off = crate::angle::wrap(a - dir).abs();
            if off <= half_width {
                m = m.min(*d);
            }
            if off < best.0 {
                best = (off, *d);
            }
        }
        if m.is_finite() {
            m
        } else {
            best.1
        }
    }

    /// The boundary as the rays sample it, for clearance checks: the chord
    /// between consecutive hits whose readings differ by less than `gap`, and
    /// each run of hits extrapolated past its end points along the sampled
    /// boundary up to the next ray (where an unseen corner can be). A vertex
    /// between two rays lies where the extrapolations of its faces meet.
    pub fn edges(&self, gap: f64) -> Vec<(Point, Point)> {
        let n = self.d.len();
        let o = self.at();
        let hit = |k: usize| self.d[k] < self.max_range;
        let pt = |k: usize| o + self.d[k] * Point::new(self.angle[k].cos(), self.angle[k].sin());
        let linked = |a: usize, b: usize| hit(a) && hit(b) && (self.d[a] - self.d[b]).abs() < gap;
        let mut out = Vec::new();
        if n < 2 {
            return out;
        }
        for k in 0..n {
            if !hit(k) {
                continue;
            }
            let (prev, next) = ((k + n - 1) % n, (k + 1) % n);
            let p = pt(k);
            if linked(k, next) {
                out.push((p, pt(next)));
            }
            // Extrapolate the boundary through p toward the neighbouring rays.
            let cap = 1.5 * self.d[k] * self.spacing();
            for (from, toward) in [(prev, next), (next, prev)] {
                if !linked(from, k) {
                    continue;
                }
                let u = p - pt(from);
                let len = u.norm();
                if len <= 1e-12 {
                    continue;
                }
                let u = u / len;
                let r = Point::new(self.angle[toward].cos(), self.angle[toward].sin());
                // p + s u = o + t r  →  s = cross(o − p, r) / cross(u, r)
                let den = u.x * r.y - u.y * r.x;
                let w = o - p;
                let s = if den.abs() > 1e-12 {
                    (w.x * r.y - w.y * r.x) / den
                } else {
                    cap
                };
                let s = if s > 0.0 { s.min(cap) } else { 0.0 };
                if s > 0.0 {
                    out.push((p, p + s * u));
                }
            }
        }
        out
    }

    /// Angular spacing of the rays.
    pub fn spacing(&self) -> f64 {
        TAU / self.d.len().max(1) as f64
    }
}

/// An obstacle-free disk B_ofd: centred at the robot, of the radius within which
/// the robot's centre may move keeping its whole disk (plus ε) off every
/// boundary point the rays see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disk {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius (for the robot's centre).
    pub r: f64,
}

impl Disk {
    /// B_ofd from a scan: radius `min_k d_k − radius − ε`, at least 0.
    pub fn from_scan(scan: &Scan, clearance: f64) -> Disk {
        Disk {
            x: scan.pose.0,
            y: scan.pose.1,
            r: (scan.min() - clearance).max(0.0),
        }
    }
    /// The centre.
    pub fn c(&self) -> Point {
        Point::new(self.x, self.y)
    }
    /// Whether the point lies inside (within `tol`).
    pub fn contains(&self, p: Point, tol: f64) -> bool {
        (p - self.c()).norm() <= self.r + tol
    }
    /// As `[x, y, r]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.r]
    }
}

/// The resultant of the potential field at the robot (§6.5.1).
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// Net attractive force (the goal's negative charge).
    pub fa: Point,
    /// Net repulsive force (the detected boundary points' positive charges).
    pub fr: Point,
}

/// Charges of the field.
#[derive(Clone, Copy, Debug)]
pub struct Charges {
    /// Goal charge magnitude (times the robot's).
    pub goal: f64,
    /// Total obstacle charge spread over the rays (times the robot's).
    pub obstacle: f64,
    /// Robot radius: distances are measured from the robot's boundary.
    pub radius: f64,
}

impl Field {
    /// The Coulomb-like field at the robot (positive charges on the robot and
    /// on the boundary points the rays detect, a negative one on the goal):
    /// the goal pulls with `q_g / min(1, D)²` (constant far away, Coulomb
    /// inside unit distance); each detected point repels with
    /// `w_k q_o / n / δ²`, δ its distance to the robot's disk, and
    /// `w_k = 0.75 + 0.25 cos φ_k` heavier for the forward rays (the charge
    /// depends on the sensor that detected it).
    pub fn at(scan: &Scan, goal: Point, q: Charges) -> Field {
        let x = scan.at();
        let to_goal = goal - x;
        let dg = to_goal.norm();
        let fa = if dg > 1e-12 {
            to_goal / dg * (q.goal / dg.min(1.0).powi(2))
        } else {
            Point::zeros()
        };
        let n = scan.d.len().max(1) as f64;
        let mut fr = Point::zeros();
        for (k, p) in scan.hits() {
            let away = x - p;
            let dist = away.norm();
            if dist <= 1e-12 {
                continue;
            }
            let delta = (dist - q.radius).max(0.05);
            let rel = crate::angle::wrap(scan.angle[k] - scan.pose.2);
            let w = 0.75 + 0.25 * rel.cos();
            fr += away / dist * (w * q.obstacle / n / (delta * delta));
        }
        Field { fa, fr }
    }

    /// Direction of the resultant f_a + f_r (world angle).
    pub fn direction(&self) -> f64 {
        let f = self.fa + self.fr;
        f.y.atan2(f.x)
    }

    /// The velocity scaling g(f_a, f_r) of §6.5.1:
    /// `min(v_max, 1 / (k (|f_a| + |f_r|)))`, floored at `v_min`.
    pub fn speed(&self, v_max: f64, k: f64, v_min: f64) -> f64 {
        let s = self.fa.norm() + self.fr.norm();
        let g = if s * k > 0.0 { 1.0 / (k * s) } else { v_max };
        g.min(v_max).max(v_min.min(v_max))
    }
}

/// The control point: where the resultant's direction meets the disk's circumference.
pub fn control_point(disk: &Disk, dir: f64) -> Point {
    disk.c() + disk.r * Point::new(dir.cos(), dir.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(d: Vec<f64>, pose: (f64, f64, f64)) -> Scan {
        let n = d.len();
        Scan {
            pose,
            angle: (0..n).map(|k| pose.2 + TAU * k as f64 / n as f64).collect(),
            d,
            max_range: 8.0,
        }
    }

    fn q() -> Charges {
        Charges {
            goal: 1.0,
            obstacle: 10.0,
            radius: 0.5,
        }
    }

    #[test]
    fn with_nothing_in_sight_the_field_points_at_the_goal_at_full_speed() {
        let s = scan(vec![8.0; 16], (0.0, 0.0, 0.3));
        let f = Field::at(&s, Point::new(0.0, 10.0), q());
        assert!((f.direction() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(f.speed(2.0, 0.5, 0.1), 2.0);
        let d = Disk::from_scan(&s, 0.75);
        assert_eq!(d.r, 8.0 - 0.75);
        let cp = control_point(&d, f.direction());
        assert!((cp - Point::new(0.0, 7.25)).norm() < 1e-12);
    }

    #[test]
    fn an_obstacle_ahead_deflects_the_field_and_slows_the_robot() {
        // Rays 15, 0, 1 see a wall 2 ahead; the goal is straight ahead, a bit left.
        let mut d = vec![8.0; 16];
        d[0] = 2.0;
        d[1] = 2.0 / (TAU / 16.0).cos();
        d[15] = d[1];
        let s = scan(d, (0.0, 0.0, 0.0));
        let f = Field::at(&s, Point::new(20.0, 1.0), q());
        assert!(f.fr.x < 0.0, "the wall pushes back: {:?}", f.fr);
        assert!(f.speed(2.0, 0.5, 0.1) < 2.0);
        let disk = Disk::from_scan(&s, 0.75);
        assert!((disk.r - 1.25).abs() < 1e-12);
    }

    #[test]
    fn edges_join_a_wall_and_extend_past_its_last_hit() {
        // A wall x = 2 seen by rays 15, 0, 1 only (the others read nothing).
        let mut d = vec![8.0; 16];
        let a = TAU / 16.0;
        d[0] = 2.0;
        d[1] = 2.0 / a.cos();
        d[15] = d[1];
        let s = scan(d, (0.0, 0.0, 0.0));
        let e = s.edges(1.5);
        // Two chords, and the extrapolations past rays 1 and 15 toward rays 2 and 14.
        let reach = e.iter().map(|(_, b)| b.y.abs()).fold(0.0, f64::max);
        assert!(e
            .iter()
            .all(|(p, q)| (p.x - 2.0).abs() < 1e-9 && (q.x - 2.0).abs() < 1e-9));
        assert!(
            reach > 2.0 * a.tan() + 1e-6,
            "the wall is assumed to go on: {e:?}"
        );
    }
}
