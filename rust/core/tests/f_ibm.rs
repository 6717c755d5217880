//! F with immersed walls (docs/verification.md F1–F4, issue 5): the walls are SDF objects inside
//! the box, seen by the gas through their solid fractions. Plane Poiseuille at wall offsets
//! 0, ¼ and ½ of a cell (order and L2 error), Couette and Stokes' first problem with a moving
//! wall, the lid-driven cavity, and the empty die whose punch descends (flux through the die
//! mouth = punch area × speed at every gas step, no leak through a thin wall, no pressure
//! spike as cells are uncovered).
//!
//! (Size: one file for the verification cases with immersed walls, each case a self-contained
//! test with its set-up; split by case they would repeat the set-up helpers.)

use demcfd_core::gas::{Boundary, Forcing, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::walls::motion::Motion;
use demcfd_core::walls::sdf::Shape;
use demcfd_core::walls::Wall;
use demcfd_core::Vec3;

mod common;
use common::ghia_rms;

fn fluid(grid: Grid, density: f64, viscosity: f64, gravity: Vec3) -> GasConfig {
    GasConfig {
        density,
        viscosity,
        gravity,
        ..GasConfig::air(grid)
    }
}

const NO_PARTICLES: ParticleView<'static> = ParticleView {
    positions: &[],
    velocities: &[],
    radii: &[],
    contacts: &[],
    material: &[],
    coarse_grain: &[],
};

/// Periodic along x and z, free slip on the box's y faces: a column across which immersed
/// walls bound a channel or a plate.
const FREE_SLIP_Y: [Boundary; 6] = [
    Boundary::Periodic,
    Boundary::Periodic,
    Boundary::FreeSlip,
    Boundary::FreeSlip,
    Boundary::Periodic,
    Boundary::Periodic,
];

/// A plane wall filling y < `y` (normal +y) or y > `y` (normal −y).
fn plane_y(y: f64, below: bool) -> Wall {
    let n = if below { 1.0 } else { -1.0 };
    Wall::plane([0.0, y, 0.0], [0.0, n, 0.0], 0).unwrap()
}

