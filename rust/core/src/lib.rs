//! # demcfd-core
//!
//! The pure-Rust engine of demcfd, in folders that follow the method (docs/method.md): the
//! particles and their contacts ([`dem`]), the walls as signed distance functions ([`walls`]),
//! the gas with its coupling and immersed boundary ([`gas`]) and the run that steps them
//! together ([`simulation`]: configuration and checks, the step, checkpoints, diagnostics),
//! over shared modules — runs over several ranks ([`parallel`]), vectors and SIMD lanes ([`lanes`]), the rules that keep every thread
//! count to the same bits ([`determinism`]) and the named arrays of a checkpoint ([`state`]).
//! No Python here: `cargo test` exercises everything. See `ARCHITECTURE.md` at the repository root for the stages of a time step and
//! where each lives.

// Kernels index several parallel arrays with one loop index; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

pub mod dem;
pub mod determinism;
pub mod error;
pub mod gas;
pub mod lanes;
pub mod memory;
pub mod parallel;
pub mod simulation;
pub mod state;
pub mod walls;

pub use dem::material::{ContactParameters, Material, PairLaw};
pub use dem::particles::{ParticleInput, Particles};
pub use error::{DemError, Result};
pub use lanes::Vec3;
pub use simulation::domain::{Domain, LostParticle};
pub use simulation::{Simulation, SimulationConfig, Stage, TimeStep};
pub use state::State;
pub use walls::motion::{Motion, Pose};
pub use walls::sdf::{SampledField, Shape};
pub use walls::{Wall, WallLoad};
