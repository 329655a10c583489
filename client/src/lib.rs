//! mdle-client: the wire types of the MDLe behavior bank (shared with the
//! server), a typed HTTP client, and the `mdle` CLI.

pub mod api;
pub mod client;
pub mod wire;

pub use client::{Client, Error};
