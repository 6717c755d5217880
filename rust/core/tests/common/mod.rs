//! Helpers shared by the verification tests: the seed particle and small scenes.
#![allow(dead_code)]

use demcfd_core::{ContactParameters, Material, ParticleInput, Simulation, SimulationConfig, TimeStep, Wall};

/// Seed particle radius \[m\].
pub const R: f64 = 125e-6;
/// Seed particle mass \[kg\].
pub fn seed_mass() -> f64 {
    1500.0 * 4.0 / 3.0 * std::f64::consts::PI * R * R * R
}

pub fn material(restitution: f64, friction: f64) -> Material {
    Material {
        density: 1500.0,
        contact: ContactParameters {
            restitution,
            friction,
            ..ContactParameters::seed()
        },
    }
}

pub fn plane(point: [f64; 3], normal: [f64; 3]) -> Wall {
    Wall::plane(point, normal, 0).unwrap()
}

pub fn input(positions: &[[f64; 3]], velocities: &[[f64; 3]]) -> ParticleInput {
    ParticleInput {
        positions: positions.to_vec(),
        velocities: velocities.to_vec(),
        radii: vec![R; positions.len()],
        ..Default::default()
    }
}

pub fn config(m: Material, walls: Vec<Wall>, gravity: [f64; 3], time_step: TimeStep) -> SimulationConfig {
    SimulationConfig {
        materials: vec![m],
        walls,
        gravity,
        time_step,
        threads: Some(1),
        ..Default::default()
    }
}

/// Position, velocity and angular velocity of the particle with id `id`.
pub fn state(sim: &Simulation, id: u32) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let p = sim.particles();
    let slot = p.id.iter().position(|&i| i == id).unwrap();
    (
        p.position[slot].into(),
        p.velocity[slot].into(),
        p.angular_velocity[slot].into(),
    )
}

/// log2 of successive error ratios as the resolution halves.
pub fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}
