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
        // 7e-16 m at 2,000 steps on two ranks (2026-12-24), 1e-18 m at 1,000, 4.6e-14 m at
        // 6,000 (3.6e-13 m on 3 to 5 ranks, see the test of wrapped contacts below).
        assert!(worst < 1e-12, "{ranks} ranks: {worst:e} m");
        assert!(sizes.iter().all(|&n| n > 0));
    }
}

/// The smallest distance between two positions through the periodic faces (x and y).
fn periodic_distance(a: demcfd_core::Vec3, b: demcfd_core::Vec3) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let mut d = (a[k] - b[k]).abs();
        if k < 2 {
            d = d.min(L - d);
        }
        d2 += d * d;
    }
    d2.sqrt()
}

#[test]
fn every_rank_reads_the_whole_run_as_one_rank_holds_it() {
    // Cuts on a particle diameter, as the Python front makes them.
    const GRAIN: f64 = 0.25e-3;
    // The box's top just over the highest layer: particles thrown upwards leave the domain.
    let (input, mut config) = scene();
    let top = input.positions.iter().map(|x| x[2]).fold(0.0, f64::max) + 0.05e-3;
    config.domain = Some(demcfd_core::Domain::new([0.0, 0.0, -L], [L, L, top]).unwrap());
    let steps = 1500;
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let lost = one.lost_of_run();
    assert!(lost.len() > 5, "{} lost in {} s", lost.len(), one.time());
    let (ids, x) = (one.ids_of_run(), one.vectors_of_run(&one.particles().position));
    let load = one.wall_loads_of_run()[0].force;
    let d = one.diagnostics_of_run();
    assert_eq!(ids, one.particles().ids_ascending());
    assert!(load.z < 0.0, "the particles press on the floor: {load}");
    for ranks in [2, 3] {
        let runs = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), GRAIN).unwrap();
            sim.step_n(steps).unwrap();
            let masses = sim.scalars_of_run(&sim.particles().mass);
            let positions = sim.vectors_of_run(&sim.particles().position);
            let count = sim.particle_count_of_run();
            let (loads, d, lost) = (sim.wall_loads_of_run(), sim.diagnostics_of_run(), sim.lost_of_run());
            (sim.ids_of_run(), positions, masses, count, loads, d, lost)
        });
        for run in &runs {
            assert_eq!(run.0, ids, "{ranks} ranks: the same ids on every rank");
            assert_eq!(run.3, ids.len());
            assert_eq!(run.2, one.scalars_of_run(&one.particles().mass));
            let worst = run
                .1
                .iter()
                .zip(&x)
                .map(|(a, b)| periodic_distance(*a, *b))
                .fold(0.0, f64::max);
            assert!(worst < 1e-12, "{ranks} ranks: {worst:e} m");
            assert!(
                (run.4[0].force - load).norm() <= 1e-9 * load.norm(),
                "{} against {load}",
                run.4[0].force
            );
            let rd = &run.5;
            assert!((rd.kinetic_energy / d.kinetic_energy - 1.0).abs() < 1e-9);
            assert_eq!((rd.pair_contacts, rd.wall_contacts), (d.pair_contacts, d.wall_contacts));
            assert_eq!((rd.particles_lost, rd.mass_lost), (d.particles_lost, d.mass_lost));
            let keys = |l: &[demcfd_core::LostParticle]| l.iter().map(|l| (l.step, l.id)).collect::<Vec<_>>();
            assert_eq!(
                keys(&run.6),
                keys(&lost),
                "{ranks} ranks: each lost particle once, in one order"
            );
        }
        // Every rank read the same bits.
        for run in &runs[1..] {
            assert_eq!((&run.1, &run.4, &run.5), (&runs[0].1, &runs[0].4, &runs[0].5));
        }
    }
}

#[test]
fn a_fault_on_one_rank_stops_every_rank_at_the_same_step() {
    let (input, config) = scene();
    let errors = LocalRanks::run(3, |comm| {
        let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.5e-3).unwrap();
        sim.step_n(50).unwrap();
        if comm.rank() == 1 {
            let slot = (0..sim.particles().len()).find(|&s| !sim.is_ghost(s)).unwrap();
            sim.inject_nan("particle_velocity", slot).unwrap();
        }
        // Each rank stops after the same steps with an error; none waits for the others.
        let error = sim.step_n(100).unwrap_err().to_string();
        (sim.steps(), error)
    });
    assert!(errors.iter().all(|e| e.0 == errors[0].0), "{errors:?}");
    assert!(errors[1].1.contains("particle"), "{}", errors[1].1);
    for e in [&errors[0], &errors[2]] {
        assert!(e.1.contains("another rank") || e.1.contains("rank 1"), "{}", e.1);
    }
}