/// A channel of `n` cells across H = 1 between IBM walls, the lower one `offset` cells above a
/// face plane; `top_velocity` moves the upper wall along x; `g` drives the flow along x.
/// Returns the solver after `time` and the lower wall's y.
fn channel(n: usize, offset: f64, top_velocity: f64, g: f64, nu: f64, time: f64, forcing: Forcing) -> (GasSolver, f64) {
    let h = 1.0 / n as f64;
    let pad = 2;
    let b = FREE_SLIP_Y;
    let grid = Grid::new([1, n + 2 * pad + 1, 1], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig {
        wall_forcing: forcing,
        ..fluid(grid, 1.0, nu, Vec3::new(g, 0.0, 0.0))
    })
    .unwrap();
    let y0 = (pad as f64 + offset) * h;
    let top = plane_y(y0 + 1.0, false).moving(Motion::Linear {
        velocity: Vec3::new(top_velocity, 0.0, 0.0),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![plane_y(y0, true), top]);
    let dt = 0.9 * gas.stable_time_step();
    let steps = (time / dt).ceil() as usize;
    for _ in 0..steps {
        gas.step(&NO_PARTICLES, dt, &mut []).unwrap();
    }
    (gas, y0)
}

/// Relative L2 error of u_x at the faces whose centres lie between the walls against
/// `exact(y − y0)`.
fn channel_error(gas: &GasSolver, y0: f64, exact: impl Fn(f64) -> f64) -> f64 {
    let g = &gas.config.grid;
    let (mut sum, mut norm) = (0.0, 0.0);
    for j in 0..g.cells[1] {
        let y = (j as f64 + 0.5) * g.spacing - y0;
        if y <= 0.0 || y >= 1.0 {
            continue;
        }
        let e = exact(y);
        sum += (gas.velocity[0][g.face(0, 0, j, 0)] - e).powi(2);
        norm += e * e;
    }
    (sum / norm).sqrt()
}

/// F1 with IBM walls: u = G y (H − y)/(2μ); L2 error below 2 % at 20 cells across for every
/// offset with the interpolated forcing (second order; measured 1.03 %, 1.16 %, 0 % at
/// offsets 0, ¼, ½), and the seed's volume-fraction forcing reported beside it (first order:
/// the wall sits up to half a cell off).
#[test]
fn f1_poiseuille_between_immersed_walls() {
    let (nu, g) = (0.1, 1.0);
    let exact = |y: f64| g * y * (1.0 - y) / (2.0 * nu);
    let mut table = Vec::new();
    for offset in [0.0, 0.25, 0.5] {
        let errors: Vec<f64> = [10usize, 20, 40]
            .iter()
            .map(|&n| {
                let (gas, y0) = channel(n, offset, 0.0, g, nu, 20.0, Forcing::Interpolated);
                channel_error(&gas, y0, exact)
            })
            .collect();
        let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        table.push((offset, errors, orders));
    }
    println!("IBM Poiseuille (offset, L2 errors at 10/20/40 cells, orders): {table:?}");
    let seed: Vec<(f64, Vec<f64>)> = [0.0, 0.25, 0.5]
        .iter()
        .map(|&offset| {
            let errors = [10usize, 20, 40]
                .iter()
                .map(|&n| {
                    let (gas, y0) = channel(n, offset, 0.0, g, nu, 20.0, Forcing::VolumeFraction);
                    channel_error(&gas, y0, exact)
                })
                .collect();
            (offset, errors)
        })
        .collect();
    println!("volume-fraction forcing (offset, L2 errors at 10/20/40 cells): {seed:?}");
    for (offset, errors) in &seed {
        let order = (errors[0] / errors[2]).log2() / 2.0;
        assert!(
            order > 0.9 && errors[1] < 0.15,
            "volume fraction, offset {offset}: {errors:?}"
        );
    }
    for (offset, errors, _) in &table {
        assert!(errors[1] < 0.02, "offset {offset}: {errors:?}");
        // Mean order over the two halvings (at offset ½ the 20-cell walls pass through face
        // centres exactly, which makes that grid exact and the single-step orders meaningless).
        let order = (errors[0] / errors[2]).log2() / 2.0;
        assert!(order > 1.8, "offset {offset}: mean order {order}, {errors:?}");
    }
}

/// F2: Couette flow between a fixed and a moving IBM wall (linear profile), and Stokes' first
/// problem, u/U = erfc(y/(2√(νt))), over a plate set moving at t = 0.
#[test]
fn f2_couette_and_stokes_first_problem_with_a_moving_wall() {
    let n = 20;
    let (u, nu) = (1.0, 0.1);
    let (gas, y0) = channel(n, 0.3, u, 0.0, nu, 20.0, Forcing::Interpolated);
    let couette = channel_error(&gas, y0, |y| u * y);
    println!("Couette: relative L2 error {couette:.2e}");
    // The linear profile is exact for the interpolated forcing.
    assert!(couette < 1e-6, "{couette}");

    // Stokes: the plate y < y0 moves at U; the fluid above is deep (free slip far away).
    let h = 0.02;
    let cells = 80;
    let b = FREE_SLIP_Y;
    let grid = Grid::new([1, cells, 1], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(fluid(grid, 1.0, nu, Vec3::zeros())).unwrap();
    let y0 = 3.4 * h;
    gas.set_walls(vec![plane_y(y0, true).moving(Motion::Linear {
        velocity: Vec3::new(u, 0.0, 0.0),
        start: 0.0,
        stop: f64::INFINITY,
    })]);
    let t_end = 0.1;
    let dt = 0.5 * gas.stable_time_step();
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        gas.step(&NO_PARTICLES, t_end / steps as f64, &mut []).unwrap();
    }
    let delta = 2.0 * (nu * t_end).sqrt();
    let g = &gas.config.grid;
    let mut worst: f64 = 0.0;
    for j in 0..cells {
        let y = (j as f64 + 0.5) * h - y0;
        if y <= 0.0 || y > 2.5 * delta {
            continue;
        }
        let exact = u * erfc(y / delta);
        worst = worst.max((gas.velocity[0][g.face(0, 0, j, 0)] - exact).abs());
    }
    println!(
        "Stokes' first problem at t = {t_end} s (δ = {:.1} cells): max |u − U erfc| = {worst:.4} U",
        delta / h
    );
    assert!(worst < 5e-3, "{worst}");
}

/// erfc by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
fn erfc(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let e = poly * (-x * x).exp();
    if x >= 0.0 {
        e
    } else {
        2.0 - e
    }
}

/// The lid-driven cavity at Re = 100 with its four walls immersed (two cells of wall and
/// box around them), the lid a half-space sliding along x; returns the RMS deviation of u on
/// the vertical centreline from Ghia, as a fraction of U, and the largest divergence.
pub fn immersed_cavity(n: usize) -> (f64, f64) {
    let h = 1.0 / n as f64;
    let pad = 2;
    let b = [
        Boundary::FreeSlip,
        Boundary::FreeSlip,
        Boundary::FreeSlip,
        Boundary::FreeSlip,
        Boundary::Periodic,
        Boundary::Periodic,
    ];
    let grid = Grid::new([n + 2 * pad, n + 2 * pad, 1], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(fluid(grid, 1.0, 0.01, Vec3::zeros())).unwrap();
    let lo = pad as f64 * h;
    let hi = lo + 1.0;
    let lid = plane_y(hi, false).moving(Motion::Linear {
        velocity: Vec3::new(1.0, 0.0, 0.0),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![
        Wall::plane([lo, 0.0, 0.0], [1.0, 0.0, 0.0], 0).unwrap(),
        Wall::plane([hi, 0.0, 0.0], [-1.0, 0.0, 0.0], 0).unwrap(),
        plane_y(lo, true),
        lid,
    ]);
    while gas.time < 25.0 {
        let dt = 0.9 * gas.stable_time_step();
        gas.step(&NO_PARTICLES, dt, &mut []).unwrap();
    }
    let g = &gas.config.grid;
    let mid = pad + n / 2;
    let profile: Vec<f64> = (0..n).map(|j| gas.velocity[0][g.face(0, mid, pad + j, 0)]).collect();
    (ghia_rms(&profile, h), gas.max_divergence())
}

/// F3 with IBM walls at CI size (32 cells across): within 1 % of the lid speed of Ghia
/// (measured 0.55 %); the 128-cell case (< 1 %) is the ignored test below.
#[test]
fn f3_cavity_with_immersed_walls_coarse() {
    let (rms, div) = immersed_cavity(32);
    println!("IBM cavity 32²: RMS deviation from Ghia {rms:.4} U, max |∇·u| {div:.2e} 1/s");
    assert!(rms < 0.01, "{rms}");
    assert!(div < 1e-6, "{div}");
}

#[test]
#[ignore = "72 min on one core: the 128-cell IBM cavity of docs/verification.md (< 1 %); 2026-12-13: 0.24 % of U"]
fn f3_cavity_with_immersed_walls_128() {
    let (rms, _) = immersed_cavity(128);
    println!("IBM cavity 128²: RMS deviation from Ghia {rms:.4} U");
    assert!(rms < 0.01, "{rms}");
}

/// The die of issue 5 / F4 at cells of h: a plate of thickness 20 mm with a 10 × 10 mm hole
/// (walls `wall` thick, open gas around them when `wall` is finite), the punch filling the
/// hole and descending at `speed` from `top` (m, its upper face), an outlet at the top of the
/// box; empty, or with a plug of powder `plug` (m) high riding on the punch face (particles
/// of r = 125 µm on a simple cubic lattice, solid fraction π/6, across the die, moved with
/// the punch before every gas step). Returns the flux through the die mouth and the punch
/// flux at every gas step (m³/s), and the pressure in the die just above the punch at every
/// step (Pa).
#[allow(clippy::too_many_arguments)]
fn die(
    h: f64,
    offset: f64,
    wall: Option<f64>,
    top: f64,
    speed: f64,
    time: f64,
    dt: f64,
    forcing: Forcing,
    plug: f64,
) -> DieRun {
    let side = 10e-3;
    let depth = 20e-3;
    let n_xy = (24e-3 / h).round() as usize;
    let n_z = (40e-3 / h).round() as usize;
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let grid = Grid::new([n_xy, n_xy, n_z], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig {
        wall_forcing: forcing,
        ..fluid(grid, 1.0, 1.8e-5, Vec3::zeros())
    })
    .unwrap();
    // The die's axis at the box centre shifted by `offset` cells; its mouth on a face plane.
    let c = Vec3::new(12e-3 + offset * h, 12e-3 + offset * h, 0.0);
    // The hole runs through the plate and beyond it both ways.
    let hole = Shape::Box {
        half_extents: Vec3::new(side / 2.0, side / 2.0, 2.0 * depth),
    }
    .transformed(Default::default(), c);
    let outer = match wall {
        None => Shape::Box {
            half_extents: Vec3::new(1.0, 1.0, depth / 2.0),
        }
        .transformed(Default::default(), Vec3::new(0.0, 0.0, depth / 2.0)),
        Some(t) => Shape::Box {
            half_extents: Vec3::new(side / 2.0 + t, side / 2.0 + t, depth / 2.0),
        }
        .transformed(Default::default(), c + Vec3::new(0.0, 0.0, depth / 2.0)),
    };
    let die = Wall::new(outer.difference(hole), 0);
    let punch = Wall::new(
        Shape::Box {
            half_extents: Vec3::new(side / 2.0, side / 2.0, 10e-3),
        }
        .transformed(Default::default(), c + Vec3::new(0.0, 0.0, top - 10e-3)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(0.0, 0.0, -speed),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![die, punch]);
    let r = 125e-6;
    let across = (side / (2.0 * r)).round() as usize;
    let layers = (plug / (2.0 * r)).round() as usize;
    let mut x: Vec<Vec3> = (0..layers * across * across)
        .map(|m| {
            let (i, j, k) = (m % across, (m / across) % across, m / (across * across));
            let at = |n: usize| (2 * n + 1) as f64 * r - side / 2.0;
            c + Vec3::new(at(i), at(j), top + (2 * k + 1) as f64 * r)
        })
        .collect();
    let v = vec![Vec3::new(0.0, 0.0, -speed); x.len()];
    let radii = vec![r; x.len()];
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.start(&ParticleView {
        positions: &x,
        velocities: &v,
        radii: &radii,
        contacts: &[],
        material: &[],
        coarse_grain: &[],
    });
    let g = gas.config.grid.clone();
    let mouth = (depth / h).round() as usize;
    let mut run = DieRun::default();
    let steps = (time / dt).round() as usize;
    for _ in 0..steps {
        for p in &mut x {
            p.z -= speed * dt;
        }
        let view = ParticleView {
            positions: &x,
            velocities: &v,
            radii: &radii,
            contacts: &[],
            material: &[],
            coarse_grain: &[],
        };
        gas.step(&view, dt, &mut forces).unwrap();
        let mut flux = 0.0;
        for j in 0..n_xy {
            for i in 0..n_xy {
                flux += gas.velocity[2][g.face(2, i, j, mouth)] * h * h;
            }
        }
        run.mouth_flux.push(flux);
        // Pressure in the die's mouth cell on its axis (a fixed point the punch never
        // reaches).
        let k = mouth - 1;
        let (i, j) = ((c.x / h) as usize, (c.y / h) as usize);
        run.pressure.push(gas.pressure[g.cell(i, j, k)]);
        run.excluded.push(gas.immersed.as_ref().unwrap().excluded_count());
        run.iterations.push(gas.last_solve.iterations);
    }
    run.punch_flux = -side * side * speed;
    run.max_divergence = gas.max_divergence();
    run
}

#[derive(Debug, Default)]
struct DieRun {
    mouth_flux: Vec<f64>,
    punch_flux: f64,
    pressure: Vec<f64>,
    excluded: Vec<usize>,
    iterations: Vec<usize>,
    max_divergence: f64,
}

/// F4: the punch descends at 0.083 m/s through 6 mm (12 cell layers uncovered, its face
/// passing every fraction of a cell); the flux through the die mouth equals punch area ×
/// speed within 0.5 % at every gas step, grid-aligned and with the die shifted off the grid.
#[test]
fn f4_empty_die_mouth_flux_equals_punch_displacement() {
    let h = 1e-3;
    for offset in [0.0, 0.3] {
        let run = die(h, offset, None, 17.3e-3, 0.083, 0.072, 1e-3, Forcing::Interpolated, 0.0);
        let worst = run
            .mouth_flux
            .iter()
            .map(|q| (q / run.punch_flux - 1.0).abs())
            .fold(0.0, f64::max);
        let uncovered = run.excluded.first().unwrap() - run.excluded.last().unwrap();
        println!(
            "empty die, offset {offset}: punch flux {:.4e} m³/s, worst mouth-flux deviation {worst:.2e} over {} gas steps, {uncovered} cells uncovered, max |∇·u| {:.1e} 1/s, pressure iterations {:?}",
            run.punch_flux,
            run.mouth_flux.len(),
            run.max_divergence,
            run.iterations.iter().max()
        );
        assert!(worst < 5e-3, "offset {offset}: {worst}");
        assert!(uncovered > 0);
    }
}

/// The die of a wall two cells thick standing in open gas: the air the punch draws comes
/// through the mouth, not through the wall (leak < 0.5 % of the punch flux), with either
/// forcing; and the pressure in the die's mouth shows no spike as the punch uncovers cell
/// layers: after the first cell of travel it stays within ρ_f U² of its mean (the start-up
/// transient of the impulsively started punch is ~100 times larger).
#[test]
fn f4_thin_die_wall_does_not_leak_and_uncovering_is_smooth() {
    let (h, speed) = (1e-3, 0.083);
    for forcing in [Forcing::Interpolated, Forcing::VolumeFraction] {
        let run = die(h, 0.3, Some(2.0 * h), 17.3e-3, speed, 0.072, 1e-3, forcing, 0.0);
        let leak = run
            .mouth_flux
            .iter()
            .map(|q| (q / run.punch_flux - 1.0).abs())
            .fold(0.0, f64::max);
        let settled = &run.pressure[12..];
        let mean = settled.iter().sum::<f64>() / settled.len() as f64;
        let swing = settled.iter().map(|p| (p - mean).abs()).fold(0.0, f64::max);
        let start_up = run.pressure[0].abs();
        println!(
            "thin die wall, {forcing:?}: leak {leak:.2e} of the punch flux; mouth pressure {mean:.2e} Pa, largest deviation while uncovering {swing:.2e} Pa (ρU² = {:.2e} Pa, start-up {start_up:.2e} Pa)",
            speed * speed
        );
        assert!(leak < 5e-3, "{forcing:?}: {leak}");
        assert!(swing < speed * speed, "{forcing:?}: {swing}");
    }
}

/// F4 with powder on the punch: a plug of particles 3 mm high rides on the descending punch
/// (the die's cells pass from wall to powder as the punch face crosses them). The wall and
/// the plug sweep the same volume, so the gas through the die mouth is still the punch area ×
/// speed at every gas step, with either forcing: the walls carry their whole volume (a wall
/// holds no particles), not the void fraction of the powder next to them.
#[test]
fn f4_die_mouth_flux_equals_punch_displacement_with_powder_on_the_punch() {
    for forcing in [Forcing::Interpolated, Forcing::VolumeFraction] {
        let run = die(1e-3, 0.3, None, 14e-3, 0.083, 0.072, 1e-3, forcing, 3e-3);
        let worst = run
            .mouth_flux
            .iter()
            .map(|q| (q / run.punch_flux - 1.0).abs())
            .fold(0.0, f64::max);
        let mean = run.mouth_flux.iter().sum::<f64>() / run.mouth_flux.len() as f64 / run.punch_flux;
        println!(
            "die with a powder plug, {forcing:?}: mean mouth flux {mean:.4} of the punch flux, worst deviation {worst:.2e} over {} gas steps",
            run.mouth_flux.len()
        );
        assert!(worst < 5e-3, "{forcing:?}: {worst}");
    }
}

/// Gas sealed in a closed container while a piston inside it moves has no incompressible
/// solution: the step stops with an error that says so, never with a silent blow-up.
#[test]
fn sealed_pocket_with_a_moving_wall_is_an_error() {
    let h = 1e-3;
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let grid = Grid::new([16, 16, 16], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(fluid(grid, 1.0, 1.8e-5, Vec3::zeros())).unwrap();
    let centre = Vec3::repeat(8e-3);
    let cavity = Shape::Box {
        half_extents: Vec3::repeat(4.3e-3),
    }
    .transformed(Default::default(), centre);
    let container = Wall::new(Shape::Complement(Box::new(cavity)), 0);
    let piston = Wall::new(
        Shape::Box {
            half_extents: Vec3::new(4.3e-3, 4.3e-3, 1.5e-3),
        }
        .transformed(Default::default(), centre - Vec3::new(0.0, 0.0, 2.5e-3)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(0.0, 0.0, 0.1),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![container, piston]);
    let e = (0..5)
        .find_map(|_| gas.step(&NO_PARTICLES, 1e-3, &mut []).err())
        .expect("a sealed, compressed pocket must be refused")
        .to_string();
    assert!(e.contains("pressure solve") && e.contains("no solution"), "{e}");
    println!("{e}");
}

/// The moving punch in its die on 1 and on 2 threads: the same bits.
#[test]
fn immersed_walls_are_thread_count_independent() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                die(
                    1e-3,
                    0.3,
                    Some(2e-3),
                    17.3e-3,
                    0.083,
                    0.005,
                    1e-3,
                    Forcing::Interpolated,
                    0.0,
                )
            })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.mouth_flux, two.mouth_flux);
    assert_eq!(one.pressure, two.pressure);
}

/// F4 on the seed's grid (0.5 mm cells, 184,320 cells): `cargo test --release --test f_ibm
/// -- --ignored f4_seed`.
#[test]
#[ignore = "14 s: F4 at the seed's 0.5 mm cells (2026-12-13: worst deviation 1.3e-9, ≤ 8 CG iterations)"]
fn f4_seed_grid_mouth_flux_equals_punch_displacement() {
    let run = die(
        0.5e-3,
        0.3,
        None,
        17.3e-3,
        0.083,
        0.072,
        1e-3,
        Forcing::Interpolated,
        0.0,
    );
    let worst = run
        .mouth_flux
        .iter()
        .map(|q| (q / run.punch_flux - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "empty die at 0.5 mm: worst mouth-flux deviation {worst:.2e} over {} gas steps, pressure iterations ≤ {:?}",
        run.mouth_flux.len(),
        run.iterations.iter().max()
    );
    assert!(worst < 5e-3, "{worst}");
}

/// Cut cells and particles: next to an immersed sphere the particles' volume lands in open
/// space only — Σ over cells of (1 − ε_open)(1 − α) V = Σ of particle volumes, the same for the
/// equations' ε — and the drag on every particle is finite.
#[test]
fn void_fraction_of_cut_cells_is_taken_over_their_open_volume() {
    let h = 1e-3;
    let b = [Boundary::Periodic; 6];
    let grid = Grid::new([8, 8, 8], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(fluid(grid, 1.0, 1.8e-5, Vec3::zeros())).unwrap();
    let centre = Vec3::repeat(4e-3);
    let ball = 2.3e-3;
    gas.set_walls(vec![Wall::new(
        Shape::Sphere { radius: ball }.transformed(Default::default(), centre),
        0,
    )]);
    let r = 125e-6;
    let mut s = 3u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut x = Vec::new();
    while x.len() < 400 {
        let p = Vec3::new(rnd(), rnd(), rnd()) * 8e-3;
        let d = (p - centre).norm();
        // A shell hugging the sphere: every particle's stencil reaches into cut cells.
        if d > ball + r && d < ball + 1.2e-3 {
            x.push(p);
        }
    }
    let v = vec![Vec3::new(0.0, 0.0, -0.01); x.len()];
    let radii = vec![r; x.len()];
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &radii,
        contacts: &[],
        material: &[],
        coarse_grain: &[],
    };
    gas.start(&view);
    let ibm = gas.immersed.as_ref().unwrap();
    let vol = h * h * h;
    let particles = x.len() as f64 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let open: f64 = gas
        .open_void_fraction
        .iter()
        .zip(ibm.cell_solid())
        .map(|(e, a)| (1.0 - e) * (1.0 - a) * vol)
        .sum();
    let mixture: f64 = gas.void_fraction.iter().map(|e| (1.0 - e) * vol).sum();
    let cut = ibm.cell_solid().iter().filter(|&&a| a > 0.0 && a < 1.0).count();
    println!(
        "{cut} cut cells; solid volume over open volumes {:.3e}, particles {particles:.3e}",
        open
    );
    assert!(cut > 50);
    assert!((open / particles - 1.0).abs() < 1e-12 && (mixture / particles - 1.0).abs() < 1e-12);
    assert!(gas.open_void_fraction.iter().all(|&e| (0.2..=1.0).contains(&e)));
    let mut forces = vec![Vec3::zeros(); x.len()];
    gas.step(&view, 1e-4, &mut forces).unwrap();
    assert!(forces.iter().all(|f| f.iter().all(|c| c.is_finite())));
    assert!(forces.iter().any(|f| f.norm() > 0.0));
}
