//! Settings as they cross from Python: dicts of named values, each read by its name and
//! refused, naming `owner.key`, when it is missing or of another type.

use crate::errors::{invalid, Result};
use demcfd_core::Vec3;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The settings dict `spec` of `owner` (a field name for errors).
pub fn settings<'a, 'py>(spec: &'a Bound<'py, PyAny>, owner: &str, what: &str) -> Result<&'a Bound<'py, PyDict>> {
    spec.cast::<PyDict>().map_err(|_| {
        invalid(
            owner,
            format!("not {what}"),
            &format!("{what} (a dict of named settings)"),
        )
    })
}

/// Setting `key` of `owner`'s settings, of type `T`; missing or of another type is an
/// InputError naming `owner.key`.
pub fn setting<'py, T>(spec: &Bound<'py, PyDict>, owner: &str, key: &str) -> Result<T>
where
    T: for<'a> FromPyObject<'a, 'py>,
{
    let field = format!("{owner}.{key}");
    let value = spec
        .get_item(key)?
        .ok_or_else(|| invalid(&field, "missing".into(), "the setting given"))?;
    value.extract::<T>().map_err(|_| {
        let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
        invalid(&field, shown, python_type::<T>())
    })
}

/// What a setting of Rust type `T` must be, in Python's words.
fn python_type<T>() -> &'static str {
    let name = std::any::type_name::<T>();
    match name {
        "bool" => "True or False",
        "f64" => "a float",
        "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "[f64; 3]" => "3 floats",
        "[usize; 3]" => "3 non-negative integers",
        _ if name.ends_with("String") => "a string",
        _ if name.starts_with("alloc::vec::Vec") => "a list",
        _ => "a value of the setting's type",
    }
}

pub fn vector(spec: &Bound<'_, PyDict>, owner: &str, key: &str) -> Result<Vec3> {
    Ok(Vec3::from(setting::<[f64; 3]>(spec, owner, key)?))
}

/// The `kind` of a described thing (a shape, profile, motion, gas boundary), a string.
pub fn kind(spec: &Bound<'_, PyDict>, owner: &str) -> Result<String> {
    setting::<String>(spec, owner, "kind")
}

/// The refusal of a `kind` that is none of `allowed` (`what`: "shape", "motion", …).
pub fn unknown(field: &str, what: &str, kind: &str, allowed: &str) -> crate::errors::Error {
    invalid(field, format!("unknown {what} '{kind}'"), allowed)
}
