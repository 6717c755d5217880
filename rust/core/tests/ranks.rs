//! A DEM run split over ranks (docs/parallel.md §3; ranks as threads of this process): the
//! same scene on one rank and on 2 and 3 agrees particle by particle to round-off over a
//! short window and keeps every particle exactly once, particles migrating between ranks and
//! through the split periodic faces.

mod common;

use common::ranks_scene::{scene, L};
use demcfd_core::parallel::{Communicator, LocalRanks};
use demcfd_core::Simulation;

/// (id, position, velocity) of every particle a simulation owns, by id.
fn owned(sim: &Simulation) -> Vec<(u32, [f64; 3], [f64; 3])> {
    let p = sim.particles();
    let mut out: Vec<_> = (0..p.len())
        .filter(|&s| !sim.is_ghost(s))
        .map(|s| {
            let (x, v) = (p.position[s], p.velocity[s]);
            (p.id[s], [x[0], x[1], x[2]], [v[0], v[1], v[2]])
        })
        .collect();
    out.sort_by_key(|e| e.0);
    out
}

#[test]
fn ranks_agree_with_one_rank_and_keep_every_particle() {
    let (input, config) = scene();
    let steps = 2000;
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let reference = owned(&one);
    assert!(one.diagnostics().pair_contacts > 0);
    for ranks in [2, 3] {
        let parts = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.5e-3).unwrap();
            assert_eq!(sim.rank_and_size(), (comm.rank(), ranks));
            sim.step_n(steps).unwrap();
            let d = sim.diagnostics();
            (owned(&sim), sim.rank_traffic(), (d.kinetic_energy, d.pair_contacts))
        });
        // The ranks' diagnostics add up to the one rank's: each particle and contact once.
        let d1 = one.diagnostics();
        let kinetic: f64 = parts.iter().map(|p| p.2 .0).sum();
        let contacts: usize = parts.iter().map(|p| p.2 .1).sum();
        assert!(
            (kinetic / d1.kinetic_energy - 1.0).abs() < 1e-12,
            "{kinetic} against {}",
            d1.kinetic_energy
        );
        assert_eq!(contacts, d1.pair_contacts);
        let traffic: Vec<(u64, usize, u64)> = parts.iter().map(|p| p.1).collect();
        let parts: Vec<_> = parts.into_iter().map(|p| p.0).collect();
        // Particles crossed between ranks, every rank held ghosts, and sent them every step.
        assert!(traffic.iter().map(|t| t.0).sum::<u64>() > 0, "{traffic:?}");
        assert!(traffic.iter().all(|t| t.1 > 0 && t.2 > 0), "{traffic:?}");
        let mut all: Vec<_> = parts.iter().flatten().copied().collect();
        all.sort_by_key(|e| e.0);
        assert_eq!(all.len(), reference.len(), "{ranks} ranks: every particle once");
        let mut worst: f64 = 0.0;
        for (a, b) in all.iter().zip(&reference) {
            assert_eq!(a.0, b.0);
            for k in 0..3 {
                // Positions compared through the periodic faces (an owner wraps at its rebuilds).
                let mut d = (a.1[k] - b.1[k]).abs();
                if k < 2 {
                    d = d.min(L - d);
                }
                worst = worst.max(d);
            }
        }
        let sizes: Vec<usize> = parts.iter().map(Vec::len).collect();
        println!(
            "{ranks} ranks: particles per rank {sizes:?}, (migrated, ghosts, bytes sent) {traffic:?}, largest position difference {worst:.3e} m"
        );
        // Round-off (the pairs through a split periodic face see their partner's image from
        // x + L, and a particle's sums come in another order), grown by the gas's collisions:
        // 7e-16 m at 2,000 steps on two ranks (2026-12-24), 1e-18 m at 1,000; over 12,000 steps
        // it grows to 6e-7 m, as any two runs of a chaotic flow that differ at round-off do.
        assert!(worst < 1e-12, "{ranks} ranks: {worst:e} m");
        assert!(sizes.iter().all(|&n| n > 0));
    }
}
