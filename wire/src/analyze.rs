//! `POST /v1/models/analyze` (docs/controllability.md): which alphabets can
//! steer a model, by the rank of its control Lie algebra (§6.4, Prop. 6.4.1).

use crate::doc::{AlphabetDoc, ModelDoc};
use serde::{Deserialize, Deserializer, Serialize};

/// The request: a model, optionally a state and an alphabet for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalyzeRequest {
    /// `"unicycle"`, `"point2d"` or a custom model.
    pub model: ModelDoc,
    /// The state where the rank is computed, one value per state; without it,
    /// the least rank over the sample states of docs/controllability.md.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub at: Option<Vec<f64>>,
    /// An alphabet for the model, whose own rank is then answered too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alphabet: Option<AlphabetDoc>,
}

/// The answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// n, the number of states.
    pub dimension: usize,
    /// Whether the drift f is zero (eq. 9).
    pub drift_free: bool,
    /// The rank of the span of the fields and their brackets up to depth n
    /// (with drift: of the accessibility algebra, f included).
    pub rank: usize,
    /// `rank == dimension` for a drift-free model (Chow's theorem); `null` with drift.
    pub controllable: Option<bool>,
    /// The fields and brackets that reach `rank` at `at`, in the order chosen
    /// (`b1`, `b2`, `[b1,b2]`, `[b1,[b1,b2]]`; the drift is `f`).
    pub brackets: Vec<String>,
    /// The state where `rank` was found: the one given, or the sample state of least rank.
    pub at: Vec<f64>,
    /// Prop. 6.4.1's simple alphabet: one atom per input, `u` the unit vector,
    /// `xi` `"true"`, `t` 1; valid for `POST /v1/alphabets`.
    pub alphabet: AlphabetDoc,
    /// What the numbers mean when they do not say it alone (drift, rank short
    /// of n, a search cut short, an alphabet that cannot steer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// With an alphabet: the rank reached by its atoms' directions `G(x)·u(x)`
    /// (u as written) and their brackets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet_rank: Option<usize>,
    /// With an alphabet: `alphabet_rank == dimension`; absent with drift (as
    /// `controllable` is null).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet_steers: Option<bool>,
    /// With an alphabet: the atoms and brackets of atoms that reach `alphabet_rank`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet_brackets: Option<Vec<String>>,
}

/// An optional field that, when present, must not be `null`.
fn some<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}
