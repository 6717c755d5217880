//! The pressure drop of a packed bed to its ends (docs/coupling.md): a plug cut from the
//! random packing of tests/data, both ends free, fixed in a periodic column with air drawn
//! through it, against Ergun × depth at the void fraction the code computes in the plug's
//! core — with and without the packed-surface drag, on cells of 1 d and 2 d, over the plug's
//! offsets against the grid.

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::Vec3;

mod common;
use common::plug::{contacts, fixed_bed, plug, plug_drop, D, SIDE};

/// Within 2 % of Ergun × depth for a bed 20 d deep on 2 d cells, at any
/// offset against the grid (without the packed-surface drag: 15 % short, 0.8 h lost at
/// each end); the core's gradient the same with and without (the change acts at the ends).
#[test]
fn twenty_diameter_plug_on_two_diameter_cells_within_two_percent() {
    for offset in [0.0, 0.25, 0.5, 0.75] {
        let on = plug_drop(20.0, 2.0 * D, offset, true);
        let off = plug_drop(20.0, 2.0 * D, offset, false);
        println!(
            "20 d plug, 2 d cells, offset {offset} h: ε_core {:.4}; Δp/(Ergun × depth) − 1: {:+.2} % (smooth ε alone {:+.2} %); core gradient {:+.2} % / {:+.2} %",
            on.core_void,
            on.error * 100.0,
            off.error * 100.0,
            on.core_error * 100.0,
            off.core_error * 100.0
        );
        assert!(on.error.abs() < 0.02, "{}", on.error);
        assert!(off.error < -0.10, "{}", off.error);
        assert!((on.core_error - off.core_error).abs() < 0.01);
    }
}

/// Against the cell size and the depth: on 1 d cells a 20 d plug within 2 % as on 2 d cells;
/// 10 d plugs (five cells on 2 d cells) within 2.5 %. Without the packed-surface drag the
/// error is first order in h / depth (about −1.6 h / depth: both ends lose 0.8 h).
#[test]
fn plug_error_against_cell_size_and_depth() {
    for (depth_d, h_d, bound) in [(20.0, 1.0, 0.02), (10.0, 2.0, 0.025), (10.0, 1.0, 0.025)] {
        let on = plug_drop(depth_d, h_d * D, 0.3, true);
        let off = plug_drop(depth_d, h_d * D, 0.3, false);
        println!(
            "{depth_d} d plug, {h_d} d cells: {:+.2} % (smooth ε alone {:+.2} %)",
            on.error * 100.0,
            off.error * 100.0,
        );
        assert!(on.error.abs() < bound, "{depth_d} d, {h_d} d cells: {}", on.error);
        let first_order = -1.6 * h_d / depth_d;
        assert!(
            (off.error / first_order - 1.0).abs() < 0.15,
            "{} vs {first_order}",
            off.error
        );
    }
}

/// A particle with fewer than two contacts keeps the drag of the smooth void fraction bit
/// for bit: a cloud of moving particles with no contacts, and the same cloud without contact
/// counts, give the forces of the gas without the packed-surface drag.
#[test]
fn particles_not_in_a_packing_keep_their_drag_bit_for_bit() {
    let (x, v) = cloud();
    let r = vec![D / 2.0; x.len()];
    let forces = |packed_surfaces: bool, contacts: &[u32]| {
        let mut gas = periodic_gas(packed_surfaces);
        let view = ParticleView {
            positions: &x,
            velocities: &v,
            radii: &r,
            contacts,
            material: &[],
            coarse_grain: &[],
        };
        let mut f = vec![Vec3::zeros(); x.len()];
        gas.start(&view);
        for _ in 0..3 {
            gas.step(&view, 1e-4, &mut f).unwrap();
        }
        f
    };
    let reference = forces(false, &[]);
    assert!(reference.iter().any(|f| f.norm() > 0.0));
    assert_eq!(forces(true, &[]), reference);
    assert_eq!(forces(true, &vec![1; x.len()]), reference);
    assert_ne!(forces(true, &vec![3; x.len()]), reference);
}

