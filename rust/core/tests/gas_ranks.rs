//! The gas step over ranks (docs/parallel.md §4) against one process: a punch descending in a
//! die with a plug of powder riding on it, the particles split among 2 and 3 ranks (threads
//! standing for processes). Each rank spreads its own particles, the cell sums are added over
//! the ranks, and the predictor and the immersed boundary's sampling are shared out by planes.
//! Without particles every stage is the one-process arithmetic, so the gas must be the same
//! bits; with them the sums are taken in another order, so it agrees to round-off. Every rank
//! always holds the same bits, and two threads per rank give the bits of one.

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, OneProcess, ParticleView};
use demcfd_core::parallel::{Communicator, GasRanks, LocalRanks};
use demcfd_core::walls::motion::Motion;
use demcfd_core::walls::sdf::Shape;
use demcfd_core::walls::Wall;
use demcfd_core::Vec3;

const SPEED: f64 = 0.2;
const DT: f64 = 2e-4;

/// The die (a plate 12 mm thick with a 8 mm square hole on a 16 × 16 × 24 mm box of 1 mm cells,
/// outlet at the top) and its punch, whose face starts 9 mm above the floor and descends.
fn die_gas() -> GasSolver {
    let h = 1e-3;
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let grid = Grid::new([16, 16, 24], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig {
        gravity: Vec3::new(0.0, 0.0, -9.81),
        ..GasConfig::air(grid)
    })
    .unwrap();
    let c = Vec3::new(8.3e-3, 7.9e-3, 0.0);
    let hole = Shape::Box {
        half_extents: Vec3::new(4e-3, 4e-3, 30e-3),
    }
    .transformed(Default::default(), c);
    let plate = Shape::Box {
        half_extents: Vec3::new(1.0, 1.0, 6e-3),
    }
    .transformed(Default::default(), Vec3::new(0.0, 0.0, 6e-3));
    let punch = Wall::new(
        Shape::Box {
            half_extents: Vec3::new(4e-3, 4e-3, 8e-3),
        }
        .transformed(Default::default(), c + Vec3::new(0.0, 0.0, 1e-3)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(0.0, 0.0, -SPEED),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![Wall::new(plate.difference(hole), 0), punch]);
    gas
}

/// A plug of particles (r = 0.25 mm, 4 layers, simple cubic) on the punch face, in slot order.
fn plug() -> Vec<Vec3> {
    let (r, across) = (0.25e-3, 16);
    (0..4 * across * across)
        .map(|m| {
            let (i, j, k) = (m % across, (m / across) % across, m / (across * across));
            let at = |n: usize| (2 * n + 1) as f64 * r - 4e-3;
            Vec3::new(8.3e-3 + at(i), 7.9e-3 + at(j), 9e-3 + (2 * k + 1) as f64 * r)
        })
        .collect()
}

/// What a run gives: face velocities, pressure, solid fractions, iterations per step, forces.
type Run = ([Vec<f64>; 3], Vec<f64>, Vec<f64>, Vec<usize>, Vec<Vec3>);

/// `steps` gas steps with the particles `x` (moved with the punch), on one process or as a rank
/// of `ranks`.
fn run(steps: usize, mut x: Vec<Vec3>, ranks: Option<&GasRanks<'_>>) -> Run {
    let mut gas = die_gas();
    let v = vec![Vec3::new(0.0, 0.0, -SPEED); x.len()];
    let radii = vec![0.25e-3; x.len()];
    let mut forces = vec![Vec3::zeros(); x.len()];
    let mut iterations = Vec::new();
    for step in 0..=steps {
        let particles = ParticleView {
            positions: &x,
            velocities: &v,
            radii: &radii,
            contacts: &[],
            material: &[],
            coarse_grain: &[],
        };
        match (step, ranks) {
            (0, Some(r)) => gas.start_with(&particles, r),
            (0, None) => gas.start(&particles),
            (_, Some(r)) => gas.step_with(&particles, DT, &mut forces, r).unwrap(),
            (_, None) => gas.step_with(&particles, DT, &mut forces, &OneProcess).unwrap(),
        }
        if step > 0 {
            iterations.push(gas.last_solve.iterations);
        }
        for p in &mut x {
            p.z -= SPEED * DT;
        }
    }
    let alpha = gas.immersed.as_ref().unwrap().cell_solid().to_vec();
    (gas.velocity.clone(), gas.pressure.clone(), alpha, iterations, forces)
}

fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn largest(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn the_gas_over_ranks_is_one_process_s_bits_without_particles_and_its_round_off_with_them() {
    let steps = 12;
    for with_plug in [false, true] {
        let x = if with_plug { plug() } else { Vec::new() };
        let one = run(steps, x.clone(), None);
        assert!(largest(&one.0[2]) > 0.5 * SPEED, "the gas moves");
        for size in [2, 3] {
            let runs = LocalRanks::run(size, |comm| {
                // Each rank holds a contiguous part of the plug (as a spatial split would).
                let part = |r: usize| r * x.len() / size..(r + 1) * x.len() / size;
                let ranks = GasRanks::new(comm);
                let out = run(steps, x[part(comm.rank())].to_vec(), Some(&ranks));
                (out, ranks.bytes_sent.get())
            });
            for r in &runs[1..] {
                assert_eq!(r.0 .0, runs[0].0 .0, "{size} ranks: every rank the same velocities");
                assert_eq!(r.0 .1, runs[0].0 .1, "{size} ranks: every rank the same pressure");
            }
            assert!(runs.iter().all(|r| r.1 > 0), "every rank sent its part");
            let (u, p, alpha, iterations, _) = &runs[0].0;
            // The sampled walls are the same bits whatever the ranks.
            assert_eq!(alpha, &one.2, "{size} ranks: solid fractions");
            let forces: Vec<Vec3> = runs.iter().flat_map(|r| r.0 .4.iter().copied()).collect();
            let du = (0..3).map(|a| largest_difference(&u[a], &one.0[a])).fold(0.0, f64::max);
            let dp = largest_difference(p, &one.1);
            let df = forces
                .iter()
                .zip(&one.4)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            let f_scale = one.4.iter().map(|f| f.norm()).fold(0.0, f64::max);
            println!(
                "{size} ranks, plug {with_plug}: velocity {du:.3e} of {:.3e} m/s, pressure {dp:.3e} of {:.3e} Pa, force {df:.3e} of {f_scale:.3e} N, iterations {iterations:?} against {:?}",
                largest(&one.0[2]),
                largest(&one.1),
                one.3
            );
            if with_plug {
                assert!(du <= 1e-9 * largest(&one.0[2]), "{size} ranks: velocity {du:e}");
                assert!(dp <= 1e-9 * largest(&one.1), "{size} ranks: pressure {dp:e}");
                assert!(df <= 1e-9 * f_scale, "{size} ranks: forces {df:e}");
                assert!(
                    iterations.iter().zip(&one.3).all(|(a, b)| a.abs_diff(*b) <= 1),
                    "{size} ranks: iterations {iterations:?} against {:?}",
                    one.3
                );
            } else {
                assert_eq!(
                    (u, p, iterations),
                    (&one.0, &one.1, &one.3),
                    "{size} ranks: the same bits"
                );
            }
        }
    }
}

/// Two threads per rank give the bits of one thread per rank (each rank's stages take the
/// fixed pieces one process takes: slabs, planes, rows, chunks).
#[test]
fn threads_per_rank_keep_the_bits() {
    let runs: Vec<Vec<Run>> = [1, 2]
        .map(|threads| {
            LocalRanks::run(2, |comm| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let part = |r: usize| r * plug().len() / 2..(r + 1) * plug().len() / 2;
                pool.install(|| run(6, plug()[part(comm.rank())].to_vec(), Some(&GasRanks::new(comm))))
            })
        })
        .into();
    for (one, two) in runs[0].iter().zip(&runs[1]) {
        assert_eq!(
            (&one.0, &one.1, &one.3),
            (&two.0, &two.1, &two.3),
            "velocities, pressure, iterations"
        );
        assert_eq!(one.4, two.4, "forces");
    }
}
