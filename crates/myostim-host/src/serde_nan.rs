//! Numbers that may be NaN (no value) in the project's JSON files: JSON has no NaN, so
//! serde_json writes one as `null`; these read `null` back as NaN. For
//! `#[serde(with = "crate::serde_nan")]` on an `f64`.

use serde::{Deserialize, Deserializer, Serializer};

/// Writes `v` (NaN and infinities as `null`, as serde_json writes every `f64`).
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(*v)
}

/// Reads a number, or `null` as NaN.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}