#[test]
fn a_contact_keeps_its_history_when_its_particle_wraps_through_a_split_periodic_face() {
    // On 3 and 5 ranks some rank spans a periodic axis that another cut splits: a particle it
    // wraps at a rebuild changes image on its neighbours, and its contacts must keep their
    // tangential histories (they were lost before: 1e-7 m from one rank at 5,000 steps on 3
    // ranks, 9e-7 m at 6,000; with the histories 4.5e-14 and 3.6e-13 m).
    let (input, config) = scene();
    let steps = 6000;
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let reference = one.vectors_of_run(&one.particles().position);
    for ranks in [3, 5] {
        let worst = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.5e-3).unwrap();
            sim.step_n(steps).unwrap();
            let x = sim.vectors_of_run(&sim.particles().position);
            x.iter()
                .zip(&reference)
                .map(|(a, b)| periodic_distance(*a, *b))
                .fold(0.0, f64::max)
        });
        assert!(worst.iter().all(|&w| w < 1e-11), "{ranks} ranks: {worst:?} m");
    }
}

#[test]
fn ranks_rebalance_as_the_particles_pile_up_and_still_follow_one_rank() {
    // Gravity along −x drives the granular gas against a wall at x = 0: the ranks cut along x
    // at the start fall out of balance, and a rebuild moves the cuts. Measured: 3 ranks 5
    // rebalances, 1.075 at the end against 1.655 without; 4 ranks 5, 1.033; every run 2.3e-14 m
    // from one rank, rebalanced or not (at 3,000 steps 1.9e-9 m, rebalanced or not: the
    // piling flow grows round-off fast).
    let (input, mut config) = scene();
    config.gravity = [-200.0, 0.0, -9.81];
    config.periodic = [false, true, false];
    config.walls.push(common::plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]));
    config.walls.push(common::plane([L, 0.0, 0.0], [-1.0, 0.0, 0.0]));
    let steps = 2000;
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let reference = one.vectors_of_run(&one.particles().position);
    for (ranks, above) in [
        (3, demcfd_core::simulation::ranks::DEFAULT_REBALANCE_ABOVE),
        (3, f64::INFINITY),
        (4, 1.1),
    ] {
        let runs = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.25e-3).unwrap();
            for bad in [0.5, f64::NAN] {
                let e = sim.set_rebalance_above(bad).unwrap_err().to_string();
                assert!(e.contains("rebalance_above"), "{e}");
            }
            sim.set_rebalance_above(above).unwrap();
            sim.step_n(steps).unwrap();
            let x = sim.vectors_of_run(&sim.particles().position);
            let worst = x
                .iter()
                .zip(&reference)
                .map(|(a, b)| periodic_distance(*a, *b))
                .fold(0.0, f64::max);
            let owned: Vec<usize> = sim.ranks_of_run().iter().map(|r| r.particles).collect();
            (worst, sim.rebalances(), owned)
        });
        let (worst, rebalances, owned) = &runs[0];
        let mean = owned.iter().sum::<usize>() as f64 / ranks as f64;
        let imbalance = *owned.iter().max().unwrap() as f64 / mean;
        println!("{ranks} ranks, rebalance above {above}: {rebalances} rebalances, particles per rank {owned:?} (imbalance {imbalance:.3}), {worst:.1e} m from one rank");
        assert!(runs.iter().all(|r| r.0 < 1e-12), "{ranks} ranks: {worst:e} m");
        assert_eq!(owned.iter().sum::<usize>(), reference.len());
        if above.is_finite() {
            assert!(*rebalances >= 1);
            assert!(imbalance < 1.25, "{imbalance}");
        } else {
            assert_eq!(*rebalances, 0);
            assert!(
                imbalance > 1.25,
                "without rebalancing the piled ranks stay loaded: {imbalance}"
            );
        }
    }
}

#[test]
fn the_same_ranks_give_the_same_bits_run_to_run() {
    let (input, config) = scene();
    let run = || {
        LocalRanks::run(3, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.5e-3).unwrap();
            sim.step_n(1500).unwrap();
            let p = sim.particles();
            (
                sim.vectors_of_run(&p.position),
                sim.vectors_of_run(&p.velocity),
                sim.diagnostics_of_run(),
            )
        })
    };
    let (first, second) = (run(), run());
    assert_eq!(first, second);
}

