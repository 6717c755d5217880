//! A packed plug with air drawn through it (tests/bed_ends.rs and the example bed_ends): the
//! random packing of tests/data cut to a depth (stacked for beds deeper than it), fixed in a
//! periodic column, and its pressure drop against Ergun × depth.
#![allow(dead_code)]

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::Vec3;
use std::time::{Duration, Instant};

/// A random packing of 8,538 seed particles, 4 × 4 mm across and 7.4 mm deep (solid fraction
/// 0.60 in its core): the central column of the settled 50,000-particle bed of
/// `benchmarks/dem_packed_bed.py`, stored as f32 (x, y, z) \[m\] in tests/data.
pub fn packed_column() -> Vec<Vec3> {
    let bytes = include_bytes!("../data/packed_column_4mm.f32");
    bytes
        .chunks(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()) as f64;
            Vec3::new(f(0), f(1), f(2))
        })
        .collect()
}

pub const D: f64 = 250e-6;
pub const SIDE: f64 = 4e-3;
pub const MU: f64 = 1.8e-5;
pub const RHO: f64 = 1.0;
/// Superficial velocity of the seed's suction through the die's powder \[m/s\].
pub const U: f64 = 0.083;

/// Particle–particle contacts of each particle (centres no farther apart than d, to 1 ppm),
/// periodic across x and y.
pub fn contacts(x: &[Vec3]) -> Vec<u32> {
    let mut z = vec![0u32; x.len()];
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&i, &j| x[i].z.total_cmp(&x[j].z));
    for (a, &i) in order.iter().enumerate() {
        for &j in &order[a + 1..] {
            if x[j].z - x[i].z > D * (1.0 + 1e-6) {
                break;
            }
            let mut s = x[i] - x[j];
            for a in 0..2 {
                s[a] -= SIDE * (s[a] / SIDE).round();
            }
            if s.norm() <= D * (1.0 + 1e-6) {
                z[i] += 1;
                z[j] += 1;
            }
        }
    }
    z
}

/// Depth of the slab of the packing a plug is cut from \[m\]: from z = 1.2 mm, clear of the
/// floor layer it was poured on, to 6.2 mm, below its free surface.
const SLAB: (f64, f64) = (1.2e-3, 6.2e-3);

/// The particles of the packing with centres in `depth` \[m\] from the slab's foot, moved
/// to start `lift` \[m\] above the inlet; deeper than the slab, slabs stacked (each copy
/// shifted across by a fraction of the side, so no column repeats).
pub fn plug(depth: f64, lift: f64) -> Vec<Vec3> {
    let column = packed_column();
    let slab = SLAB.1 - SLAB.0;
    let mut out = Vec::new();
    let mut copy = 0;
    while copy as f64 * slab < depth {
        let base = copy as f64 * slab;
        let across = Vec3::new(0.37 * copy as f64 * SIDE, 0.61 * copy as f64 * SIDE, 0.0);
        for p in &column {
            let z = base + p.z - SLAB.0;
            if p.z >= SLAB.0 && p.z < SLAB.1 && z < depth {
                let mut q = p + across;
                q.x = q.x.rem_euclid(SIDE);
                q.y = q.y.rem_euclid(SIDE);
                q.z = lift + z;
                out.push(q);
            }
        }
        copy += 1;
    }
    out
}

pub struct Drop {
    /// Δp / (Ergun × depth) − 1.
    pub error: f64,
    /// ε in the plug's core.
    pub core_void: f64,
    /// −dp/dz in the plug's core / Ergun − 1.
    pub core_error: f64,
    /// Wall time of a gas step.
    pub step_time: Duration,
}

/// Air without gravity on `grid` through the fixed seed particles at `x` \[m\] with their
/// `contacts`: the gas after three steps of 1e-4 s, and the wall time of one.
pub fn fixed_bed(grid: Grid, packed_surfaces: bool, x: &[Vec3], contacts: &[u32]) -> (GasSolver, Duration) {
    let mut gas = GasSolver::new(GasConfig {
        gravity: Vec3::zeros(),
        packed_surfaces,
        ..GasConfig::air(grid)
    })
    .unwrap();
    let r = vec![D / 2.0; x.len()];
    let v = vec![Vec3::zeros(); x.len()];
    let view = ParticleView {
        positions: x,
        velocities: &v,
        radii: &r,
        contacts,
        material: &[],
        coarse_grain: &[],
    };
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.start(&view);
    let clock = Instant::now();
    for _ in 0..3 {
        gas.step(&view, 1e-4, &mut forces).unwrap();
    }
    (gas, clock.elapsed() / 3)
}

/// Δp across a plug `depth_d` diameters deep on cells of `h` \[m\], its lower end `offset`
/// cells above a cell face, 2 mm of gas below and above it.
pub fn plug_drop(depth_d: f64, h: f64, offset: f64, packed_surfaces: bool) -> Drop {
    let depth = depth_d * D;
    let margin = (2e-3 / h).round() * h;
    let x = plug(depth, margin + offset * h);
    let n = (SIDE / h).round() as usize;
    let nz = ((2.0 * margin + depth) / h).ceil() as usize + 1;
    let b = drawn_column(U);
    let grid = Grid::new([n, n, nz], h, [0.0; 3], b).unwrap();
    let (gas, step_time) = fixed_bed(grid, packed_surfaces, &x, &contacts(&x));
    let g = &gas.config.grid;
    let layer = |k: usize, f: &[f64]| -> f64 {
        let cells = (0..n).flat_map(|j| (0..n).map(move |i| (i, j)));
        cells.map(|(i, j)| f[g.cell(i, j, k)]).sum::<f64>() / (n * n) as f64
    };
    // The core: the middle third of the plug, in whole cells.
    let (k0, k1) = (
        ((margin + offset * h + depth / 3.0) / h).ceil() as usize,
        ((margin + offset * h + 2.0 * depth / 3.0) / h).floor() as usize,
    );
    let core_void = (k0..=k1).map(|k| layer(k, &gas.void_fraction)).sum::<f64>() / (k1 - k0 + 1) as f64;
    let ergun = |e: f64| {
        150.0 * (1.0 - e).powi(2) * MU * U / (e.powi(3) * D * D) + 1.75 * (1.0 - e) * RHO * U * U / (e.powi(3) * D)
    };
    let drop = layer(1, &gas.pressure) - layer(nz - 2, &gas.pressure);
    let solid = x.len() as f64 * std::f64::consts::PI / 6.0 * D.powi(3);
    let equivalent_depth = solid / (SIDE * SIDE * (1.0 - core_void));
    let core_gradient = (layer(k0, &gas.pressure) - layer(k1, &gas.pressure)) / ((k1 - k0) as f64 * h);
    Drop {
        error: drop / (ergun(core_void) * equivalent_depth) - 1.0,
        core_void,
        core_error: core_gradient / ergun(core_void) - 1.0,
        step_time,
    }
}

/// The boundaries of a column with air drawn up through it: periodic sides, an inlet at z−
/// with the superficial `velocity` \[m/s\], an outlet at z+ at zero pressure.
pub fn drawn_column(velocity: f64) -> [Boundary; 6] {
    [
        Boundary::Periodic,
        Boundary::Periodic,
        Boundary::Periodic,
        Boundary::Periodic,
        Boundary::VelocityInlet {
            velocity: Vec3::new(0.0, 0.0, velocity),
        },
        Boundary::PressureOutlet { pressure: 0.0 },
    ]
}
