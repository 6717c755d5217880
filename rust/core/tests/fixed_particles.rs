//! Particles held still (`ParticleInput::fixed`): infinitely heavy, as a wall is. A particle
//! striking a fixed one head-on rebounds as from a plane wall of the same material (the same
//! m* = m and stiffness, so the same equation of motion); the fixed particle keeps its
//! position and rest to the bit under gravity and contact loads; two fixed particles in
//! contact give no NaN; a fixed particle that moves is refused.

mod common;

use common::{config, material, plane, state, R};
use demcfd_core::{ParticleInput, Simulation, TimeStep};

const SPEED: f64 = 0.5;

/// Rebound velocity of a particle striking, head-on along −z at SPEED, either a fixed
/// particle below it or the plane z = 0; no gravity.
fn rebound(on_fixed_particle: bool, time_step: TimeStep) -> f64 {
    let gap = 0.2 * R;
    let (input, walls) = if on_fixed_particle {
        let input = ParticleInput {
            positions: vec![[0.0, 0.0, 0.0], [0.0, 0.0, 2.0 * R + gap]],
            velocities: vec![[0.0; 3], [0.0, 0.0, -SPEED]],
            radii: vec![R, R],
            fixed: vec![true, false],
            ..Default::default()
        };
        (input, vec![])
    } else {
        let input = ParticleInput {
            positions: vec![[0.0, 0.0, R + gap]],
            velocities: vec![[0.0, 0.0, -SPEED]],
            radii: vec![R],
            ..Default::default()
        };
        (input, vec![plane([0.0; 3], [0.0, 0.0, 1.0])])
    };
    let mut sim = Simulation::new(&input, config(material(0.7, 0.3), walls, [0.0; 3], time_step)).unwrap();
    let moving = if on_fixed_particle { 1 } else { 0 };
    sim.step_n((4.0 * sim.contact_time() / sim.time_step()) as u64).unwrap();
    if on_fixed_particle {
        let (x, v, w) = state(&sim, 0);
        assert_eq!((x, v, w), ([0.0; 3], [0.0; 3], [0.0; 3]), "the fixed particle moved");
    }
    state(&sim, moving).1[2]
}

#[test]
fn a_fixed_particle_is_struck_as_a_wall_is() {
    // One Δt for both (t_c/50 of the wall contact: the scene with a fixed particle would take
    // its step from the free pair's m* = m/2, not knowing the partner is fixed).
    let wall_step = {
        let input = ParticleInput {
            positions: vec![[0.0, 0.0, 2.0 * R]],
            radii: vec![R],
            ..Default::default()
        };
        let walls = vec![plane([0.0; 3], [0.0, 0.0, 1.0])];
        Simulation::new(
            &input,
            config(
                material(0.7, 0.3),
                walls,
                [0.0; 3],
                TimeStep::FractionOfContactTime(0.02),
            ),
        )
        .unwrap()
        .time_step()
    };
    let step = TimeStep::Fixed(wall_step);
    let (particle, wall) = (rebound(true, step), rebound(false, step));
    println!("rebound on a fixed particle {particle:.9} m/s, on a wall {wall:.9} m/s");
    assert!((particle - wall).abs() <= 1e-9 * SPEED, "{particle} vs {wall}");
    // And e within the D1 accuracy at t_c/50.
    assert!((particle / SPEED - 0.7).abs() < 2e-3, "e = {}", particle / SPEED);
}

#[test]
fn fixed_particles_stay_to_the_bit_under_gravity_and_a_pile_on_top() {
    // A row of five fixed particles touching each other, three free ones dropped on them.
    let mut positions: Vec<[f64; 3]> = (0..5).map(|i| [2.0 * R * i as f64, 0.0, R]).collect();
    positions.extend((0..3).map(|i| [R + 2.0 * R * i as f64, 0.0, 3.2 * R]));
    let input = ParticleInput {
        radii: vec![R; positions.len()],
        fixed: (0..positions.len()).map(|i| i < 5).collect(),
        positions: positions.clone(),
        ..Default::default()
    };
    let mut sim = Simulation::new(
        &input,
        config(
            material(0.5, 0.5),
            vec![],
            [0.0, 0.0, -9.81],
            TimeStep::FractionOfContactTime(0.05),
        ),
    )
    .unwrap();
    sim.step_n(20_000).unwrap();
    for (i, x) in positions.iter().enumerate().take(5) {
        let (xi, vi, wi) = state(&sim, i as u32);
        assert_eq!((xi, vi, wi), (*x, [0.0; 3], [0.0; 3]), "fixed particle {i}");
    }
    let d = sim.diagnostics();
    assert!(d.total_energy().is_finite() && d.rotational_energy.is_finite());
    // The free particles rest on the row: above it, slower than 1 mm/s.
    for i in 5..8 {
        let (x, v, _) = state(&sim, i);
        assert!(x[2] > 2.0 * R && x[2] < 3.2 * R, "particle {i} at {x:?}");
        assert!(v.iter().all(|c| c.abs() < 1e-3), "particle {i} moves at {v:?}");
    }
}

#[test]
fn a_fixed_particle_that_moves_is_refused() {
    let input = ParticleInput {
        positions: vec![[0.0; 3], [1e-3, 0.0, 0.0]],
        velocities: vec![[0.0, 0.0, 0.1], [0.0; 3]],
        radii: vec![R, R],
        fixed: vec![true, false],
        ..Default::default()
    };
    let err = Simulation::new(
        &input,
        config(
            material(0.5, 0.5),
            vec![],
            [0.0; 3],
            TimeStep::FractionOfContactTime(0.05),
        ),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(err.contains("velocities[0]") && err.contains("fixed"), "{err}");
    let mut sim = Simulation::new(
        &ParticleInput {
            velocities: vec![],
            ..input
        },
        config(
            material(0.5, 0.5),
            vec![],
            [0.0; 3],
            TimeStep::FractionOfContactTime(0.05),
        ),
    )
    .unwrap();
    let err = sim
        .set_velocities_by_id(&[[1.0, 0.0, 0.0], [0.0; 3]])
        .unwrap_err()
        .to_string();
    assert!(err.contains("fixed"), "{err}");
    assert_eq!(state(&sim, 0).1, [0.0; 3]);
}
