//! Seeded benchmark worlds: the one generator of test fields, the one oracle
//! and the peer planner, used by every benchmark and example so that a class
//! named "thin-walls" is the same fields everywhere.
//!
//! - [`rng`]: the xorshift64* stream every class draws from;
//! - [`field`]: a [`Field`] (a fenced rectangle, its obstacles, start and
//!   goal), its geometry ([`shapes`]) and the PNMR mission on it
//!   ([`mission_doc`]: unicycle of radius 0.5, 16-ray sonar of range 6, goal
//!   radius 1, v_max 2);
//! - [`classes`]: the [`Class`]es of fields and [`solvable_fields`], the
//!   fields of a class the oracle solves;
//! - [`oracle`]: the shortest path for the robot's disk grown by the
//!   clearance, on a fine 16-connected grid (known only to benchmarks);
//! - [`peer`]: what a navigation-stack user would run instead of PNMR, grid
//!   A* replanning under the free-space assumption with the same sensor.
//!
//! Pure and deterministic: the same seed gives the same fields, oracle
//! lengths and peer paths on every machine.

pub mod classes;
pub mod field;
pub mod oracle;
pub mod peer;
pub mod rng;

pub use classes::{solvable_fields, Class, Sample};
pub use field::{mission_doc, shapes, Field, MissionOptions};
pub use rng::Rng;
