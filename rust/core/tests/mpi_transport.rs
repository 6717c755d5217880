//! The MPI transport on however many ranks the launcher started (`cargo test --features mpi`
//! runs it as one rank; .ci/run also under `mpirun -np 3`): collectives in rank order, a ring
//! of point-to-point messages, and a decomposition built from each rank's share of the
//! particles equal to the one a single process builds from all of them.

use demcfd_core::parallel::comm::{all_max_f64, all_sum_f64, all_sum_u64};
use demcfd_core::parallel::decomposition::RankParticles;
use demcfd_core::parallel::{Communicator, Decomposition, MpiWorld, Region, SingleProcess};

#[test]
fn collectives_exchanges_and_the_decomposition_agree_on_every_rank() {
    let comm = MpiWorld::initialize();
    let (rank, size) = (comm.rank(), comm.size());
    // All-gather in rank order, parts of different lengths.
    let parts = comm.all_gather(&vec![rank as u8; rank + 1]);
    for (q, part) in parts.iter().enumerate() {
        assert_eq!(part, &vec![q as u8; q + 1]);
    }
    // Reductions: exact counts; f64 in rank order, the same bits as a sum taken in one place.
    let n = size as u64;
    assert_eq!(all_sum_u64(&comm, &[rank as u64, 1]), vec![n * (n - 1) / 2, n]);
    let mut expected = 0.0;
    for q in 0..size {
        expected += 0.1 * q as f64;
    }
    assert_eq!(
        all_sum_f64(&comm, &[0.1 * rank as f64])[0].to_bits(),
        expected.to_bits()
    );
    assert_eq!(all_max_f64(&comm, &[rank as f64]), vec![(size - 1) as f64]);
    // A ring, twice (messages between two ranks keep their order).
    let next = (rank + 1) % size;
    let prev = (rank + size - 1) % size;
    for round in 0..2u8 {
        let got = comm.exchange(&[(next, vec![rank as u8, round])], &[prev]);
        assert_eq!(got, vec![vec![prev as u8, round]]);
    }
    // The decomposition: every rank holds every size-th point of one cloud.
    let points: Vec<[f64; 3]> = (0..4000)
        .map(|i| {
            let t = i as f64;
            [
                (t * 0.618_033_988_7).fract(),
                (t * 0.754_877_666).fract(),
                (t * 0.569_840_29).fract().powi(2),
            ]
        })
        .collect();
    let bounds = Region {
        lower: [0.0; 3],
        upper: [1.0; 3],
    };
    let mine: Vec<[f64; 3]> = points.iter().skip(rank).step_by(size).copied().collect();
    let tree = Decomposition::bisect_particles(&comm, bounds, [true, true, false], 0.01, 0.05, &mine)
        .expect("room for the cuts");
    // The tree a single process holding every point makes for as many ranks.
    let reference = Decomposition::bisect(
        bounds,
        [true, true, false],
        size,
        0.01,
        0.05,
        &mut RankParticles::new(&SingleProcess, &points),
    )
    .unwrap();
    assert_eq!(tree, reference);
}
