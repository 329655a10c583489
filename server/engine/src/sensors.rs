//! Limited-range sensors read at a pose (x, y, θ) against a world's
//! obstacles (docs/mission.md).
//!
//! - `range`: one ray at `angle` from the heading; the distance from the
//!   robot's centre to the first obstacle boundary it hits, or `max_range`
//!   when nothing is within reach. A ray starting inside a solid obstacle
//!   hits that obstacle's boundary from inside (it reads the distance to
//!   where the ray leaves the obstacle); on a boundary it reads 0.
//! - `ring`: `count` such rays evenly spaced from the heading (ray k at
//!   θ + 2πk/count), defining `name_0 … name_{count-1}` and `name`, their
//!   minimum (`max_range` for `count == 0`).
//! - `proximity`: the distance to the nearest obstacle boundary in any
//!   direction (from inside a solid too), capped at `max_range`.
//!
//! Non-finite poses read `max_range`; nothing here panics or allocates
//! while reading.

use super::geometry::{Obstacles, Point};

/// What a sensor measures.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorKind {
    /// One ray at `angle` (radians) from the robot's heading.
    Range {
        /// Angle from the heading, counter-clockwise, in radians.
        angle: f64,
    },
    /// `count` rays evenly spaced around the robot, the first along the heading.
    Ring {
        /// Number of rays.
        count: usize,
    },
    /// Distance to the nearest boundary in any direction.
    Proximity,
}

/// A named limited-range sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensor {
    /// Name of the value (and prefix of a ring's per-ray values).
    pub name: String,
    /// What it measures.
    pub kind: SensorKind,
    /// Reach; readings are capped at it.
    pub max_range: f64,
    /// Sampling rate in Hz, if the sensor is sampled (the executor samples
    /// at k/rate and holds the reading); `None` reads continuously.
    pub rate: Option<f64>,
}

impl Sensor {
    /// Names of the values this sensor defines, in slot order:
    /// Range/Proximity → `[name]`; Ring → `[name, name_0, …, name_{count-1}]`
    /// (the minimum first).
    pub fn value_names(&self) -> Vec<String> {
        let mut v = Vec::with_capacity(self.value_count());
        v.push(self.name.clone());
        if let SensorKind::Ring { count } = self.kind {
            v.extend((0..count).map(|k| format!("{}_{k}", self.name)));
        }
        v
    }

    /// Number of values this sensor defines (the length of [`Sensor::value_names`]).
    pub fn value_count(&self) -> usize {
        match self.kind {
            SensorKind::Ring { count } => count + 1,
            SensorKind::Range { .. } | SensorKind::Proximity => 1,
        }
    }

