//! The MDLe engine: the language, the kinetic state machine, sensors, planners
//! and the bank rule. Pure: it knows nothing of HTTP, SQL or async.
//!
//! - [`angle`]: the one angle wrapping;
//!
//! Reading order, following the paper (Manikonda, Krishnaprasad, Hendler):
//! - [`expr`]: the expression language of interrupts ξ, control laws U and signals (docs/expressions.md);
//! - [`model`]: kinetic state machines `x' = f(x) + G(x) u`, eq. (1);
//! - [`lie`]: which alphabets can steer a model: Lie brackets and the rank of §6.4 (Prop. 6.4.1);
//! - [`geometry`], [`sensors`]: worlds and limited-range sensors (docs/mission.md);
//! - [`language`]: atoms, alphabets, scaled atoms, behaviors, partial plans (§6.2);
//! - [`bounds`]: the contract's numeric bounds on documents, checked first;
//! - [`document`]: documents parsed once into validated [`language`] types, errors naming the field;
//! - [`ksm`]: the kinetic state machine, eq. (2) with the three interrupt levels, located
//!   interrupt instants (§6.2, §6.3), and the measures T(π) (eq. 3), |π|, Θ(Γ) = T(Γ) + τ|Γ| (eq. 5);
//! - [`mission`]: the mission loop, choosing between the written plan and a planner;
//! - [`waypoints`]: the turn-move-turn partial plans of Example 6.2.3;
//! - [`pnmr`]: the planner of §6.5;
//! - [`bank`]: the emergent-behavior rule and the cleanup of promoted executions (§6.3);
//! - [`svg`]: pictures of executions.

pub mod angle;
pub mod bank;
pub mod bounds;
pub mod document;
pub mod expr;
pub mod fields;
pub mod geometry;
pub mod ksm;
pub mod language;
pub mod lie;
pub mod mission;
pub mod model;
pub mod pnmr;
pub mod sensors;
pub mod svg;
pub mod waypoints;
