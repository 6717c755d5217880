//! Deterministic reductions and the energy/contact diagnostics built on them.
//!
//! Floating-point sums depend on their order; every sum here is taken over fixed chunks of
//! [`CHUNK`] items, each summed in order, and the chunk sums then added in order, so the result
//! is the same bits for any number of threads.

use crate::determinism::CHUNK;
use crate::lanes::Vec3;
use rayon::prelude::*;

/// Σ_{i<n} f(i), in a fixed order independent of the thread count.
pub fn ordered_sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let partial: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum::<f64>())
        .collect();
    partial.iter().sum()
}

/// Σ_{i<n} f(i) for vectors, in a fixed order independent of the thread count.
pub fn ordered_sum3<F>(n: usize, f: F) -> Vec3
where
    F: Fn(usize) -> Vec3 + Sync,
{
    let partial: Vec<Vec3> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            (c * CHUNK..((c + 1) * CHUNK).min(n))
                .map(&f)
                .fold(Vec3::zeros(), |a, b| a + b)
        })
        .collect();
    partial.iter().fold(Vec3::zeros(), |a, b| a + b)
}

/// A snapshot of the energies and contacts of a simulation (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Σ ½ m |v|² \[J\].
    pub kinetic_energy: f64,
    /// Σ ½ I |ω|² \[J\].
    pub rotational_energy: f64,
    /// Σ over contacts ½ k δ_n² + ½ k_t |δ_t|² (pairs and walls) \[J\].
    pub elastic_energy: f64,
    /// −Σ m g·x \[J\] (zero at the origin).
    pub gravitational_energy: f64,
    /// Σ m v \[kg m/s\].
    pub momentum: Vec3,
    /// Largest overlap δ_n of any contact \[m\].
    pub max_overlap: f64,
    /// Largest overlap relative to the smaller radius of its contact \[-\].
    pub max_relative_overlap: f64,
    /// Particle–particle contacts (δ_n > 0).
    pub pair_contacts: usize,
    /// Particle–wall contacts (δ > 0).
    pub wall_contacts: usize,
    /// Particles whose centre lies inside a wall (φ(x) > 0): escaped through it or placed
    /// inside; zero in a sound run.
    pub particles_inside_walls: usize,
    /// Particles removed so far because they left the domain (see [`crate::simulation::domain`]).
    pub particles_lost: usize,
    /// Their total mass \[kg\].
    pub mass_lost: f64,
}

impl Diagnostics {
    /// Kinetic + rotational + elastic + gravitational energy \[J\].
    pub fn total_energy(&self) -> f64 {
        self.kinetic_energy + self.rotational_energy + self.elastic_energy + self.gravitational_energy
    }
}
