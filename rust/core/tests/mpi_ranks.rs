//! The DEM run over ranks (docs/parallel.md §3) on MPI's ranks: however many the launcher
//! started (`cargo test --features mpi` runs one; tests/test_mpi.py also 2 and 3 under
//! mpirun), every rank runs its part of the scene of tests/ranks.rs and the one-rank run of
//! the whole, and checks its particles against it; together the ranks hold every particle once.

mod common;

use common::ranks_scene::{scene, L};
use demcfd_core::parallel::comm::all_sum_u64;
use demcfd_core::parallel::{Communicator, MpiWorld};
use demcfd_core::Simulation;

#[test]
fn every_rank_agrees_with_one_rank_and_together_they_keep_every_particle() {
    let (input, config) = scene();
    let steps = 2000;
    let comm = MpiWorld::initialize();
    let (rank, size) = (comm.rank(), comm.size());
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let p1 = one.particles();
    let mut at = vec![[0.0; 3]; input.positions.len()];
    for s in 0..p1.len() {
        at[p1.id[s] as usize] = [p1.position[s][0], p1.position[s][1], p1.position[s][2]];
    }
    let mut sim = Simulation::new_rank(&input, config, Box::new(MpiWorld::initialize()), 0.5e-3).unwrap();
    assert_eq!(sim.rank_and_size(), (rank, size));
    sim.step_n(steps).unwrap();
    let p = sim.particles();
    let mut worst: f64 = 0.0;
    let mut owned = 0u64;
    for s in (0..p.len()).filter(|&s| !sim.is_ghost(s)) {
        owned += 1;
        let x = at[p.id[s] as usize];
        for (k, xk) in x.iter().enumerate() {
            let mut d = (p.position[s][k] - xk).abs();
            if k < 2 {
                d = d.min(L - d);
            }
            worst = worst.max(d);
        }
    }
    let total = all_sum_u64(&comm, &[owned])[0];
    println!(
        "rank {rank} of {size}: {owned} particles, largest position difference {worst:.3e} m, traffic {:?}",
        sim.rank_traffic()
    );
    assert_eq!(total, input.positions.len() as u64);
    assert!(worst < 1e-12, "rank {rank}: {worst:e} m");
}
