//! End-to-end tests: the real server on 127.0.0.1:0 (in-memory database unless
//! a test needs a file), driven through `mdle_client`.

mod analyze;
mod bad_inputs;
mod bank;
mod helpers;
mod keys;
mod machines;
mod missions;
mod notation;
mod openapi;
mod operations;
mod restart;
mod schema;
mod skills;
mod storage;
mod transfer;
mod web;
mod web_keys;
mod webdriver;
