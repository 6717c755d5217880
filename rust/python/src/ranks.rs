//! MPI's world for the Python front (docs/parallel.md §5): one process-wide handle that owns
//! MPI's initialisation and finalises it once at interpreter exit (`mpi_finalize`, called by
//! `demcfd.parallel` through `atexit`), so that a script may build several simulations in
//! turn; and `mpi_abort`, which ends every rank when one rank's Python raises (its
//! `sys.excepthook`), so that no rank waits for ever in a collective the others left.
//! Without the `mpi` feature every function here says how to build one with it.

use crate::errors::{invalid, Result};
use pyo3::prelude::*;

/// Whether this build runs over MPI ranks (the `mpi` cargo feature).
pub const MPI_BUILD: bool = cfg!(feature = "mpi");

#[cfg(feature = "mpi")]
mod world {
    use demcfd_core::parallel::MpiWorld;
    use std::sync::Mutex;

    /// The first handle made (it owns MPI's initialisation) and whether MPI was finalised.
    static ROOT: Mutex<(Option<MpiWorld>, bool)> = Mutex::new((None, false));

    /// A handle on MPI's world, initialising MPI the first time; None once finalised.
    pub fn handle() -> Option<MpiWorld> {
        let mut root = ROOT.lock().unwrap_or_else(|e| e.into_inner());
        if root.1 {
            return None;
        }
        if root.0.is_none() {
            root.0 = Some(MpiWorld::initialize());
        }
        Some(MpiWorld::initialize())
    }

    /// Finalises MPI (once; later calls do nothing).
    pub fn finalize() {
        let mut root = ROOT.lock().unwrap_or_else(|e| e.into_inner());
        root.0 = None;
        root.1 = true;
    }

    /// Ends every rank of the run with `code`.
    pub fn abort(code: i32) {
        if let Some(w) = handle() {
            w.abort(code);
        }
    }
}

#[cfg(not(feature = "mpi"))]
fn not_built() -> crate::errors::Error {
    invalid(
        "ranks",
        "an MPI run, but this demcfd was built without MPI".into(),
        "a build with MPI: MATURIN_PEP517_ARGS=\"--features mpi\" python -m pip install . \
         (needs MPI's headers and libclang, e.g. Debian's libopenmpi-dev and libclang-dev)",
    )
}

/// A communicator over MPI's world for [`demcfd_core::Simulation::new_rank`].
#[cfg(feature = "mpi")]
pub fn communicator() -> Result<demcfd_core::simulation::ranks::RankComm> {
    match world::handle() {
        Some(w) => Ok(Box::new(w)),
        None => Err(invalid(
            "ranks",
            "MPI already finalised (the interpreter is exiting)".into(),
            "a simulation built before exit",
        )),
    }
}

/// A communicator over MPI's world: refused without the `mpi` feature.
#[cfg(not(feature = "mpi"))]
pub fn communicator() -> Result<demcfd_core::simulation::ranks::RankComm> {
    Err(not_built())
}

/// This process's rank and the number of ranks of MPI's world, initialising MPI.
#[pyfunction]
pub fn mpi_world() -> Result<(usize, usize)> {
    #[cfg(feature = "mpi")]
    {
        let w = communicator()?;
        Ok((w.rank(), w.size()))
    }
    #[cfg(not(feature = "mpi"))]
    Err(not_built())
}

/// Waits until every rank has come here (after rank 0 wrote a file the others read).
#[pyfunction]
pub fn mpi_barrier() -> Result<()> {
    #[cfg(feature = "mpi")]
    {
        communicator()?.all_gather(&[]);
        Ok(())
    }
    #[cfg(not(feature = "mpi"))]
    Err(not_built())
}

/// The largest of `value` over the ranks (every rank calls it, and gets the same answer).
#[pyfunction]
pub fn mpi_largest(value: f64) -> Result<f64> {
    #[cfg(feature = "mpi")]
    {
        let w = communicator()?;
        Ok(demcfd_core::parallel::comm::all_max_f64(w.as_ref(), &[value])[0])
    }
    #[cfg(not(feature = "mpi"))]
    {
        let _ = value;
        Err(not_built())
    }
}

/// Finalises MPI if this process initialised it (at interpreter exit; once).
#[pyfunction]
pub fn mpi_finalize() {
    #[cfg(feature = "mpi")]
    world::finalize();
}

/// Ends every rank of the MPI run with exit status `code` (after one rank's uncaught error).
#[pyfunction]
pub fn mpi_abort(code: i32) -> Result<()> {
    #[cfg(feature = "mpi")]
    {
        world::abort(code);
        Ok(())
    }
    #[cfg(not(feature = "mpi"))]
    {
        let _ = code;
        Err(not_built())
    }
}
