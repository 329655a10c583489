//! The oracle: the shortest path a field allows, known only to benchmarks
//! (never to a planner).
//!
//! It plans for the robot's disk inflated by the clearance, radius
//! [`ROBOT_RADIUS`] + [`CLEARANCE`] = 1 m, so every passage it uses is at
//! least 2 m wide. The length is the shortest 16-connected path through the
//! free cells (cell 0.1 m, 0.2 m on fields larger than 100 x 100 m) from the
//! start's cell to a cell whose centre lies in the goal disk. The
//! 16-neighbourhood's directions are at most 13.3° apart, so the path is at
//! most 1/cos(13.3°) − 1 ≈ 2.7 % longer than the shortest Euclidean path
//! through the same cells, and the cells move the walls by at most half a
//! diagonal (0.07 m, 0.14 m).

use super::field::{Field, CLEARANCE, GOAL_RADIUS, ROBOT_RADIUS};
use crate::geometry::{Obstacles, Point};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The oracle's cell for `field`: 0.1 m, or 0.2 m when it is larger than
/// 100 x 100 m (the `large` class), which keeps the grid near 10⁶ cells.
pub fn cell_for(field: &Field) -> f64 {
    if field.w * field.h > 10_000.0 {
        0.2
    } else {
        0.1
    }
}

/// The oracle's shortest path length on `field` (its own geometry, its own
/// cell); `None` when no path exists.
pub fn shortest(field: &Field) -> Option<f64> {
    shortest_on(field, &field.world(), cell_for(field))
}

/// The shortest path for the disk of radius [`ROBOT_RADIUS`] + [`CLEARANCE`]
/// on a 16-connected grid of cell `c` over `field`'s rectangle, in `world`,
/// from the start to the goal disk (see the module's header for its error).
/// `None` when no path exists (or the search exceeds 40 pops per cell).
pub fn shortest_on(field: &Field, world: &Obstacles, c: f64) -> Option<f64> {
    let (nx, ny) = ((field.w / c).ceil() as usize, (field.h / c).ceil() as usize);
    let centre = |i: usize, j: usize| Point::new((i as f64 + 0.5) * c, (j as f64 + 0.5) * c);
    let inflated = ROBOT_RADIUS + CLEARANCE;
    let free: Vec<bool> = (0..nx * ny)
        .map(|k| !world.disk_collides(centre(k % nx, k / nx), inflated))
        .collect();
    if field.start[0] < 0.0 || field.start[1] < 0.0 {
        return None;
    }
    let (si, sj) = ((field.start[0] / c) as usize, (field.start[1] / c) as usize);
    if si >= nx || sj >= ny || !free[sj * nx + si] {
        return None;
    }
    let g = Point::new(field.goal[0], field.goal[1]);
    let mut moves = Vec::new();
    for (a, b) in [(1i64, 0i64), (1, 1), (2, 1), (1, 2)] {
        for (sa, sb) in [(1, 1), (-1, 1), (1, -1), (-1, -1)] {
            for (p, q) in [(a * sa, b * sb), (b * sb, a * sa)] {
                if !moves.contains(&(p, q)) {
                    moves.push((p, q));
                }
            }
        }
    }
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[sj * nx + si] = 0.0;
    heap.push((Reverse(0u64), si, sj));
    let free_at = |i: i64, j: i64| {
        i >= 0
            && j >= 0
            && (i as usize) < nx
            && (j as usize) < ny
            && free[j as usize * nx + i as usize]
    };
    let mut pops = 0usize;
    while let Some((Reverse(dk), i, j)) = heap.pop() {
        pops += 1;
        if pops > 40 * nx * ny {
            return None;
        }
        let d = dk as f64 * 1e-9;
        if d > dist[j * nx + i] + 1e-9 {
            continue;
        }
        if (centre(i, j) - g).norm() <= GOAL_RADIUS {
            return Some(d);
        }
        for &(di, dj) in &moves {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            if !free_at(a, b) {
                continue;
            }
            // A knight's move passes through the two cells beside its chord.
            let (ii, jj) = (i as i64, j as i64);
            let knight_ok = if di.abs() == 2 {
                free_at(ii + di.signum(), jj) && free_at(ii + di.signum(), jj + dj)
            } else if dj.abs() == 2 {
                free_at(ii, jj + dj.signum()) && free_at(ii + di, jj + dj.signum())
            } else {
                true
            };
            if !knight_ok {
                continue;
            }
            if di.abs() == 1 && dj.abs() == 1 && !(free_at(a, jj) && free_at(ii, b)) {
                continue;
            }
            let nd = d + c * ((di * di + dj * dj) as f64).sqrt();
            let (a, b) = (a as usize, b as usize);
            if nd < dist[b * nx + a] {
                dist[b * nx + a] = nd;
                heap.push((Reverse((nd * 1e9) as u64), a, b));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::ObstacleDoc;

    fn open(w: f64, h: f64, start: [f64; 2], goal: [f64; 2]) -> Field {
        Field {
            w,
            h,
            obstacles: vec![],
            start: [start[0], start[1], 0.0],
            goal,
        }
    }

    #[test]
    fn open_field_is_the_straight_line_less_the_goal_radius() {
        let f = open(20.0, 10.0, [2.05, 5.05], [17.05, 5.05]);
        let d = shortest(&f).expect("a path");
        // 15 m to the centre, the goal disk entered 1 m before it.
        assert!((d - 14.0).abs() < 0.11, "{d}");
        // A diagonal along a knight's direction is exact too, within the cells.
        let f = open(20.0, 10.0, [2.05, 2.05], [16.05, 9.05]);
        let d = shortest(&f).expect("a path");
        let exact = (14f64).hypot(7.0) - 1.0;
        assert!(
            d >= exact - 0.15 && d <= exact * 1.027 + 0.15,
            "{d} {exact}"
        );
    }

    #[test]
    fn a_closed_wall_has_no_path_and_a_gap_of_2_m_is_the_narrowest_passage() {
        let mut f = open(20.0, 10.0, [2.05, 5.05], [17.05, 5.05]);
        f.obstacles.push(ObstacleDoc::Segment {
            from: [10.0, -1.0],
            to: [10.0, 11.0],
        });
        assert_eq!(shortest(&f), None);
        let wall = |gap: f64| {
            vec![
                ObstacleDoc::Segment {
                    from: [10.0, -1.0],
                    to: [10.0, 5.0 - 0.5 * gap],
                },
                ObstacleDoc::Segment {
                    from: [10.0, 5.0 + 0.5 * gap],
                    to: [10.0, 11.0],
                },
            ]
        };
        f.obstacles = wall(1.8);
        assert_eq!(shortest(&f), None);
        f.obstacles = wall(2.3);
        let d = shortest(&f).expect("a path through the gap");
        assert!((d - 14.0).abs() < 0.11, "{d}");
    }
}
