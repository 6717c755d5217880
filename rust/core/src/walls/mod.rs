//! Walls of any shape (docs/method.md §4): signed distance functions and their CSG
//! ([`sdf`]), triangle meshes sampled into them through a bounding-volume hierarchy
//! ([`mesh`]), prescribed rigid motions ([`motion`]) and the wall a scene holds — a shape, a
//! material and a motion, split into its contact faces, with the loads it takes ([`wall`]). The particles touch walls through
//! [`crate::dem::wall_contacts`]; the gas sees them through [`crate::gas::ibm`].

pub mod mesh;
pub mod motion;
pub mod sdf;
pub mod wall;

pub use wall::{open_box, PlacedWall, Wall, WallLoad};
