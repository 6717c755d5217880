//! C — particles and gas together through `Simulation` (docs/verification.md): terminal settling
//! (C4), one-way and two-way, and a gas scene's refusals.

use demcfd_core::gas::{Boundary, GasConfig, Grid};
use demcfd_core::{Domain, ParticleInput, Simulation, SimulationConfig, TimeStep, Vec3};

mod common;

const D: f64 = 250e-6;

/// A still air column with cells of `cell` \[m\], `n` × `n` × `nz`, walls on the sides and the
/// bottom and ambient pressure on top; one seed particle released at rest near the top.
fn settling(cell: f64, n: usize, nz: usize, two_way: bool) -> Simulation {
    let b = [
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::PressureOutlet { pressure: 0.0 },
    ];
    let grid = Grid::new([n, n, nz], cell, [0.0; 3], b).unwrap();
    let top = nz as f64 * cell;
    let input = ParticleInput {
        positions: vec![[
            0.5 * n as f64 * cell + 0.1 * cell,
            0.5 * n as f64 * cell,
            top - 5.0 * cell.max(2.0 * D),
        ]],
        radii: vec![D / 2.0],
        ..Default::default()
    };
    let config = SimulationConfig {
        gas: Some(GasConfig {
            two_way,
            ..GasConfig::air(grid)
        }),
        time_step: TimeStep::Fixed(2e-5),
        max_gas_step: if two_way { 1e-3 } else { 1e-2 },
        threads: Some(1),
        ..Default::default()
    };
    Simulation::new(&input, config).unwrap()
}

/// C4 one-way: with cells of 20 d the seed particle settles at the Schiller–Naumann terminal
/// speed 1.3395 m/s (Re 18.6) within 1 %; Wen–Yu at ε → 1 is that drag, buoyancy from −V∇p.
#[test]
fn c4_terminal_settling_one_way() {
    let mut sim = settling(20.0 * D, 2, 320, false);
    sim.step_n((1.0 / sim.time_step()) as u64).unwrap();
    let v = -sim.particles().velocity[0].z;
    println!(
        "one-way, Δx = 20 d: v = {v:.5} m/s after 1 s ({:+.3} % from 1.3395), {} DEM steps per gas step",
        (v / 1.3395 - 1.0) * 100.0,
        sim.gas_interval()
    );
    assert!((v / 1.3395 - 1.0).abs() < 0.01);
}

/// C4 two-way at Δx = 2 d: the particle's own wake speeds the air in its cell, so it falls
/// faster than the one-way particle. Reported at 0.1 s (both still accelerating), not hidden.
#[test]
fn c4_two_way_at_two_diameters_reports_its_deviation() {
    let t = 0.1;
    let mut one = settling(2.0 * D, 8, 240, false);
    let mut two = settling(2.0 * D, 8, 240, true);
    for sim in [&mut one, &mut two] {
        sim.step_n((t / sim.time_step()) as u64).unwrap();
    }
    let (v1, v2) = (-one.particles().velocity[0].z, -two.particles().velocity[0].z);
    let gas_speed = two
        .gas()
        .unwrap()
        .cell_velocities()
        .iter()
        .map(|u| u.norm())
        .fold(0.0, f64::max);
    println!(
        "Δx = 2 d at t = {t} s: one-way {v1:.4} m/s, two-way {v2:.4} m/s ({:+.1} %), air dragged to {gas_speed:.3} m/s",
        (v2 / v1 - 1.0) * 100.0
    );
    assert!(v2 > v1, "the wake must speed the particle up");
    assert!(v2 / v1 - 1.0 < 0.5);
}

/// Cells smaller than the particle radius are refused (the cloud-in-cell void fraction needs
/// cells at least a radius wide), naming the field.
#[test]
fn cells_smaller_than_the_radius_are_refused() {
    let grid = Grid::new([4, 4, 4], 0.1 * D, [0.0; 3], [Boundary::wall(); 6]).unwrap();
    let input = ParticleInput {
        positions: vec![[0.2 * D; 3]],
        radii: vec![D / 2.0],
        ..Default::default()
    };
    let config = SimulationConfig {
        gas: Some(GasConfig::air(grid)),
        time_step: TimeStep::Fixed(1e-6),
        ..Default::default()
    };
    let e = Simulation::new(&input, config).unwrap_err().to_string();
    assert!(e.contains("gas.cell_size"), "{e}");
    let bad = GasConfig {
        viscosity: -1.0,
        ..GasConfig::air(Grid::new([4, 4, 4], D, [0.0; 3], [Boundary::wall(); 6]).unwrap())
    };
    let config = SimulationConfig {
        gas: Some(bad),
        time_step: TimeStep::Fixed(1e-6),
        ..Default::default()
    };
    let e = Simulation::new(&input, config).unwrap_err().to_string();
    assert!(e.contains("gas.viscosity"), "{e}");
    let _ = Vec3::zeros();
}

