//! End-to-end tests of the MDLe behavior bank live in `tests/`; this crate has no code of its own.
