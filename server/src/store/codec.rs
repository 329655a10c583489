//! The text encodings of the store, one home for each: JSON columns, the names
//! of enums in text columns (serde's, through `as_str`/`parse` of mdle-wire)
//! and the opaque cursors of the lists.

use super::error::{Result, StoreError};

/// Encodes a value as stored JSON text.
pub(super) fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "null".into())
}

/// Decodes stored JSON text.
pub(super) fn from_json<T: serde::de::DeserializeOwned>(what: &str, text: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt(format!("{what}: {e}")))
}

/// Reads an enum stored by its name (`EntryKind::as_str`...) with its `parse`.
pub(super) fn from_name<T>(what: &str, name: &str, parse: fn(&str) -> Option<T>) -> Result<T> {
    parse(name).ok_or_else(|| StoreError::Corrupt(format!("{what} {name}")))
}

/// Cursors are opaque to clients: `i<id>` for id order, `t<theta>:<id>` for Θ order.
pub(super) fn id_cursor(id: i64) -> String {
    format!("i{id}")
}

/// Reads an [`id_cursor`].
pub(super) fn parse_id_cursor(c: &str) -> Result<i64> {
    c.strip_prefix('i')
        .and_then(|s| s.parse::<i64>().ok())
        .ok_or(StoreError::InvalidCursor)
}

/// The cursor after a row in Θ order.
pub(super) fn theta_cursor(theta: f64, id: i64) -> String {
    format!("t{theta}:{id}")
}

/// Reads a [`theta_cursor`].
pub(super) fn parse_theta_cursor(c: &str) -> Result<(f64, i64)> {
    let rest = c.strip_prefix('t').ok_or(StoreError::InvalidCursor)?;
    let (theta, id) = rest.rsplit_once(':').ok_or(StoreError::InvalidCursor)?;
    let theta: f64 = theta.parse().map_err(|_| StoreError::InvalidCursor)?;
    let id: i64 = id.parse().map_err(|_| StoreError::InvalidCursor)?;
    if !theta.is_finite() {
        return Err(StoreError::InvalidCursor);
    }
    Ok((theta, id))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::EntryKind;

    #[test]
    fn cursors_round_trip_and_foreign_ones_are_refused() {
        assert_eq!(parse_id_cursor(&id_cursor(42)).unwrap(), 42);
        assert_eq!(parse_theta_cursor(&theta_cursor(1.5, 7)).unwrap(), (1.5, 7));
        for bad in ["", "42", "t1.5", "tNaN:1", "tinf:1", "i", "ix"] {
            assert!(
                parse_id_cursor(bad).is_err() && parse_theta_cursor(bad).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn an_unknown_name_is_a_corrupt_value() {
        let k = from_name("entry kind", "partial_plan", EntryKind::parse).unwrap();
        assert_eq!(k, EntryKind::PartialPlan);
        let e = from_name("entry kind", "plan", EntryKind::parse).unwrap_err();
        assert!(matches!(e, StoreError::Corrupt(m) if m == "entry kind plan"));
    }
}