/// C2: above minimum fluidisation the bed's pressure drop equals its net weight per area,
/// N V_s (ρ_s − ρ_f) g / A — the model-A consistency check (missing −V∇p on the particles
/// would make it ~1/ε too high). 2,000 seed particles in a 2 × 2 mm column (walls for both
/// phases), air at a superficial 0.062 m/s = 2 U_mf (U_mf = 0.031 m/s) through the floor; Δp
/// averaged over 0.1 s after 0.1 s (the bed bubbles: 25 ms means scatter by ±2.3 %).
/// 2026-12-13: +1.66 % (the walls hold 4.6 % of the weight down), the bed top at 7.6 mm. At 5 U_mf this narrow column slugs and is still
/// expanding at 0.2 s (top 12.4 → 16.3 mm; 25 ms means scatter by ±13 %).
#[test]
fn c2_fluidised_bed_carries_its_weight() {
    let (n, nz, h) = (4usize, 48usize, 0.5e-3);
    let side = n as f64 * h;
    let u_in = 0.062;
    let b = [
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::wall(),
        Boundary::VelocityInlet {
            velocity: Vec3::new(0.0, 0.0, u_in),
        },
        Boundary::PressureOutlet { pressure: 0.0 },
    ];
    let grid = Grid::new([n, n, nz], h, [0.0; 3], b).unwrap();
    let count = 2000;
    let mut positions = Vec::new();
    let per_row = 6;
    let spacing = side / per_row as f64;
    let mut k = 0;
    while positions.len() < count {
        for j in 0..per_row {
            for i in 0..per_row {
                if positions.len() < count {
                    let jitter = 0.05 * D * ((positions.len() * 7919 % 13) as f64 / 13.0 - 0.5);
                    positions.push([
                        (i as f64 + 0.5) * spacing + jitter,
                        (j as f64 + 0.5) * spacing - jitter,
                        (k as f64 + 0.5) * spacing + 0.2e-3,
                    ]);
                }
            }
        }
        k += 1;
    }
    let input = ParticleInput {
        radii: vec![D / 2.0; positions.len()],
        positions,
        ..Default::default()
    };
    let config = SimulationConfig {
        walls: demcfd_core::walls::open_box(side, side, 0),
        gas: Some(GasConfig::air(grid)),
        threads: Some(2),
        ..Default::default()
    };
    let mut sim = Simulation::new(&input, config).unwrap();
    let g = 9.81;
    let vol = std::f64::consts::PI / 6.0 * D * D * D;
    let weight = count as f64 * vol * (1500.0 - 1.0) * g / (side * side);
    let drop = |sim: &Simulation| {
        let gas = sim.gas().unwrap();
        let grid = &gas.config.grid;
        let layer = |k: usize| {
            (0..n * n)
                .map(|c| gas.pressure[grid.cell(c % n, c / n, k)])
                .sum::<f64>()
                / (n * n) as f64
        };
        // Bottom cell to the top cell, less the gas's own hydrostatic head between them.
        layer(0) - layer(nz - 1) - 1.0 * g * (nz - 1) as f64 * h
    };
    sim.step_n((0.1 / sim.time_step()) as u64).unwrap();
    let mut sum = 0.0;
    let mut walls = 0.0;
    let samples = 100;
    for _ in 0..samples {
        sim.step_n((0.001 / sim.time_step()) as u64).unwrap();
        sum += drop(&sim);
        walls += -sim.wall_loads().iter().map(|l| l.force.z).sum::<f64>() / (side * side);
    }
    let walls = walls / samples as f64;
    let mean = sum / samples as f64;
    let top = sim.particles().position.iter().map(|x| x.z).fold(0.0, f64::max);
    println!(
        "fluidised at U = {u_in} m/s: Δp = {mean:.3} Pa, net weight/area {weight:.3} Pa ({:+.2} %), walls carry {walls:.3} Pa, bed top {:.2} mm",
        (mean / weight - 1.0) * 100.0,
        top * 1e3
    );
    assert!((mean / weight - 1.0).abs() < 0.02);
}

