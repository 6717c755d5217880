//! The scene of the runs over ranks (tests/ranks.rs, tests/mpi_ranks.rs).

use super::{material, plane, R};
use demcfd_core::{Domain, ParticleInput, SimulationConfig};

/// Box side \[m\].
pub const L: f64 = 6e-3;

/// A granular gas of 1,200 seed particles on a jittered lattice with random velocities, in a
/// box periodic along x and y over a floor, under gravity.
pub fn scene() -> (ParticleInput, SimulationConfig) {
    let mut s = 0x2545F4914F6CDD1Du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let spacing = 2.6 * R;
    let per = (L / spacing) as usize;
    let mut input = ParticleInput::default();
    'fill: for k in 0.. {
        for j in 0..per {
            for i in 0..per {
                if input.positions.len() == 1200 {
                    break 'fill;
                }
                let c = |m: usize| (m as f64 + 0.5) * spacing;
                input
                    .positions
                    .push([c(i) + 0.2 * R * next(), c(j) + 0.2 * R * next(), c(k) + R]);
                input.velocities.push([0.2 * next(), 0.2 * next(), 0.2 * next()]);
            }
        }
    }
    input.radii = vec![R; input.positions.len()];
    let config = SimulationConfig {
        materials: vec![material(0.9, 0.3)],
        walls: vec![plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])],
        domain: Some(Domain::new([0.0, 0.0, -L], [L, L, 4.0 * L]).unwrap()),
        periodic: [true, true, false],
        threads: Some(1),
        ..Default::default()
    };
    (input, config)
}
