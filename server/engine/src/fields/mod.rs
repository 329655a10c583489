//! Seeded benchmark worlds (placeholder: being written on the `fields` branch).