/// With gas, 1 and 2 threads give the same bits (particles and gas fields).
#[test]
fn gas_coupled_run_is_thread_count_independent() {
    let run = |threads: usize| {
        let (n, nz, h) = (4usize, 16usize, 0.5e-3);
        let side = n as f64 * h;
        let b = [
            Boundary::wall(),
            Boundary::wall(),
            Boundary::wall(),
            Boundary::wall(),
            Boundary::VelocityInlet {
                velocity: Vec3::new(0.0, 0.0, 0.05),
            },
            Boundary::PressureOutlet { pressure: 0.0 },
        ];
        let grid = Grid::new([n, n, nz], h, [0.0; 3], b).unwrap();
        let mut positions = Vec::new();
        for k in 0..6 {
            for j in 0..6 {
                for i in 0..6 {
                    positions.push([
                        (i as f64 + 0.5) * side / 6.0,
                        (j as f64 + 0.5) * side / 6.0,
                        (k as f64 + 0.5) * side / 6.0 + 0.1e-3 * ((i + 2 * j) % 3) as f64,
                    ]);
                }
            }
        }
        let input = ParticleInput {
            radii: vec![D / 2.0; positions.len()],
            positions,
            ..Default::default()
        };
        let config = SimulationConfig {
            walls: demcfd_core::walls::open_box(side, side, 0),
            gas: Some(GasConfig::air(grid)),
            threads: Some(threads),
            ..Default::default()
        };
        let mut sim = Simulation::new(&input, config).unwrap();
        sim.step_n(3000).unwrap();
        let p = sim.particles();
        (p.by_id(&p.position), sim.gas().unwrap().pressure.clone())
    };
    let (x1, p1) = run(1);
    let (x2, p2) = run(2);
    assert_eq!(x1, x2);
    assert_eq!(p1, p2);
}

/// The packed-surface drag in a run: a bed of touching seed particles on a lattice (its ends in
/// mid-cell, gravity off, air drawn up through it) steps with the same bits on 1 and 2 threads,
/// and its pressure drop is the one with the correction, not the smooth void fraction's.
#[test]
fn packed_surface_drag_runs_thread_count_independent() {
    let run = |threads: usize, packed_surfaces: bool| {
        let (n, nz, h) = (4usize, 24usize, 0.5e-3);
        let b = common::plug::drawn_column(0.083);
        let grid = Grid::new([n, n, nz], h, [0.0; 3], b).unwrap();
        let mut positions = Vec::new();
        for k in 0..20 {
            for j in 0..8 {
                for i in 0..8 {
                    positions.push([(i as f64 + 0.5) * D, (j as f64 + 0.5) * D, (k as f64 + 8.8) * D]);
                }
            }
        }
        let input = ParticleInput {
            radii: vec![D / 2.0; positions.len()],
            positions,
            ..Default::default()
        };
        let config = SimulationConfig {
            gas: Some(GasConfig {
                gravity: Vec3::zeros(),
                packed_surfaces,
                ..GasConfig::air(grid)
            }),
            gravity: [0.0; 3],
            periodic: [true, true, false],
            domain: Some(Domain::new([0.0; 3], [n as f64 * h, n as f64 * h, nz as f64 * h]).unwrap()),
            threads: Some(threads),
            ..Default::default()
        };
        let mut sim = Simulation::new(&input, config).unwrap();
        sim.step_n(300).unwrap();
        let p = sim.particles();
        let gas = sim.gas().unwrap();
        let g = &gas.config.grid;
        let drop = gas.pressure[g.cell(1, 1, 1)] - gas.pressure[g.cell(1, 1, nz - 2)];
        (p.by_id(&p.position), gas.pressure.clone(), drop)
    };
    let (x1, p1, drop) = run(1, true);
    let (x2, p2, _) = run(2, true);
    assert_eq!(x1, x2);
    assert_eq!(p1, p2);
    let (_, _, smooth) = run(2, false);
    println!("lattice plug in a run: Δp {drop:.3} Pa with packed surfaces, {smooth:.3} Pa without");
    assert!(drop > 1.08 * smooth, "{drop} vs {smooth}");
}
