//! mdle-client: a typed HTTP client of the MDLe behavior bank and the `mdle`
//! CLI. The wire types live in `mdle-wire`, re-exported here as [`doc`] and
//! [`api`] so that a client user needs one dependency.

pub mod client;

pub use client::{Client, Error};
pub use mdle_wire::{api, doc};
