//! F and C — the gas on its own and against fixed beds (docs/verification.md): plane Poiseuille
//! (second order), the lid-driven cavity against Ghia et al., divergence after projection,
//! Ergun fixed beds (exact consistency and a jittered packing), drag stiffness at large gas
//! steps, and momentum exchange.

use demcfd_core::gas::coupling::beta_ergun;
use demcfd_core::gas::{Boundary, DragLaw, GasConfig, GasSolver, Grid, ParticleView, PressureSolver};
use demcfd_core::Vec3;

mod common;
use common::ghia_rms;
use common::plug::packed_column;

fn fluid(grid: Grid, density: f64, viscosity: f64, gravity: Vec3) -> GasConfig {
    GasConfig {
        density,
        viscosity,
        gravity,
        ..GasConfig::air(grid)
    }
}

fn no_particles() -> (Vec<Vec3>, Vec<Vec3>, Vec<f64>) {
    (Vec::new(), Vec::new(), Vec::new())
}

/// F1: flow between no-slip walls y = 0 and y = H driven by a body force G = ρ g_x:
/// u(y) = G y (H − y) / (2 μ). L2 error at 8, 16, 32 cells: second order.
#[test]
fn f1_plane_poiseuille_is_second_order() {
    let (h_channel, mu, rho, g) = (1.0, 0.1, 1.0, 1.0);
    let mut errors = Vec::new();
    for n in [8usize, 16, 32] {
        let b = [
            Boundary::Periodic,
            Boundary::Periodic,
            Boundary::wall(),
            Boundary::wall(),
            Boundary::Periodic,
            Boundary::Periodic,
        ];
        let grid = Grid::new([1, n, 1], h_channel / n as f64, [0.0; 3], b).unwrap();
        let mut gas = GasSolver::new(fluid(grid, rho, mu, Vec3::new(g, 0.0, 0.0))).unwrap();
        let (x, v, r) = no_particles();
        let view = ParticleView {
            positions: &x,
            velocities: &v,
            radii: &r,
            contacts: &[],
            material: &[],
            coarse_grain: &[],
        };
        let dt = gas.stable_time_step();
        let steps = (60.0 / dt) as usize;
        for _ in 0..steps {
            gas.step(&view, dt, &mut []).unwrap();
        }
        let h = h_channel / n as f64;
        let mut sum = 0.0;
        let mut norm = 0.0;
        for j in 0..n {
            let y = (j as f64 + 0.5) * h;
            let exact = rho * g * y * (h_channel - y) / (2.0 * mu);
            let got = gas.velocity[0][gas.config.grid.face(0, 0, j, 0)];
            sum += (got - exact).powi(2);
            norm += exact * exact;
        }
        errors.push((sum / norm).sqrt());
    }
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("Poiseuille relative L2 errors {errors:?}, orders {orders:?}");
    assert!(orders.iter().all(|&o| o > 1.8), "{orders:?}");
    assert!(errors[1] < 6e-3, "{errors:?}");
}

/// The lid-driven cavity at Re = 100 on an n × n grid, run to t = 25 L/U; returns the RMS
/// deviation of u on the vertical centreline from Ghia's values, as a fraction of U, and the
/// largest divergence after the last projection.
pub fn cavity(n: usize) -> (f64, f64) {
    let b = [
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::Wall {
            velocity: Vec3::new(1.0, 0.0, 0.0),
        },
        Boundary::Periodic,
        Boundary::Periodic,
    ];
    let grid = Grid::new([n, n, 1], 1.0 / n as f64, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(fluid(grid, 1.0, 0.01, Vec3::zeros())).unwrap();
    let (x, v, r) = no_particles();
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &r,
        contacts: &[],
        material: &[],
        coarse_grain: &[],
    };
    while gas.time < 25.0 {
        let dt = 0.9 * gas.stable_time_step();
        gas.step(&view, dt, &mut []).unwrap();
    }
    let g = &gas.config.grid;
    let h = 1.0 / n as f64;
    let mid = n / 2;
    let profile: Vec<f64> = (0..n).map(|j| gas.velocity[0][g.face(0, mid, j, 0)]).collect();
    (ghia_rms(&profile, h), gas.max_divergence())
}

/// F3 at CI size (32 × 32): within 2.5 % of the lid speed of Ghia; the 128-cell case
/// (< 1 %) is `cargo test --release --test f_gas -- --ignored`.
#[test]
fn f3_lid_driven_cavity_re100_coarse() {
    let (rms, div) = cavity(32);
    println!("cavity 32²: RMS deviation from Ghia {rms:.4} U, max |∇·u| {div:.2e} 1/s");
    assert!(rms < 0.025, "{rms}");
    assert!(div < 1e-6, "{div}");
}

#[test]
#[ignore = "51 min on one core (2026-12-13: RMS 0.23 % of U): the 128-cell cavity of docs/verification.md (< 1 %)"]
fn f3_lid_driven_cavity_re100_128() {
    let (rms, _) = cavity(128);
    println!("cavity 128²: RMS deviation from Ghia {rms:.4} U");
    assert!(rms < 0.01, "{rms}");
}

