//! The start: the robot's initial state, one value per state of its model.

use super::{Errors, MAX_COORD};
use crate::model::Model;
use mdle_wire::doc::MissionDoc;

/// The initial state, full length, every value within ±[`MAX_COORD`].
pub(super) fn start(errs: &mut Errors, doc: &MissionDoc, model: &Model) -> Vec<f64> {
    let mut start = doc.start.clone();
    if model.key == "unicycle" && start.len() == 2 {
        start.push(0.0);
    }
    if start.len() != model.dim() {
        errs.push(
            "start",
            format!(
                "needs one value per state {:?}, got {}",
                model.state,
                doc.start.len()
            ),
        );
    }
    for (i, v) in start.iter().enumerate() {
        errs.range(&format!("start[{i}]"), *v, -MAX_COORD, MAX_COORD, false);
    }
    start
}
