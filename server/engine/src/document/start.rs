//! The start: the robot's initial state, one value per state of its model
//! (a unicycle's `[x, y, theta]` included: no heading is assumed).

use super::{Errors, MAX_COORD};
use crate::model::Model;

/// The initial state, one value per state, every value within ±[`MAX_COORD`].
pub(super) fn start(errs: &mut Errors, start: &[f64], model: &Model) -> Vec<f64> {
    let start = start.to_vec();
    if start.len() != model.dim() {
        errs.push(
            "start",
            format!(
                "needs one value per state {:?}, got {}",
                model.state,
                start.len()
            ),
        );
    }
    for (i, v) in start.iter().enumerate() {
        errs.range(&format!("start[{i}]"), *v, -MAX_COORD, MAX_COORD, false);
    }
    start
}