/// A column for fixed-bed tests: `cells` = (n, n, nz) of h = 0.5 mm, periodic sides, an inlet
/// at the bottom at superficial `u_in` (gas only there), an outlet at the top; no gravity.
fn column(n: usize, nz: usize, u_in: f64) -> GasSolver {
    let b = common::plug::drawn_column(u_in);
    let grid = Grid::new([n, n, nz], 0.5e-3, [0.0; 3], b).unwrap();
    GasSolver::new(fluid(grid, 1.0, 1.8e-5, Vec3::zeros())).unwrap()
}

/// Mean −dp/dz \[Pa/m\] and mean ε over the cell layers `k0..k1`.
fn bed_gradient(gas: &GasSolver, k0: usize, k1: usize) -> (f64, f64) {
    let g = &gas.config.grid;
    let layer = |k: usize| -> (f64, f64) {
        let cells: Vec<usize> = (0..g.cells[1])
            .flat_map(|j| (0..g.cells[0]).map(move |i| (i, j)))
            .map(|(i, j)| g.cell(i, j, k))
            .collect();
        let p = cells.iter().map(|&c| gas.pressure[c]).sum::<f64>() / cells.len() as f64;
        let e = cells.iter().map(|&c| gas.void_fraction[c]).sum::<f64>() / cells.len() as f64;
        (p, e)
    };
    let (p0, _) = layer(k0);
    let (p1, _) = layer(k1);
    let eps = (k0..=k1).map(|k| layer(k).1).sum::<f64>() / (k1 - k0 + 1) as f64;
    (-(p1 - p0) / ((k1 - k0) as f64 * g.spacing), eps)
}

fn run_fixed(gas: &mut GasSolver, x: &[Vec3], r: &[f64], dt: f64, steps: usize) -> Vec<Vec3> {
    let v = vec![Vec3::zeros(); x.len()];
    let view = ParticleView {
        positions: x,
        velocities: &v,
        radii: r,
        contacts: &[],
        material: &[],
        coarse_grain: &[],
    };
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.start(&view);
    for _ in 0..steps {
        gas.step(&view, dt, &mut forces).unwrap();
    }
    forces
}

/// Seed particles (diameter `d`) on a lattice of spacing d filling a 2n × 2n × 32 block of
/// that lattice from z = 16 d: the same volume in every cell of h = 2d.
fn lattice_bed(n: usize, d: f64) -> (Vec<Vec3>, Vec<f64>) {
    let mut x = Vec::new();
    for k in 16..48 {
        for j in 0..2 * n {
            for i in 0..2 * n {
                x.push(Vec3::new(
                    (i as f64 + 0.5) * d,
                    (j as f64 + 0.5) * d,
                    (k as f64 + 0.5) * d,
                ));
            }
        }
    }
    let r = vec![d / 2.0; x.len()];
    (x, r)
}

/// C1, exact consistency: seed particles on a lattice of spacing h/2 = d deposit the same
/// volume in every bed cell, so ε is uniform and −dp/dz must be β U/ε² (β of Ergun at the slip
/// U/ε) to the solver tolerance — anything else is a void-fraction or interpolation bug.
#[test]
fn c1_uniform_bed_gives_ergun_exactly() {
    let d = 250e-6;
    let (n, nz) = (4usize, 32usize);
    let (x, r) = lattice_bed(n, d);
    for (u_in, solver) in [
        (0.001, PressureSolver::MultigridCg),
        (0.01, PressureSolver::MultigridCg),
        (0.1, PressureSolver::MultigridCg),
        (0.01, PressureSolver::Cholesky),
    ] {
        let mut gas = column(n, nz, u_in);
        gas.config.pressure_solver = solver;
        run_fixed(&mut gas, &x, &r, 1e-4, 3);
        let (grad, eps) = bed_gradient(&gas, 12, 20);
        let exact = beta_ergun(eps, u_in / eps, d, 1.0, 1.8e-5) * u_in / (eps * eps);
        println!("U = {u_in} ({solver:?}): ε = {eps:.5}, −dp/dz = {grad:.3} Pa/m, β U/ε² = {exact:.3}");
        assert!((grad / exact - 1.0).abs() < 1e-6, "{grad} vs {exact}");
    }
}

