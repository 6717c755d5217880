//! Benchmark of the immersed boundary on the die-filling geometry (docs/method.md §5) with the gas
//! alone: the 80 × 40 × 80 grid of 0.5 mm cells (x ∈ ±20 mm, y ∈ 0–20 mm, z ∈ −20–20 mm), the
//! D-shaped container (40 mm half-cylinder) with its floor at z = 0, the 10 × 10 mm die 10 mm
//! from the flat wall, and the 10 × 10 × 20 mm punch descending at 0.1 m/s from z = 0.
//!
//! Reports the one-off solid-fraction pass of the static walls, the per-step placement of the
//! moving punch, cells left out of the pressure solve, and the gas step with no walls, with
//! static walls (the punch held still) and with the moving punch.
//!
//!     cargo run --release --example ibm_cost -- 10 2     (gas steps, threads)

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::walls::motion::Motion;
use demcfd_core::walls::sdf::Shape;
use demcfd_core::walls::Wall;
use demcfd_core::Vec3;
use std::time::Instant;

const NO_PARTICLES: ParticleView<'static> = ParticleView {
    positions: &[],
    velocities: &[],
    radii: &[],
    contacts: &[],
    material: &[],
    coarse_grain: &[],
};

fn walls(moving: bool) -> Vec<Wall> {
    let r = 20e-3;
    let cavity = Shape::half_cylinder(r, 1.0);
    let floor = Shape::HalfSpace {
        point: Vec3::zeros(),
        normal: Vec3::z(),
    };
    let hole = Shape::Box {
        half_extents: Vec3::new(5e-3, 5e-3, 1.0),
    }
    .transformed(Default::default(), Vec3::new(0.0, 10e-3, 0.0));
    let container = Shape::Union(vec![Shape::Complement(Box::new(cavity)), floor]).difference(hole);
    let punch = Shape::Box {
        half_extents: Vec3::new(5e-3, 5e-3, 10e-3),
    }
    .transformed(Default::default(), Vec3::new(0.0, 10e-3, -10e-3));
    let motion = if moving {
        Motion::Linear {
            velocity: Vec3::new(0.0, 0.0, -0.1),
            start: 0.0,
            stop: 0.2,
        }
    } else {
        Motion::Static
    };
    vec![Wall::new(container, 0), Wall::new(punch, 0).moving(motion)]
}

fn gas() -> GasSolver {
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let grid = Grid::new([80, 40, 80], 0.5e-3, [-20e-3, 0.0, -20e-3], b).unwrap();
    GasSolver::new(GasConfig {
        gravity: Vec3::zeros(),
        ..GasConfig::air(grid)
    })
    .unwrap()
}

/// Mean wall time of a gas step of 1e-4 s \[ms\] after two warm-up steps, and the solver.
fn time_steps(mut g: GasSolver, steps: usize) -> (f64, GasSolver) {
    for _ in 0..2 {
        g.step(&NO_PARTICLES, 1e-4, &mut []).unwrap();
    }
    let t = Instant::now();
    for _ in 0..steps {
        g.step(&NO_PARTICLES, 1e-4, &mut []).unwrap();
    }
    (t.elapsed().as_secs_f64() * 1e3 / steps as f64, g)
}

fn main() {
    let a: Vec<usize> = std::env::args().skip(1).map(|s| s.parse().expect("integer")).collect();
    let (steps, threads) = (a.first().copied().unwrap_or(10), a.get(1).copied().unwrap_or(2));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();

    let (plain, g) = time_steps(gas(), steps);
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / (steps + 2) as f64;
    println!(
        "gas step, no walls: {plain:.1} ms (momentum {:.1}, pressure {:.1} ms)",
        ms(g.timers.momentum),
        ms(g.timers.pressure)
    );

    for moving in [false, true] {
        let mut g = gas();
        let t = Instant::now();
        g.set_walls(walls(moving));
        let setup = t.elapsed().as_secs_f64() * 1e3;
        let excluded = g.immersed.as_ref().unwrap().excluded_count();
        let (per_step, g) = time_steps(g, steps);
        let ibm = g.immersed.as_ref().unwrap();
        let update = g.timers.immersed_boundary.as_secs_f64() * 1e3 / (steps + 2) as f64;
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / (steps + 2) as f64;
        println!(
            "{}: set-up {setup:.0} ms, placement {update:.2} ms/step ({} control volumes), {excluded} of {} cells out of the pressure solve, gas step {per_step:.1} ms (momentum {:.1}, pressure {:.1} ms, {} iterations)",
            if moving { "moving punch" } else { "static walls" },
            ibm.last_update_volumes,
            g.config.grid.cell_count(),
            ms(g.timers.momentum),
            ms(g.timers.pressure),
            g.last_solve.iterations
        );
    }
}