/// The ranks' scene with air blown up through it from the floor at `inlet` \[m/s\] (superficial):
/// a gas box periodic along x and y, 1 mm cells, 24 mm high, open at the top; the floor is a
/// distributor the particles rest on and the gas passes.
fn blown_scene(inlet: f64) -> (demcfd_core::ParticleInput, demcfd_core::SimulationConfig) {
    use demcfd_core::gas::{Boundary, GasConfig, Grid};
    let (input, mut config) = scene();
    let grid = Grid::new(
        [6, 6, 24],
        L / 6.0,
        [0.0; 3],
        [
            Boundary::Periodic,
            Boundary::Periodic,
            Boundary::Periodic,
            Boundary::Periodic,
            Boundary::VelocityInlet {
                velocity: demcfd_core::Vec3::new(0.0, 0.0, inlet),
            },
            Boundary::PressureOutlet { pressure: 0.0 },
        ],
    )
    .unwrap();
    config.domain = None; // the gas box
    config.gas = Some(GasConfig {
        immersed_walls: false,
        ..GasConfig::air(grid)
    });
    (input, config)
}

#[test]
fn the_gas_over_ranks_is_every_rank_s_whole_and_follows_one_rank() {
    // 0.5 m/s: above the bed's minimum fluidisation (about 0.05 m/s), the bed lifts and mixes,
    // particles move between the ranks and some pack on the floor (the packed-surface drag).
    let (input, config) = blown_scene(0.5);
    let steps = 1500;
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(steps).unwrap();
    let gas = one.gas().unwrap();
    assert!(gas.steps > 10, "{} gas steps", gas.steps);
    let x = one.vectors_of_run(&one.particles().position);
    let f = one.vectors_of_run(one.gas_forces());
    let lifted = one
        .vectors_of_run(&one.particles().velocity)
        .iter()
        .map(|v| v.z)
        .sum::<f64>();
    assert!(lifted > 0.0, "the gas lifts the bed: Σ v_z = {lifted}");
    let drag_up: f64 = f.iter().map(|f| f.z).sum();
    for ranks in [2, 3] {
        let runs = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.25e-3).unwrap();
            sim.step_n(steps).unwrap();
            let g = sim.gas().unwrap();
            let fields = (g.pressure.clone(), g.velocity.clone(), g.void_fraction.clone());
            let solve = (g.steps, g.last_solve.iterations);
            let forces = sim.vectors_of_run(sim.gas_forces());
            let positions = sim.vectors_of_run(&sim.particles().position);
            (fields, solve, forces, positions, sim.rank_traffic().0)
        });
        // Every rank holds the same gas, bit for bit.
        for run in &runs[1..] {
            assert_eq!(run.0, runs[0].0, "{ranks} ranks: one gas");
            assert_eq!((&run.2, &run.3), (&runs[0].2, &runs[0].3));
        }
        assert!(runs.iter().map(|r| r.4).sum::<u64>() > 0, "particles migrated");
        let (fields, solve, forces, positions, _) = &runs[0];
        assert_eq!(solve.0, gas.steps, "{ranks} ranks: the same gas steps");
        assert!(
            solve.1.abs_diff(gas.last_solve.iterations) <= 1,
            "pressure iterations {} against {}",
            solve.1,
            gas.last_solve.iterations
        );
        let worst = positions
            .iter()
            .zip(&x)
            .map(|(a, b)| periodic_distance(*a, *b))
            .fold(0.0, f64::max);
        let scale = gas.pressure.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        let dp = fields
            .0
            .iter()
            .zip(&gas.pressure)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let up: f64 = forces.iter().map(|f| f.z).sum();
        println!(
            "{ranks} ranks: {} gas steps, {} pressure iterations (one rank {}), largest position difference {worst:.3e} m, pressure {dp:.3e} of {scale:.3e} Pa, Σ gas force z {up:.6e} against {drag_up:.6e} N",
            solve.0, solve.1, gas.last_solve.iterations
        );
        // Round-off: over ranks each rank spreads its own particles to the cells in its slot
        // order and the cells' sums are added over the ranks in rank order, on one rank all in
        // one slot order, so the sums differ in the last bits, and the particles follow.
        assert!(worst < 1e-12, "{ranks} ranks: {worst:e} m");
        assert!(dp <= 1e-9 * scale, "{ranks} ranks: pressure {dp:e} Pa of {scale:e}");
        assert!((up / drag_up - 1.0).abs() < 1e-9, "{up} against {drag_up}");
    }
}

