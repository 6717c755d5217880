//! Helpers shared by the verification tests: the seed particle and small scenes.
#![allow(dead_code)]

pub mod oblique;
pub mod plug;
pub mod ranks_scene;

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
        coarse_grain: 1.0,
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

/// Ghia, Ghia & Shin (1982), Re = 100: u on the vertical centreline.
pub const GHIA_U: [(f64, f64); 17] = [
    (1.0000, 1.00000),
    (0.9766, 0.84123),
    (0.9688, 0.78871),
    (0.9609, 0.73722),
    (0.9531, 0.68717),
    (0.8516, 0.23151),
    (0.7344, 0.00332),
    (0.6172, -0.13641),
    (0.5000, -0.20581),
    (0.4531, -0.21090),
    (0.2813, -0.15662),
    (0.1719, -0.10150),
    (0.1016, -0.06434),
    (0.0703, -0.04775),
    (0.0625, -0.04192),
    (0.0547, -0.03717),
    (0.0000, 0.00000),
];

/// RMS deviation from [`GHIA_U`], as a fraction of the lid speed, of the u profile at the
/// cell centres of a cavity of `n` cells of side `h` (linear between centres; the walls give
/// u = 0 and u = 1).
pub fn ghia_rms(profile: &[f64], h: f64) -> f64 {
    let n = profile.len();
    let mut sum = 0.0;
    for (y, u_ref) in GHIA_U {
        let s = y / h - 0.5;
        let u = if s <= 0.0 {
            profile[0] * (y / (0.5 * h))
        } else if s >= (n - 1) as f64 {
            let t = (y - (1.0 - 0.5 * h)) / (0.5 * h);
            profile[n - 1] + t * (1.0 - profile[n - 1])
        } else {
            let j = s.floor() as usize;
            profile[j] + (s - j as f64) * (profile[j + 1] - profile[j])
        };
        sum += (u - u_ref).powi(2);
    }
    (sum / GHIA_U.len() as f64).sqrt()
}
