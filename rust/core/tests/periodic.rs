//! Periodic domains (`SimulationConfig::periodic`): a pair meets across a periodic face as it
//! meets inside the box; a ring of particles closed through the face stays in equilibrium; a
//! drifting cloud crosses the faces, loses nothing, keeps its momentum to round-off, gives the
//! same bits on 1 and 2 threads and continues exactly from a checkpoint; bad set-ups are refused.

mod common;

use common::{material, seed_mass, R};
use demcfd_core::dem::neighbor::NO_IMAGE;
use demcfd_core::{Domain, ParticleInput, Simulation, SimulationConfig, Vec3};

/// Box side \[m\]: 12 diameters.
const L: f64 = 3e-3;

fn config(periodic: [bool; 3], threads: usize, restitution: f64, friction: f64) -> SimulationConfig {
    SimulationConfig {
        materials: vec![material(restitution, friction)],
        gravity: [0.0; 3],
        domain: Some(Domain::new([0.0; 3], [L; 3]).unwrap()),
        periodic,
        threads: Some(threads),
        ..Default::default()
    }
}

fn pair(xa: [f64; 3], xb: [f64; 3], speed: f64) -> ParticleInput {
    ParticleInput {
        positions: vec![xa, xb],
        velocities: vec![[speed, 0.0, 0.0], [-speed, 0.0, 0.0]],
        radii: vec![R; 2],
        ..Default::default()
    }
}

fn velocity_of(sim: &Simulation, id: u32) -> Vec3 {
    let p = sim.particles();
    p.velocity[p.id.iter().position(|&i| i == id).unwrap()]
}

/// Two particles approach head-on across the face x = L (gap 0.2 r through the face) and
/// separate: the same velocities as the same collision in the middle of the box (to 1e-12
/// m/s), and e = 0.9 recovered: v' = ∓ e v.
#[test]
fn a_collision_across_the_face_is_the_collision_inside() {
    let speed = 0.05;
    let across = pair([L - 0.5 * R, L / 2.0, L / 2.0], [1.7 * R, L / 2.0, L / 2.0], speed);
    let inside = pair(
        [L / 2.0 - 1.1 * R, L / 2.0, L / 2.0],
        [L / 2.0 + 1.1 * R, L / 2.0, L / 2.0],
        speed,
    );
    let mut a = Simulation::new(&across, config([true, false, false], 1, 0.9, 0.3)).unwrap();
    let mut b = Simulation::new(&inside, config([true, false, false], 1, 0.9, 0.3)).unwrap();
    let steps = (12.0 * a.contact_time() / a.time_step()) as u64;
    let mut touched = false;
    for _ in 0..steps {
        a.step().unwrap();
        b.step().unwrap();
        touched |= a.diagnostics().pair_contacts == 1;
    }
    assert!(touched, "the pair must meet through the face");
    for id in 0..2 {
        let (va, vb) = (velocity_of(&a, id), velocity_of(&b, id));
        assert!((va - vb).norm() < 1e-12, "{va:?} vs {vb:?}");
    }
    let e = velocity_of(&a, 1).x / speed;
    println!("across the face: e = {e:.6}");
    assert!((e - 0.9).abs() < 2e-3, "{e}");
    assert_eq!(a.diagnostics().pair_contacts, 0);
}

/// A ring of 12 particles along x, 0.1 % closer than touching, closed through the periodic
/// face: 12 equal contacts, one of them across the face, balanced, so nothing moves.
#[test]
fn a_ring_closed_through_the_face_is_in_equilibrium() {
    let n = 12;
    let spacing = L / n as f64;
    let r = 0.5005 * spacing;
    let input = ParticleInput {
        positions: (0..n).map(|i| [(i as f64 + 0.5) * spacing, L / 2.0, L / 2.0]).collect(),
        radii: vec![r; n],
        ..Default::default()
    };
    let mut sim = Simulation::new(&input, config([true, false, false], 1, 0.9, 0.3)).unwrap();
    sim.step_n(2000).unwrap();
    let d = sim.diagnostics();
    assert_eq!(d.pair_contacts, n);
    let nl = sim.neighbors();
    assert_eq!(nl.pair_image.iter().filter(|&&c| c != NO_IMAGE).count(), 1);
    let fastest = sim.particles().velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(fastest < 1e-12, "{fastest}");
    assert!((d.max_overlap - (2.0 * r - spacing)).abs() < 1e-15, "{}", d.max_overlap);
}