#[test]
fn a_run_over_ranks_restarts_from_its_checkpoint_with_the_same_bits_on_its_ranks_and_correctly_on_others() {
    // With air (the gas's state and held forces), particles leaving through the top (the lost
    // record), contacts with the floor and between particles (their histories by ids).
    let (input, config) = blown_scene(0.5);
    let (before, after) = (800, 700);
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    one.step_n(before + after).unwrap();
    let x = one.vectors_of_run(&one.particles().position);
    let d1 = one.diagnostics_of_run();
    let mut states = Vec::new();
    for ranks in [2, 3] {
        let runs = LocalRanks::run(ranks, |comm| {
            let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.25e-3).unwrap();
            sim.step_n(before).unwrap();
            let state = sim.checkpoint();
            sim.step_n(after).unwrap();
            (state, sim.vectors_of_run(&sim.particles().position))
        });
        for run in &runs[1..] {
            let differ: Vec<&str> = (run.0.reals.iter().zip(&runs[0].0.reals))
                .filter(|(a, b)| a != b)
                .map(|(a, _)| a.0.as_str())
                .chain(
                    (run.0.integers.iter().zip(&runs[0].0.integers))
                        .filter(|(a, b)| a != b)
                        .map(|(a, _)| a.0.as_str()),
                )
                .collect();
            assert!(
                differ.is_empty(),
                "{ranks} ranks: every rank writes the same state, not {differ:?}"
            );
        }
        states.push((ranks, runs[0].0.clone(), runs[0].1.clone()));
    }
    // Each checkpoint continued on 2 and on 3 ranks.
    for (written, state, uninterrupted) in &states {
        for ranks in [2, 3] {
            let runs = LocalRanks::run(ranks, |comm| {
                let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.25e-3).unwrap();
                sim.restore(state).unwrap();
                assert_eq!(sim.steps(), before);
                sim.step_n(after).unwrap();
                let d = sim.diagnostics_of_run();
                (
                    sim.vectors_of_run(&sim.particles().position),
                    d,
                    sim.particle_count_of_run(),
                )
            });
            for run in &runs[1..] {
                assert_eq!(run.0, runs[0].0, "the same bits on every rank");
            }
            let (positions, d, count) = &runs[0];
            assert_eq!(*count, x.len());
            let worst = |a: &[demcfd_core::Vec3], b: &[demcfd_core::Vec3]| {
                a.iter()
                    .zip(b)
                    .map(|(p, q)| periodic_distance(*p, *q))
                    .fold(0.0, f64::max)
            };
            let (to_one, to_uninterrupted) = (worst(positions, &x), worst(positions, uninterrupted));
            println!(
                "written on {written} ranks, continued on {ranks}: largest position difference {to_uninterrupted:.3e} m from the uninterrupted run, {to_one:.3e} m from one rank"
            );
            // On the ranks that wrote it the run goes on with the same bits; on others to
            // round-off (their pairs' forces summed in another order), as between ranks.
            if ranks == *written {
                assert_eq!(positions, uninterrupted, "{ranks} ranks: the same bits");
            }
            assert!(
                to_uninterrupted < 1e-12 && to_one < 1e-12,
                "{to_uninterrupted:e}, {to_one:e} m"
            );
            assert_eq!((d.pair_contacts, d.wall_contacts), (d1.pair_contacts, d1.wall_contacts));
            assert!((d.kinetic_energy / d1.kinetic_energy - 1.0).abs() < 1e-9);
        }
    }
    // A one-process checkpoint is refused over ranks, and one written over ranks in one
    // process, each saying why.
    let mut one = Simulation::new(&input, config.clone()).unwrap();
    let e = one.restore(&states[0].1).unwrap_err().to_string();
    assert!(e.contains("written over 2 ranks"), "{e}");
    let single = one.state();
    let errors = LocalRanks::run(2, |comm| {
        let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 0.25e-3).unwrap();
        sim.restore(&single).unwrap_err().to_string()
    });
    assert!(
        errors.iter().all(|e| e.contains("written by one process")),
        "{errors:?}"
    );
}