/// The momentum the gas gives and the particles receive cancels with the packed-surface drag
/// (converted on each face with the face's ε): the plug and the moving cloud in a periodic box.
#[test]
fn momentum_exchange_sums_to_zero_with_packed_surfaces() {
    let (mut x, mut v) = cloud();
    let solid = plug(10.0 * D, 0.6e-3);
    v.extend(solid.iter().map(|p| Vec3::new(0.01, -0.02, 0.03) * (p.z / 3e-3)));
    x.extend(solid);
    let r = vec![D / 2.0; x.len()];
    let z = contacts(&x);
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &r,
        contacts: &z,
        material: &[],
        coarse_grain: &[],
    };
    let mut gas = periodic_gas(true);
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.start(&view);
    gas.step(&view, 1e-4, &mut forces).unwrap();
    let (on_gas, on_particles) = gas.drag_exchange(&view);
    println!("drag on the gas {on_gas:?} N, on the particles {on_particles:?} N");
    assert!(on_particles.norm() > 0.0);
    assert!((on_gas + on_particles).norm() <= 1e-12 * on_particles.norm());
}

/// Where the packing is uniform the packed-surface drag changes nothing: the lattice bed of
/// C1 (ε the same in every bed cell), every particle in contact with its six neighbours,
/// gives β U/ε² in its interior to the solver tolerance.
#[test]
fn uniform_packing_is_unchanged() {
    let mut x = Vec::new();
    for k in 16..48 {
        for j in 0..16 {
            for i in 0..16 {
                x.push(Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * D);
            }
        }
    }
    let z = contacts(&x);
    assert!(z.iter().filter(|&&c| c == 6).count() > x.len() / 2);
    let gradient = |packed_surfaces: bool| {
        let b = common::plug::drawn_column(0.01);
        let grid = Grid::new([8, 8, 32], 2.0 * D, [0.0; 3], b).unwrap();
        let (gas, _) = fixed_bed(grid, packed_surfaces, &x, &z);
        let g = &gas.config.grid;
        let p = |k: usize| gas.pressure[g.cell(3, 3, k)];
        (p(12) - p(20)) / (8.0 * 2.0 * D)
    };
    let (on, off) = (gradient(true), gradient(false));
    println!("lattice bed interior: −dp/dz {on:.6} Pa/m with, {off:.6} without");
    assert!((on / off - 1.0).abs() < 1e-6);
}

/// 300 particles of the seed scattered over the upper half of the periodic box
/// ([`periodic_gas`]) with velocities up to 0.05 m/s, none touching another (an additive
/// recurrence of irrational steps).
fn cloud() -> (Vec<Vec3>, Vec<Vec3>) {
    let mut x: Vec<Vec3> = Vec::new();
    let mut v = Vec::new();
    let mut k = 0;
    while x.len() < 300 {
        k += 1;
        let t = k as f64;
        let unit = Vec3::new(
            (t * 0.618_034).fract(),
            (t * 0.754_878).fract(),
            (t * 0.569_840).fract(),
        );
        let p = Vec3::new(unit.x * SIDE, unit.y * SIDE, 3.5e-3 + 2.5e-3 * unit.z);
        if x.iter().all(|q| (q - p).norm() > 1.2 * D) {
            x.push(p);
            v.push(Vec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.3).sin()) * 0.05);
        }
    }
    (x, v)
}

/// Air at rest in a periodic box 4 × 4 × 6 mm of 0.5 mm cells, no gravity.
fn periodic_gas(packed_surfaces: bool) -> GasSolver {
    let grid = Grid::new([8, 8, 12], 0.5e-3, [0.0; 3], [Boundary::Periodic; 6]).unwrap();
    GasSolver::new(GasConfig {
        gravity: Vec3::zeros(),
        packed_surfaces,
        ..GasConfig::air(grid)
    })
    .unwrap()
}

/// An interface inside a packing is not a surface: the 40 d plug stacked from two slabs of
/// the packing (a seam of looser and denser layers where they meet), on 1 d cells where the
/// seam is resolved, keeps the gradient of its core (across the seam) within 0.2 % of the
/// smooth void fraction's, while the ends are corrected.
#[test]
fn an_interface_inside_a_packing_keeps_its_drag() {
    let on = plug_drop(40.0, D, 0.3, true);
    let off = plug_drop(40.0, D, 0.3, false);
    println!(
        "40 d stacked plug, 1 d cells: core {:+.2} % / {:+.2} %, total {:+.2} % / {:+.2} %",
        on.core_error * 100.0,
        off.core_error * 100.0,
        on.error * 100.0,
        off.error * 100.0
    );
    assert!((on.core_error - off.core_error).abs() < 0.002);
    assert!(on.error.abs() < 0.02 && off.error < -0.02);
}
