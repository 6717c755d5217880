//! The dynamic state of a run as named arrays — what a checkpoint holds. Each component
//! writes its own arrays into a [`State`] and reads them back, checked
//! ([`crate::simulation::checkpoint`] puts the components together).

use crate::error::{DemError, Result};
use crate::lanes::Vec3;

/// The dynamic state of a run: named arrays of reals and of integers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct State {
    /// Real arrays (vectors flattened x, y, z per item).
    pub reals: Vec<(String, Vec<f64>)>,
    /// Integer arrays.
    pub integers: Vec<(String, Vec<u64>)>,
}

impl State {
    pub(crate) fn put(&mut self, name: &str, v: Vec<f64>) {
        self.reals.push((name.into(), v));
    }

    pub(crate) fn put_int(&mut self, name: &str, v: Vec<u64>) {
        self.integers.push((name.into(), v));
    }

    /// The real array `name`, which must hold `len` values (None: any length).
    pub fn real(&self, name: &str, len: Option<usize>) -> Result<&[f64]> {
        named(&self.reals, name, len)
    }

    /// The integer array `name`, which must hold `len` values (None: any length).
    pub fn integer(&self, name: &str, len: Option<usize>) -> Result<&[u64]> {
        named(&self.integers, name, len)
    }

    pub(crate) fn scalar(&self, name: &str) -> Result<f64> {
        Ok(self.real(name, Some(1))?[0])
    }

    pub(crate) fn count(&self, name: &str) -> Result<u64> {
        Ok(self.integer(name, Some(1))?[0])
    }

    pub(crate) fn vectors(&self, name: &str, len: Option<usize>) -> Result<Vec<Vec3>> {
        let v = self.real(name, len.map(|n| 3 * n))?;
        if v.len() % 3 != 0 {
            return Err(damaged(name, format!("{} values, not a multiple of 3", v.len())));
        }
        Ok(v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
    }

    pub(crate) fn small(&self, name: &str, len: Option<usize>, limit: u64) -> Result<Vec<u32>> {
        let v = self.integer(name, len)?;
        if let Some(bad) = v.iter().find(|&&x| x > limit) {
            return Err(damaged(name, format!("value {bad} beyond {limit}")));
        }
        Ok(v.iter().map(|&x| x as u32).collect())
    }
}

/// The array `name` of `arrays`, which must hold `len` values (None: any length).
fn named<'a, T>(arrays: &'a [(String, Vec<T>)], name: &str, len: Option<usize>) -> Result<&'a [T]> {
    let v = arrays
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.as_slice())
        .ok_or_else(|| missing(name))?;
    check_len(name, v.len(), len)?;
    Ok(v)
}

fn missing(name: &str) -> DemError {
    DemError::invalid(
        "checkpoint",
        format!("no '{name}' array"),
        "a complete demcfd checkpoint",
    )
}

/// The error of a state whose array `name` is damaged (`problem`).
pub(crate) fn damaged(name: &str, problem: String) -> DemError {
    DemError::invalid(
        "checkpoint",
        format!("'{name}': {problem}"),
        "a checkpoint of this scene",
    )
}

fn check_len(name: &str, got: usize, want: Option<usize>) -> Result<()> {
    match want {
        Some(n) if n != got => Err(damaged(name, format!("{got} values where this scene has {n}"))),
        _ => Ok(()),
    }
}

/// Vectors flattened x, y, z per item, as a state stores them.
pub(crate) fn flat(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}