/// 800 particles with random velocities drifting at 0.5 m/s along x through a box periodic
/// along every axis.
fn drifting_cloud(threads: usize) -> Simulation {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut input = ParticleInput::default();
    for k in 0..8 {
        for j in 0..10 {
            for i in 0..10 {
                let h = L / 10.0;
                input.positions.push([
                    (i as f64 + 0.5) * h + 0.1 * h * next(),
                    (j as f64 + 0.5) * h + 0.1 * h * next(),
                    0.35e-3 + k as f64 * h + 0.1 * h * next(),
                ]);
                input.velocities.push([0.5 + 0.4 * next(), 0.4 * next(), 0.4 * next()]);
            }
        }
    }
    input.radii = vec![R; input.positions.len()];
    Simulation::new(&input, config([true; 3], threads, 0.9, 0.3)).unwrap()
}

fn momentum(sim: &Simulation) -> Vec3 {
    sim.particles().velocity.iter().sum::<Vec3>() * seed_mass()
}

/// The drifting cloud crosses the x faces twice (12 ms): nothing is lost, every centre stays
/// within skin/2 of the box, the momentum is kept to round-off, and 1 and 2 threads agree.
#[test]
fn a_drifting_cloud_crosses_the_faces_and_loses_nothing() {
    let mut one = drifting_cloud(1);
    let p0 = momentum(&one);
    let steps = (0.012 / one.time_step()) as u64;
    let mut crossing_pairs = 0;
    for _ in 0..steps / 100 {
        one.step_n(100).unwrap();
        crossing_pairs += one.neighbors().pair_image.iter().filter(|&&c| c != NO_IMAGE).count();
    }
    let d = one.diagnostics();
    assert_eq!(d.particles_lost, 0);
    assert_eq!(one.particles().len(), 800);
    assert!(crossing_pairs > 0);
    let slack = 0.5 * one.neighbors().skin() + 1e-15;
    for x in &one.particles().position {
        for a in 0..3 {
            assert!(x[a] > -slack && x[a] < L + slack, "{x:?}");
        }
    }
    let drift = (momentum(&one) - p0).norm() / p0.norm();
    println!(
        "{steps} steps, {} builds, {} pair contacts now, momentum drift {drift:.2e}",
        one.neighbors().builds,
        d.pair_contacts
    );
    assert!(drift < 1e-13, "{drift}");
    let mut two = drifting_cloud(2);
    two.step_n(steps / 100 * 100).unwrap();
    assert_eq!(bits(&one), bits(&two));
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    p.position
        .iter()
        .chain(&p.velocity)
        .chain(&p.angular_velocity)
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect()
}

/// A checkpoint taken while pairs meet across the faces continues with the same bits.
#[test]
fn restart_across_the_faces_continues_with_the_same_bits() {
    let n = 2500;
    let mut straight = drifting_cloud(2);
    straight.step_n(2 * n).unwrap();
    let mut first = drifting_cloud(2);
    first.step_n(n).unwrap();
    assert!(first.neighbors().pair_image.iter().any(|&c| c != NO_IMAGE));
    let state = first.state();
    let mut second = drifting_cloud(2);
    second.restore(&state).unwrap();
    second.step_n(n).unwrap();
    assert_eq!(bits(&second), bits(&straight));
}

/// Periodic axes need a domain at least three neighbour cells long, and a gas periodic along
/// them over the same box.
#[test]
fn bad_periodic_set_ups_are_refused() {
    let input = pair(
        [L / 2.0 - 2.0 * R, L / 2.0, L / 2.0],
        [L / 2.0 + 2.0 * R, L / 2.0, L / 2.0],
        0.0,
    );
    let short = SimulationConfig {
        domain: Some(Domain::new([0.0; 3], [5.0 * R, L, L]).unwrap()),
        ..config([true, false, false], 1, 0.9, 0.3)
    };
    let e = Simulation::new(&pair([R, L / 2.0, L / 2.0], [3.5 * R, L / 2.0, L / 2.0], 0.0), short)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("periodic") && e.contains("along x") && e.contains("at least 3"),
        "{e}"
    );
    let unbounded = SimulationConfig {
        domain: None,
        ..config([false, true, false], 1, 0.9, 0.3)
    };
    let e = Simulation::new(&input, unbounded).unwrap_err().to_string();
    assert!(e.contains("periodic") && e.contains("domain"), "{e}");
    use demcfd_core::gas::{Boundary, GasConfig, Grid};
    let grid = Grid::new([6, 6, 6], 0.5e-3, [0.0; 3], [Boundary::wall(); 6]).unwrap();
    let walled_gas = SimulationConfig {
        domain: None,
        gas: Some(GasConfig::air(grid)),
        ..config([true, false, false], 1, 0.9, 0.3)
    };
    let e = Simulation::new(&input, walled_gas).unwrap_err().to_string();
    assert!(e.contains("periodic") && e.contains("gas"), "{e}");
}
