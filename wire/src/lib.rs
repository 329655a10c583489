//! mdle-wire: the JSON vocabulary of the MDLe behavior bank, serde only.
//!
//! - [`doc`]: the documents (missions, alphabets, worlds, plans) and what an
//!   execution reports (events, performance, outcome, bank bodies);
//! - [`api`]: the HTTP-level bodies (errors, lists, mission records, bank entries).
//! - [`notation`]: programs printed in the paper's notation.
//!
//! Both the server (`mdle-server`) and the client (`mdle-client`) use these types,
//! so the engine links no HTTP client and no CLI parser. The reference for every
//! field is `docs/mission.md`.

pub mod api;
pub mod doc;
pub mod notation;
