//! Executing the plan built from the world memory (§6.5.3): the legs of the
//! shortcut chain ([`super::memory::shortcut`]), each a turn-move partial plan
//! guarded by ξ_nc, rebuilt when a leg is cut.

use super::alphabet::{theta, turn_move};
use super::local::Disk;
use super::trace;
use super::*;
use crate::geometry::Point;
use crate::ksm::Driven;
use mdle_wire::planner::{PartialPlanInfo, PlanMode, Reuse, WorldMemory};

impl Planner<'_> {
    /// Follows the plan built from the world memory (§6.5.3). A leg cut by
    /// ξ_nc means a remembered disk was not free after all (an obstacle in a
    /// blind spot when it was seen): the disks holding what the rays now see
    /// are dropped (if none holds one, those within ξ_nc's margin ahead of
    /// one) and the plan is rebuilt from here, at most
    /// [`MAX_REPLANS`] times; then the reactive planner takes over.
    pub(super) fn follow_memory(&mut self, sim: &mut dyn Driven, mem: &WorldMemory) {
        let mut disks = memory::prune(mem.disk_list(), memory::MAX_DISKS);
        let known = disks.len();
        let (v, w) = (self.prm.v_max, self.prm.v_max);
        let goal_r = sim.mission().goal.map_or(0.0, |g| g.radius);
        let mut links = mem.link_list();
        let (mut legs, mut done, mut replans, mut dropped) = (0usize, 0usize, 0usize, 0usize);
        let mut used: Vec<Disk> = Vec::new();
        let mut planned_once = false;
        'plans: for attempt in 0..=MAX_REPLANS {
            if self.over(sim) || self.cap_reached() {
                break;
            }
            let Some(path) = memory::shortcut(
                &disks,
                &links,
                sim.pose(),
                (self.goal, goal_r),
                0.05,
                (v, w, self.prm.tau),
            ) else {
                break;
            };
            planned_once = true;
            replans = attempt;
            for win in path.windows(2) {
                for d in &disks {
                    let near = trace::segment_distance(win[0], win[1], d.c()) < d.r;
                    if near && !used.contains(d) {
                        used.push(*d);
                    }
                }
            }
            legs += path.len() - 1;
            for win in path.windows(2) {
                if self.over(sim) || self.cap_reached() {
                    break 'plans;
                }
                let pose = sim.pose();
                let to = (win[1].x, win[1].y);
                let steps = turn_move(pose, to, v, w);
                if steps.is_empty() {
                    done += 1;
                    continue;
                }
                let planned = theta(&steps, self.prm.tau);
                let info = PartialPlanInfo {
                    control_point: Some([to.0, to.1]),
                    planned_theta: Some(planned),
                    candidates: vec![turn_move_candidate(planned)],
                    chosen: Some("turn_move".into()),
                    plan: Some(attempt),
                    ..Default::default()
                };
                if self.exec(sim, &steps, PlanMode::Shortcut, info).is_none() {
                    return;
                }
                self.centres.push([pose.0, pose.1]);
                let (x, y, _) = sim.pose();
                if (Point::new(x, y) - win[1]).norm() > 1e-3 {
                    if sim.is_over() {
                        break 'plans;
                    }
                    // ξ_nc cut the leg: drop the disks that hold what is seen now.
                    let scan = self.scan(sim);
                    let seen: Vec<Point> = scan.hits().map(|h| h.1).collect();
                    let c = self.prm.clearance();
                    let before = disks.len();
                    disks.retain(|d| seen.iter().all(|p| (p - d.c()).norm() >= d.r + c - 1e-9));
                    if disks.len() == before {
                        // Nothing seen inside a disk: ξ_nc's margin ahead
                        // cut the leg (a boundary just beyond the disks the
                        // leg ends in). The same plan would be cut again:
                        // drop the disks within that margin of what is seen.
                        let m = c + 2.0 * self.prm.epsilon;
                        disks.retain(|d| seen.iter().all(|p| (p - d.c()).norm() >= d.r + m));
                    }
                    dropped += before - disks.len();
                    // The part of the leg just run is known free: a link back.
                    links.push((Point::new(pose.0, pose.1), Point::new(x, y)));
                    continue 'plans;
                }
                done += 1;
            }
            break;
        }
        self.disks.extend(used.iter().copied());
        self.reused = if planned_once {
            Reuse {
                world_memory: true,
                used: true,
                disks_known: known,
                disks_used: used.len(),
                disks_dropped: dropped,
                replans,
                legs_planned: legs,
                legs_completed: done,
                links_known: links.len(),
                plans_known: mem.plans.len(),
                why: None,
            }
        } else {
            Reuse {
                world_memory: true,
                disks_known: known,
                why: Some(
                    "start or goal outside the explored region, or no chain of segments inside it"
                        .into(),
                ),
                ..Default::default()
            }
        };
    }
}
