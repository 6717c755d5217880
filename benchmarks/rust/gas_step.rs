//! Profiling harness of the gas: times the pressure solve on n³ boxes and the parts of a gas
//! step with seed particles filling the lower half of an nx × ny × nz grid of 0.5 mm cells.
//!
//!     cargo run --release --example gas_step -- 80 40 80 500000 5 2 [contacts [packed]]
//!     (cells x y z, particles, gas steps, threads; optionally the contacts every particle
//!     is given, 0 by default: 2 or more puts them all in a packing, so the packed-surface
//!     drag of docs/coupling.md is evaluated for each; `packed`: instead of pseudo-random
//!     positions, the random packing of tests/data (8,538 particles, 4 × 4 × 7.4 mm) tiled
//!     across the grid, the particle count taken from it)

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::Vec3;
use std::time::Instant;

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .take(7)
        .map(|s| s.parse().expect("integer"))
        .collect();
    let (nx, ny, nz, count, steps, threads) = (a[0], a[1], a[2], a[3], a[4], a[5]);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    let h = 0.5e-3;
    let b = [
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::PressureOutlet { pressure: 0.0 },
    ];
    let grid = Grid::new([nx, ny, nz], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig::air(grid)).unwrap();
    // Particles at solid fraction 0.6 in the lower part, pseudo-random, moving slowly.
    let vol = std::f64::consts::PI / 6.0 * (250e-6f64).powi(3);
    let height = count as f64 * vol / 0.6 / (nx as f64 * ny as f64 * h * h);
    let mut s = 1u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let x: Vec<Vec3> = if std::env::args().nth(8).as_deref() == Some("packed") {
        let tile: Vec<Vec3> = include_bytes!("../../rust/core/tests/data/packed_column_4mm.f32")
            .chunks(12)
            .map(|c| {
                let f = |k: usize| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()) as f64;
                Vec3::new(f(0), f(1), f(2))
            })
            .collect();
        let (tx, ty) = ((nx as f64 * h / 4e-3) as usize, (ny as f64 * h / 4e-3) as usize);
        (0..tx * ty)
            .flat_map(|t| {
                let shift = Vec3::new((t % tx) as f64 * 4e-3, (t / tx) as f64 * 4e-3, 0.0);
                tile.iter().map(move |p| p + shift)
            })
            .collect()
    } else {
        (0..count)
            .map(|_| Vec3::new(rnd() * nx as f64 * h, rnd() * ny as f64 * h, rnd() * height))
            .collect()
    };
    let count = x.len();
    let v: Vec<Vec3> = (0..count).map(|_| Vec3::new(0.0, 0.0, -0.01 * rnd())).collect();
    let contacts = vec![a.get(6).copied().unwrap_or(0) as u32; count];
    let r = vec![125e-6; count];
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &r,
        contacts: &contacts,
        material: &[],
        coarse_grain: &[],
    };
    let mut f = vec![Vec3::zeros(); count];
    gas.start(&view);
    gas.step(&view, 1e-4, &mut f).unwrap();
    gas.timers = Default::default();
    let t = Instant::now();
    let mut iterations = 0;
    let mut solve = 0.0;
    for _ in 0..steps {
        gas.step(&view, 1e-4, &mut f).unwrap();
        iterations += gas.last_solve.iterations;
        solve += gas.last_solve.seconds;
    }
    let per = t.elapsed().as_secs_f64() / steps as f64;
    let tm = gas.timers;
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / steps as f64;
    println!(
        "{nx}x{ny}x{nz} cells ({}), {count} particles ({} contacts each), {threads} thread(s): {:.1} ms per gas step = void fraction {:.1} + coupling {:.1} + momentum {:.1} + pressure {:.1} ms (solve {:.1} ms); {:.1} CG iterations per solve",
        nx * ny * nz,
        contacts[0],
        per * 1e3,
        ms(tm.void_fraction),
        ms(tm.coupling),
        ms(tm.momentum),
        ms(tm.pressure),
        solve * 1e3 / steps as f64,
        iterations as f64 / steps as f64
    );
}
