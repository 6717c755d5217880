//! The MPI transport (cargo feature `mpi`): the [`Communicator`] over MPI's world
//! communicator, through the rsmpi crate on the system's MPI (Open MPI or MPICH, as Debian and
//! HPC sites ship them; building needs its headers and libclang). One thread at a time calls
//! it (MPI_THREAD_SERIALIZED): the one stepping the simulation, never the rayon workers.

use super::comm::Communicator;
use mpi::collective::CommunicatorCollectives;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::point_to_point::{Destination, Source};
use mpi::topology::Communicator as _;
use mpi::topology::SimpleCommunicator;
use mpi::Count;

/// MPI's world communicator; MPI is initialised by the first one made in a process (unless
/// something else, such as mpi4py, already has) and finalised when that one is dropped.
pub struct MpiWorld {
    world: SimpleCommunicator,
    _universe: Option<Universe>,
}

impl MpiWorld {
    /// The world communicator, initialising MPI if nothing has yet.
    pub fn initialize() -> Self {
        let universe = mpi::initialize_with_threading(mpi::Threading::Funneled).map(|(universe, _)| universe);
        MpiWorld {
            world: SimpleCommunicator::world(),
            _universe: universe,
        }
    }

    /// Ends every process of the run with exit status `code` (MPI_Abort): what a rank does
    /// when it cannot go on, so that the others do not wait for it in a collective.
    pub fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }
}

// SAFETY: the world communicator is a handle MPI lets any thread use under
// MPI_THREAD_SERIALIZED, which `initialize` asks for; a simulation calls it from one thread at
// a time (its `&mut self` step), so calls are never concurrent.
unsafe impl Send for MpiWorld {}
// SAFETY: as for Send: shared references are only used by the one thread stepping the run.
unsafe impl Sync for MpiWorld {}

/// A message length as MPI's count (messages past 2³¹ − 1 bytes would need splitting: far
/// beyond any ghost layer — 10⁸ particles' rows are 10 GB over all ranks, not per message).
fn count(len: usize) -> Count {
    Count::try_from(len).expect("an MPI message of more than 2^31 - 1 bytes")
}

impl Communicator for MpiWorld {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn all_gather(&self, local: &[u8]) -> Vec<Vec<u8>> {
        let size = self.size();
        let mut counts = vec![0 as Count; size];
        self.world.all_gather_into(&count(local.len()), &mut counts[..]);
        let mut displacements = Vec::with_capacity(size);
        let mut total = 0usize;
        for &c in &counts {
            displacements.push(count(total));
            total += c as usize;
        }
        if total == 0 {
            // Nothing to move (a barrier): MPI refuses the empty buffers' dangling pointers.
            return vec![Vec::new(); size];
        }
        let mut buffer = vec![0u8; total];
        {
            let mut parts = PartitionMut::new(&mut buffer[..], &counts[..], &displacements[..]);
            self.world.all_gather_varcount_into(local, &mut parts);
        }
        let mut out = Vec::with_capacity(size);
        let mut start = 0;
        for &c in &counts {
            out.push(buffer[start..start + c as usize].to_vec());
            start += c as usize;
        }
        out
    }

    fn exchange(&self, sends: &[(usize, Vec<u8>)], from: &[usize]) -> Vec<Vec<u8>> {
        mpi::request::scope(|scope| {
            let pending: Vec<_> = sends
                .iter()
                .map(|(to, bytes)| self.world.process_at_rank(*to as i32).immediate_send(scope, &bytes[..]))
                .collect();
            let received = from
                .iter()
                .map(|&f| self.world.process_at_rank(f as i32).receive_vec::<u8>().0)
                .collect();
            for request in pending {
                request.wait();
            }
            received
        })
    }
}