/// An inlet prescribes the superficial velocity: with the uniform lattice bed resting on the
/// inlet (ε ≈ 0.48 in the first cell layer), every cell plane carries U A (to the projection's
/// tolerance) and −dp/dz in the bed is Ergun's at U, not at ε U.
#[test]
fn inlet_prescribes_superficial_velocity_at_a_bed() {
    let d = 250e-6;
    let (n, nz, u_in) = (4usize, 32usize, 0.01);
    let (x, r) = lattice_bed(n, d);
    let x: Vec<Vec3> = x.into_iter().map(|p| p - Vec3::new(0.0, 0.0, 16.0 * d)).collect();
    let mut gas = column(n, nz, u_in);
    run_fixed(&mut gas, &x, &r, 1e-4, 3);
    let area = (n as f64 * 0.5e-3).powi(2);
    for k in [0, 1, 8, 16, 24, nz] {
        let q: f64 = gas.face_flux(2, k).unwrap().iter().sum();
        assert!(
            (q / (u_in * area) - 1.0).abs() < 1e-9,
            "plane {k}: {q} against {}",
            u_in * area
        );
    }
    let (grad, eps) = bed_gradient(&gas, 2, 12);
    let exact = beta_ergun(eps, u_in / eps, d, 1.0, 1.8e-5) * u_in / (eps * eps);
    println!(
        "bed on the inlet: ε = {eps:.5} (first layer {:.5}), −dp/dz = {grad:.3} Pa/m, Ergun {exact:.3}",
        gas.void_fraction[0]
    );
    assert!(eps < 0.6 && gas.void_fraction[0] < 0.6);
    assert!((grad / exact - 1.0).abs() < 1e-6, "{grad} vs {exact}");
}

/// C1 on a random packing (the settled bed above, lifted 4 mm above the inlet, its sides
/// made periodic): −dp/dz in the core of the bed within 2 % of Ergun at the mean ε the code
/// computes there, U = 1, 10, 100 mm/s.
#[test]
fn c1_random_packing_within_two_percent_of_ergun() {
    let d = 250e-6;
    let x: Vec<Vec3> = packed_column()
        .into_iter()
        .map(|p| p + Vec3::new(0.0, 0.0, 4e-3))
        .collect();
    let r = vec![d / 2.0; x.len()];
    for u_in in [0.001, 0.01, 0.1] {
        let mut gas = column(8, 28, u_in);
        run_fixed(&mut gas, &x, &r, 1e-4, 3);
        // Cells 11..18: z = 5.5 … 9.5 mm, clear of the floor layer and the free surface.
        let (grad, eps) = bed_gradient(&gas, 11, 18);
        let ergun = 150.0 * (1.0 - eps).powi(2) * 1.8e-5 * u_in / (eps.powi(3) * d * d)
            + 1.75 * (1.0 - eps) * u_in * u_in / (eps.powi(3) * d);
        println!(
            "U = {u_in}: ε = {eps:.4}, −dp/dz = {grad:.1} Pa/m, Ergun {ergun:.1} ({:+.2} %)",
            (grad / ergun - 1.0) * 100.0
        );
        assert!((grad / ergun - 1.0).abs() < 0.02, "{grad} vs {ergun}");
    }
}

/// C5: the dense bed runs stable at gas steps of 1e-4 and 1e-3 s (its relaxation time is
/// ~1e-5 s) and gives the same pressure drop: the drag is implicit.
#[test]
fn c5_large_gas_steps_are_stable_and_agree() {
    let d = 250e-6;
    let (n, nz) = (4usize, 32usize);
    let (x, r) = lattice_bed(n, d);
    let mut drops = Vec::new();
    for dt in [1e-5, 1e-4, 1e-3] {
        let mut gas = column(n, nz, 0.01);
        run_fixed(&mut gas, &x, &r, dt, 20);
        let (grad, _) = bed_gradient(&gas, 12, 20);
        println!(
            "gas step {dt:e} s: −dp/dz = {grad:.4} Pa/m, {} CG iterations",
            gas.last_solve.iterations
        );
        drops.push(grad);
    }
    for g in &drops {
        assert!((g / drops[0] - 1.0).abs() < 1e-6, "{drops:?}");
    }
}

/// The drag the particles receive and the drag the gas receives cancel exactly (periodic box,
/// moving particles): the same weights gather and spread.
#[test]
fn momentum_exchange_sums_to_zero() {
    let b = [Boundary::Periodic; 6];
    let grid = Grid::new([6, 6, 6], 0.5e-3, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig {
        gravity: Vec3::zeros(),
        drag: DragLaw::Blended,
        ..GasConfig::air(grid)
    })
    .unwrap();
    let mut x = Vec::new();
    let mut v = Vec::new();
    for k in 0..200 {
        let t = k as f64;
        x.push(Vec3::new((t * 0.37).fract(), (t * 0.61).fract(), (t * 0.83).fract()) * 3e-3);
        v.push(Vec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.3).sin()) * 0.05);
    }
    let r = vec![125e-6; x.len()];
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &r,
        contacts: &[],
        material: &[],
        coarse_grain: &[],
    };
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.step(&view, 1e-4, &mut forces).unwrap();
    let (on_gas, on_particles) = gas.drag_exchange(&view);
    println!("drag on the gas {on_gas:?} N, on the particles {on_particles:?} N");
    assert!(on_particles.norm() > 0.0);
    assert!((on_gas + on_particles).norm() <= 1e-12 * on_particles.norm());
}
