//! Runs over several ranks (processes, on one machine or many): how ranks talk
//! ([`comm`]: the communicator, one process, ranks as threads for tests; `mpi`: over MPI,
//! with the `mpi` feature) and how the domain is split among them ([`decomposition`]:
//! recursive bisection weighted by particle count, owners and ghosts; [`halo`]: which
//! particles go where, and the messages that carry them; [`gas_ranks`]: the gas's share of
//! work and sums).
//! docs/parallel.md describes the decomposed run these build up to.

pub mod comm;
pub mod decomposition;
pub mod gas_ranks;
pub mod halo;
#[cfg(feature = "mpi")]
pub mod mpi;

pub use comm::{Communicator, LocalRanks, Message, SingleProcess};
pub use decomposition::{Decomposition, Region};
pub use gas_ranks::GasRanks;
#[cfg(feature = "mpi")]
pub use mpi::MpiWorld;
