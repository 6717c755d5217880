//! C — particles and gas together through `Simulation` (VERIFICATION.md): terminal settling
//! (C4), one-way and two-way, and a gas scene's refusals.

use demcfd_core::gas::{Boundary, GasConfig, Grid};
use demcfd_core::{ParticleInput, Simulation, SimulationConfig, TimeStep, Vec3};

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