    /// Reads the sensor at pose (x, y, theta) into `out`, in the order of
    /// [`Sensor::value_names`]. `out` should have `value_count()` slots;
    /// extra slots are left alone and missing ones skipped. No allocation.
    ///
    /// Rings use [`Obstacles::ring_cast`] (directions rotated incrementally,
    /// exact to about 1e-15 per ray).
    pub fn read(&self, world: &Obstacles, x: f64, y: f64, theta: f64, out: &mut [f64]) {
        let max = self.max_range;
        let origin = Point::new(x, y);
        let cast = |d: Point| world.ray_cast(origin, d, max).unwrap_or(max);
        match self.kind {
            SensorKind::Range { angle } => {
                let (s, c) = (theta + angle).sin_cos();
                if let Some(slot) = out.first_mut() {
                    *slot = cast(Point::new(c, s));
                }
            }
            SensorKind::Proximity => {
                if let Some(slot) = out.first_mut() {
                    *slot = world.boundary_distance(origin, max).unwrap_or(max);
                }
            }
            SensorKind::Ring { count } => {
                if out.len() > count {
                    out[0] = world.ring_cast(origin, theta, max, &mut out[1..=count]);
                } else {
                    // Short output: read the rays that fit one by one.
                    let mut min = max;
                    for k in 0..count {
                        let (s, c) =
                            (theta + std::f64::consts::TAU * k as f64 / count as f64).sin_cos();
                        let v = cast(Point::new(c, s));
                        min = min.min(v);
                        if let Some(slot) = out.get_mut(k + 1) {
                            *slot = v;
                        }
                    }
                    if let Some(slot) = out.first_mut() {
                        *slot = min;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::geometry::Shape;
    use super::*;
    use std::f64::consts::TAU;

    fn circle(x: f64, y: f64, r: f64) -> Shape {
        Shape::Circle {
            center: Point::new(x, y),
            radius: r,
        }
    }

    fn sensor(kind: SensorKind, max_range: f64) -> Sensor {
        Sensor {
            name: "s".into(),
            kind,
            max_range,
            rate: None,
        }
    }

    fn read(s: &Sensor, w: &Obstacles, x: f64, y: f64, th: f64) -> Vec<f64> {
        let mut out = vec![-1.0; s.value_count()];
        s.read(w, x, y, th, &mut out);
        out
    }

    #[test]
    fn names_and_counts() {
        let r = sensor(SensorKind::Ring { count: 3 }, 1.0);
        assert_eq!(r.value_names(), ["s", "s_0", "s_1", "s_2"]);
        assert_eq!(r.value_count(), 4);
        let p = sensor(SensorKind::Proximity, 1.0);
        assert_eq!(p.value_names(), ["s"]);
        assert_eq!(p.value_count(), 1);
        let g = sensor(SensorKind::Range { angle: 0.5 }, 1.0);
        assert_eq!(g.value_names(), ["s"]);
        assert_eq!(g.value_count(), 1);
    }

    #[test]
    fn range_reads_wall_or_max() {
        let w = Obstacles::new(vec![Shape::Segment {
            a: Point::new(0.0, 4.0),
            b: Point::new(10.0, 4.0),
        }]);
        let up = sensor(SensorKind::Range { angle: TAU / 4.0 }, 10.0);
        let v = read(&up, &w, 3.0, 1.0, 0.0);
        assert!((v[0] - 3.0).abs() < 1e-12);
        // Heading π/2, sensor at −π/2 from it: looks along +x: nothing.
        let side = sensor(SensorKind::Range { angle: -TAU / 4.0 }, 10.0);
        assert_eq!(read(&side, &w, 3.0, 1.0, TAU / 4.0), [10.0]);
        // Out of reach.
        let short = sensor(SensorKind::Range { angle: TAU / 4.0 }, 2.0);
        assert_eq!(read(&short, &w, 3.0, 1.0, 0.0), [2.0]);
    }

    #[test]
    fn ring_around_single_circle_by_hand() {
        // Robot inside the circle of radius 5 centred at (1, 0), at the origin.
        // Ray at angle φ: m = o − c = (−1, 0), b = m·d = −cos φ,
        // |o + t d − c|² = 25 ⇒ t = cos φ + √(cos² φ + 24).
        let w = Obstacles::new(vec![circle(1.0, 0.0, 5.0)]);
        let s = sensor(SensorKind::Ring { count: 16 }, 100.0);
        let th = 0.3;
        let v = read(&s, &w, 0.0, 0.0, th);
        let mut min = f64::INFINITY;
        for k in 0..16 {
            let phi = th + TAU * k as f64 / 16.0;
            let c = phi.cos();
            let t = c + (c * c + 24.0).sqrt();
            assert!((v[k + 1] - t).abs() < 1e-9, "ray {k}: {} vs {t}", v[k + 1]);
            min = min.min(t);
        }
        assert!((v[0] - min).abs() < 1e-9);

        // From outside: robot at (−5, 0) facing the circle of radius 3 at the origin.
        // Rays within asin(3/5) ≈ 36.87° hit: k = 0, 1, 15; t = 5 cos φ − √(9 − 25 sin² φ).
        let w = Obstacles::new(vec![circle(0.0, 0.0, 3.0)]);
        let s = sensor(SensorKind::Ring { count: 16 }, 30.0);
        let v = read(&s, &w, -5.0, 0.0, 0.0);
        let hit = |phi: f64| 5.0 * phi.cos() - (9.0 - 25.0 * phi.sin().powi(2)).sqrt();
        for k in 0..16 {
            let expected = match k {
                0 => 2.0,
                1 => hit(TAU / 16.0),
                15 => hit(-TAU / 16.0),
                _ => 30.0,
            };
            assert!((v[k + 1] - expected).abs() < 1e-9, "ray {k}");
        }
        assert!((v[0] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn proximity_to_polygon_corner() {
        let w = Obstacles::new(vec![Shape::Polygon {
            points: vec![
                Point::new(0.0, 0.0),
                Point::new(2.0, 0.0),
                Point::new(2.0, 2.0),
                Point::new(0.0, 2.0),
            ],
        }]);
        let s = sensor(SensorKind::Proximity, 10.0);
        let v = read(&s, &w, 5.0, 6.0, 1.0);
        assert!((v[0] - 5.0).abs() < 1e-12);
        assert_eq!(read(&s, &w, 50.0, 6.0, 1.0), [10.0]);
        // Inside the solid: distance to its boundary.
        assert!((read(&s, &w, 1.0, 0.5, 0.0)[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn degenerate_reads_do_not_panic() {
        let w = Obstacles::new(vec![circle(0.0, 0.0, 1.0)]);
        let e = Obstacles::new(vec![]);
        let kinds = [
            SensorKind::Range { angle: 0.0 },
            SensorKind::Range { angle: f64::NAN },
            SensorKind::Ring { count: 0 },
            SensorKind::Ring { count: 7 },
            SensorKind::Proximity,
        ];
        for kind in kinds {
            let s = sensor(kind, 5.0);
            for world in [&w, &e] {
                for (x, y, th) in [
                    (f64::NAN, 0.0, 0.0),
                    (0.0, 0.0, f64::NAN),
                    (f64::INFINITY, 0.0, 0.0),
                    (3.0, 3.0, 1e300),
                ] {
                    for v in read(&s, world, x, y, th) {
                        assert!(v == 5.0 || v.is_nan() || (0.0..=5.0).contains(&v));
                    }
                }
                // Wrong-length outputs are tolerated.
                s.read(world, 0.0, 0.0, 0.0, &mut []);
                s.read(world, 0.0, 0.0, 0.0, &mut [0.0; 20]);
            }
        }
        let s = sensor(SensorKind::Ring { count: 4 }, 5.0);
        assert_eq!(read(&s, &w, f64::NAN, 0.0, 0.0), [5.0; 5]);
        assert_eq!(read(&s, &e, 0.0, 0.0, 0.0), [5.0; 5]);
        let s = sensor(SensorKind::Ring { count: 0 }, 5.0);
        assert_eq!(read(&s, &w, 0.0, 0.0, 0.0), [5.0]);
    }
}
