//! mdle-wire: the JSON vocabulary of the MDLe behavior bank, serde only.
//!
//! - [`doc`]: the documents (missions, alphabets, worlds, plans) and what an
//!   execution reports (events, performance, outcome, bank bodies);
//! - [`analyze`]: which alphabets can steer a model (`POST /v1/models/analyze`);
//! - [`keys`]: API keys and their scopes (`/v1/keys`, docs/http.md "Keys and scopes");
//! - [`api`]: the HTTP-level bodies (errors, lists, mission records, bank entries);
//! - [`planner`]: what a planner reports of the partial plans it generated;
//! - [`limits`]: every limit of the contract;
//! - [`angle`]: the wrapping of angles to (-π, π] and the heading difference;
//! - the text names of the unit enums (`as_str`, `parse` of [`api::MissionStatus`],
//!   [`doc::Outcome`], [`doc::EntryKind`], [`doc::DecisionReason`], [`doc::NodeKind`],
//!   [`doc::Reason`], [`doc::ModelName`], [`api::CancelState`], [`api::ErrorCode`],
//!   [`api::ResultPart`]), serde's own, written once for the pages, the store and the CLI.
//! - [`notation`]: programs printed in the paper's notation.
//!
//! Both the server (`mdle-server`) and the client (`mdle-client`) use these types,
//! so the engine links no HTTP client and no CLI parser. The reference for every
//! field is `docs/mission.md`.

pub mod analyze;
pub mod angle;
pub mod api;
pub mod doc;
pub mod keys;
pub mod limits;
mod names;
pub mod notation;
pub mod planner;
pub mod skill;
pub mod transfer;
