//! The gas phase (docs/method.md §2, §3): the locally volume-averaged Navier–Stokes equations on a
//! staggered grid, advanced by a projection scheme with the drag implicit in the momentum and
//! in the pressure equation, and the coupling to the particles (void fraction, drag, pressure
//! gradient force), and the walls as an immersed boundary.

pub mod coupling;
pub mod grid;
pub mod ibm;
pub mod poisson;
pub mod ranks;
pub mod solver;

pub use coupling::DragLaw;
pub use grid::{Boundary, Grid};
pub use ibm::{Forcing, ImmersedBoundary};
pub use ranks::{GasOverRanks, OneProcess};
pub use solver::{GasConfig, GasSolver, ParticleView, PressureSolver};
