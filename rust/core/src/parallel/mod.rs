//! Runs over several ranks (processes, on one machine or many): how ranks talk
//! ([`comm`]: the communicator, one process, ranks as threads for tests) and how the domain
//! is split among them ([`decomposition`]: recursive bisection weighted by particle count,
//! owners and ghosts). docs/parallel.md describes the decomposed run these build up to.

pub mod comm;
pub mod decomposition;

pub use comm::{Communicator, LocalRanks, Message, SingleProcess};
pub use decomposition::{Decomposition, Region};
