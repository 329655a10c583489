//! The MDLe engine: the language, the kinetic state machine, sensors, planners
//! and the bank rule. Pure: it knows nothing of HTTP, SQL or async.
//!
//! Reading order, following the paper (Manikonda, Krishnaprasad, Hendler):
//! - [`expr`]: the expression language of interrupts ξ, control laws U and signals (SPEC §1);
//! - [`model`]: kinetic state machines `x' = f(x) + G(x) u`, eq. (1);
//! - [`geometry`], [`sensors`]: worlds and limited-range sensors (SPEC §3);
//! - [`language`]: atoms, alphabets, scaled atoms, behaviors, partial plans (§6.2);
//! - [`document`]: documents parsed once into validated [`language`] types, errors naming the field;
//! - [`executor`]: eq. (2) with the three interrupt levels, located interrupt instants (§6.2, §6.3),
//!   and the measures T(π) (eq. 3), |π|, Θ(Γ) = T(Γ) + τ|Γ| (eq. 5);
//! - [`waypoints`]: the turn-move-turn partial plans of Example 6.2.3;
//! - [`pnmr`]: the planner of §6.5;
//! - [`bank`]: the emergent-behavior rule and the cleanup of promoted executions (§6.3);
//! - [`svg`]: pictures of executions.

pub mod bank;
pub mod document;
pub mod executor;
pub mod expr;
pub mod geometry;
pub mod language;
pub mod model;
pub mod pnmr;
pub mod sensors;
pub mod svg;
pub mod waypoints;
