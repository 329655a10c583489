//! The one home of the text names of the unit enums (`"goal_reached"`,
//! `"partial_plan"`...): the names are serde's own, read from the derived
//! `Serialize` and `Deserialize`, so the JSON, the query strings and the
//! store's text columns can never disagree. Each enum gets
//! `as_str(self) -> &'static str` and `parse(&str) -> Option<Self>`.

use crate::api::{CancelState, ErrorCode, MissionStatus, ResultPart};
use crate::doc::{DecisionReason, EntryKind, ModelName, NodeKind, Outcome, Reason};
use serde::de::value::{Error as ValueError, StrDeserializer};
use serde::de::{DeserializeOwned, IntoDeserializer};
use serde::ser::{self, Impossible, Serialize};

/// The name serde writes for a unit variant, if `v` is one.
pub(crate) fn name_of<T: Serialize>(v: &T) -> Option<&'static str> {
    v.serialize(UnitVariant).ok()
}

/// The unit variant that serde reads from `name`.
pub(crate) fn from_name<T: DeserializeOwned>(name: &str) -> Option<T> {
    let d: StrDeserializer<'_, ValueError> = name.into_deserializer();
    T::deserialize(d).ok()
}

macro_rules! wire_names {
    ($($t:ty),* $(,)?) => {$(
        impl $t {
            /// The name used on the wire and in the store (serde's).
            pub fn as_str(self) -> &'static str {
                // Every variant of these enums is a unit variant (a data
                // variant would get the empty name).
                name_of(&self).unwrap_or("")
            }
            /// Parses [`Self::as_str`].
            pub fn parse(s: &str) -> Option<Self> {
                from_name(s)
            }
        }
    )*};
}

wire_names!(
    MissionStatus,
    Outcome,
    EntryKind,
    DecisionReason,
    NodeKind,
    Reason,
    CancelState,
    ErrorCode,
    ResultPart,
    ModelName,
);

/// A serializer that accepts only a unit variant and returns its name.
struct UnitVariant;

/// Anything but a unit variant.
#[derive(Debug)]
struct NotUnitVariant;

impl std::fmt::Display for NotUnitVariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("not a unit variant")
    }
}

impl std::error::Error for NotUnitVariant {}

impl ser::Error for NotUnitVariant {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        NotUnitVariant
    }
}

macro_rules! refuse {
    ($($f:ident($($a:ty),*)),* $(,)?) => {$(
        fn $f(self, $(_: $a),*) -> Result<Self::Ok, Self::Error> {
            Err(NotUnitVariant)
        }
    )*};
}

impl ser::Serializer for UnitVariant {
    type Ok = &'static str;
    type Error = NotUnitVariant;
    type SerializeSeq = Impossible<&'static str, NotUnitVariant>;
    type SerializeTuple = Impossible<&'static str, NotUnitVariant>;
    type SerializeTupleStruct = Impossible<&'static str, NotUnitVariant>;
    type SerializeTupleVariant = Impossible<&'static str, NotUnitVariant>;
    type SerializeMap = Impossible<&'static str, NotUnitVariant>;
    type SerializeStruct = Impossible<&'static str, NotUnitVariant>;
    type SerializeStructVariant = Impossible<&'static str, NotUnitVariant>;

    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<&'static str, NotUnitVariant> {
        Ok(variant)
    }

    refuse!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
    );

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<&'static str, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<&'static str, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<&'static str, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, NotUnitVariant> {
        Err(NotUnitVariant)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, NotUnitVariant> {
        Err(NotUnitVariant)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `as_str` is the JSON string serde writes, and `parse` reads it back.
    fn round_trips<T>(all: &[T])
    where
        T: Copy + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned,
    {
        for v in all {
            let json = serde_json::to_value(v).unwrap();
            let name = name_of(v).expect("a unit variant");
            assert_eq!(json, serde_json::Value::String(name.into()));
            assert_eq!(from_name::<T>(name), Some(*v));
        }
        assert_eq!(from_name::<T>("no_such_name"), None);
    }

    #[test]
    fn names_are_serde_names() {
        use DecisionReason as D;
        round_trips(&[
            MissionStatus::Queued,
            MissionStatus::Running,
            MissionStatus::Succeeded,
            MissionStatus::Failed,
            MissionStatus::Cancelled,
        ]);
        round_trips(&[
            Outcome::Completed,
            Outcome::GoalReached,
            Outcome::Collision,
            Outcome::MaxTime,
            Outcome::Zeno,
            Outcome::Cancelled,
            Outcome::Error,
        ]);
        round_trips(&[EntryKind::Behavior, EntryKind::PartialPlan]);
        round_trips(&[
            D::Promoted,
            D::Duplicate,
            D::Level1Interrupt,
            D::Level2Interrupt,
            D::Inhibited,
            D::Collision,
            D::Zeno,
            D::Error,
            D::NotFinished,
            D::GoalMissed,
            D::Empty,
            D::TooSmall,
            D::NearDuplicate,
            D::BankOff,
            D::Retired,
            D::Step,
        ]);
        assert_eq!(Outcome::GoalReached.as_str(), "goal_reached");
        assert_eq!(
            EntryKind::parse("partial_plan"),
            Some(EntryKind::PartialPlan)
        );
        assert_eq!(MissionStatus::parse("Queued"), None);
        assert_eq!(D::TooSmall.as_str(), "too_small");
        assert_eq!(D::parse("near_duplicate"), Some(D::NearDuplicate));
    }

    #[test]
    fn only_unit_variants_have_a_name() {
        assert_eq!(name_of(&"text"), None);
        assert_eq!(name_of(&Some(EntryKind::Behavior)), None);
        assert_eq!(name_of(&1), None);
    }
}
