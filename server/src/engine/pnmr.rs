//! PNMR, the path planner for nonholonomic mobile robots (§6.4-§6.5).
//!
//! Not built yet (issue 4): a mission with `"planner": {"kind": "pnmr"}` ends
//! with outcome `error` and says so.

use super::executor::Sim;
use mdle_client::wire::PnmrDoc;

/// Runs the planner on `sim` until the goal is reached or it gives up; returns
/// its report (partial plans generated, disks, reuse).
pub fn run(sim: &mut Sim, _cfg: &PnmrDoc) -> serde_json::Value {
    sim.abort("the PNMR planner is not available in this build yet");
    serde_json::json!({"kind": "pnmr", "partial_plans": []})
}