/// The particles of `scene` within `corner` of the box's x = y = 0 edge, thrown up and along +x
/// and +y at 6, 3 and 2 m/s: a cluster too narrow to cut, so some ranks own no particle at the start.
fn corner_cluster(
    (input, config): (demcfd_core::ParticleInput, demcfd_core::SimulationConfig),
    corner: f64,
) -> (demcfd_core::ParticleInput, demcfd_core::SimulationConfig) {
    let keep: Vec<usize> = (0..input.positions.len())
        .filter(|&i| input.positions[i][0] < corner && input.positions[i][1] < corner)
        .collect();
    let cluster = demcfd_core::ParticleInput {
        positions: keep.iter().map(|&i| input.positions[i]).collect(),
        velocities: keep.iter().map(|&i| [3.0, 2.0, 6.0 + input.velocities[i][2]]).collect(),
        radii: keep.iter().map(|&i| input.radii[i]).collect(),
        ..Default::default()
    };
    (cluster, config)
}

#[test]
fn a_rank_that_owns_no_particle_at_the_start_takes_them_as_they_come() {
    // A cluster of 16 particles in a corner of the periodic box, thrown across it: on 3 ranks
    // (and 4), cuts on multiples of 1.5 mm, the cuts leave ranks empty at the start; they take particles as the cluster
    // crosses their boxes. Without gas, with the gas blown through the floor, and with the
    // floor moving (the rebuilds a moving wall's travel asks for, decided alike on every rank
    // even where one holds no particle: it hung before): every particle once, the one-rank run to round-off, and the same error on every rank for a
    // scene none can run.
    use demcfd_core::Motion;
    let moving_floor = |motion: Motion| {
        let (input, mut config) = scene();
        config.walls[0] = config.walls[0].clone().moving(motion);
        (input, config)
    };
    let sinking = moving_floor(Motion::Linear {
        velocity: demcfd_core::Vec3::new(0.0, 0.0, -0.3),
        start: 0.0,
        stop: f64::INFINITY,
    });
    // A floor turning about its normal stays where it is, but its turn counts as travel
    // through the particles' box: the ranks must agree on that box to rebuild alike.
    let turning = moving_floor(Motion::Spin {
        axis: demcfd_core::Vec3::z_axis(),
        center: demcfd_core::Vec3::new(0.5 * L, 0.5 * L, 0.0),
        rate: 40.0,
        start: 0.0,
        stop: f64::INFINITY,
    });
    for (name, scene) in [
        ("without gas", scene()),
        ("with gas", blown_scene(0.5)),
        ("a sinking floor", sinking),
        ("a turning floor", turning),
    ] {
        let (input, config) = corner_cluster(scene, 0.8e-3);
        assert_eq!(input.positions.len(), 16, "{name}");
        let steps = 1500;
        let mut one = Simulation::new(&input, config.clone()).unwrap();
        one.step_n(steps).unwrap();
        let reference = one.vectors_of_run(&one.particles().position);
        for ranks in [3, 4] {
            let runs = LocalRanks::run(ranks, |comm| {
                let mut sim = Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 1.5e-3).unwrap();
                let at_start: Vec<usize> = sim.ranks_of_run().iter().map(|r| r.particles).collect();
                sim.step_n(steps).unwrap();
                let x = sim.vectors_of_run(&sim.particles().position);
                let at_end: Vec<usize> = sim.ranks_of_run().iter().map(|r| r.particles).collect();
                (at_start, at_end, x, sim.rank_traffic().0)
            });
            let (at_start, at_end, x, _) = &runs[0];
            let migrated: u64 = runs.iter().map(|r| r.3).sum();
            let worst = x
                .iter()
                .zip(&reference)
                .map(|(a, b)| periodic_distance(*a, *b))
                .fold(0.0, f64::max);
            println!("{name}, {ranks} ranks: particles per rank {at_start:?} at the start, {at_end:?} after {steps} steps, {migrated} migrations, {worst:.1e} m from one rank");
            assert!(at_start.contains(&0), "{name}, {ranks} ranks: {at_start:?}");
            assert_eq!(at_end.iter().sum::<usize>(), reference.len());
            assert!(migrated > 0);
            assert!(worst < 1e-12, "{name}, {ranks} ranks: {worst:e} m");
        }
    }
    // A time step longer than the scene's critical one: refused alike on every rank, owning
    // particles or not.
    let (input, mut config) = corner_cluster(scene(), 0.8e-3);
    config.time_step = demcfd_core::TimeStep::Fixed(1e-3);
    let errors = LocalRanks::run(3, |comm| {
        Simulation::new_rank(&input, config.clone(), Box::new(comm.clone()), 1.5e-3)
            .err()
            .map(|e| e.to_string())
    });
    assert!(errors[0].is_some(), "{errors:?}");
    assert!(errors.iter().all(|e| e == &errors[0]), "{errors:?}");
}
