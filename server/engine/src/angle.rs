//! Angles: the one wrapping to (-π, π] used by expressions (`wrap`), goal
//! bearings, effects and planners, and the heading difference; written once
//! in `mdle_wire::angle` (shared with the store, the pages and the CLI).

pub use mdle_wire::angle::{diff, wrap};
