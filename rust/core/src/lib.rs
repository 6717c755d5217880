//! # demcfd-core
//!
//! The pure-Rust engine of demcfd: soft-sphere DEM particles (this crate's first part); the
//! SDF walls (sdf, walls, motion, mesh); the gas and the immersed boundary plug into the same time step. No Python here:
//! `cargo test` exercises everything. See `ARCHITECTURE.md` at the repository root for the
//! stages of a time step and where each lives.

// Kernels index several parallel arrays with one loop index; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

pub mod checkpoint;
pub mod contact;
pub mod contact_output;
pub mod diagnostics;
pub mod domain;
pub mod error;
pub mod forces;
pub mod gas;
pub mod integrate;
pub mod lanes;
pub mod material;
pub mod memory;
pub mod mesh;
pub mod motion;
pub mod neighbor;
pub mod particles;
pub mod sdf;
pub mod simulation;
pub mod walls;

/// A 3-vector of f64 (SI units wherever it appears).
pub type Vec3 = nalgebra::Vector3<f64>;

pub use checkpoint::State;
pub use domain::{Domain, LostParticle};
pub use error::{DemError, Result};
pub use material::{ContactParameters, Material, PairLaw};
pub use motion::{Motion, Pose};
pub use particles::{ParticleInput, Particles};
pub use sdf::{SampledField, Shape};
pub use simulation::{Simulation, SimulationConfig, Stage, TimeStep};
pub use walls::{Wall, WallLoad};
