//! Checkpoint and restart: 2N steps straight through and N steps, state, a fresh simulation of
//! the same scene restored from it, N more steps give the same bits — with particles pouring
//! onto a descending punch in a box, and the gas drawn down after it; damaged and mismatched
//! states are refused.

use demcfd_core::gas::{Boundary, GasConfig, Grid};
use demcfd_core::walls::motion::Motion;
use demcfd_core::walls::sdf::Shape;
use demcfd_core::walls::{open_box, Wall};
use demcfd_core::{ParticleInput, Simulation, SimulationConfig, State, Vec3};

const R: f64 = 125e-6;

fn scene(gas: bool) -> Simulation {
    let side = 3e-3;
    let mut positions = Vec::new();
    for k in 0..6 {
        for j in 0..8 {
            for i in 0..8 {
                let jitter = ((i * 7 + j * 13 + k * 29) % 11) as f64 * 2e-6;
                positions.push([
                    (i as f64 + 0.7) * 2.4 * R + jitter,
                    (j as f64 + 0.7) * 2.4 * R,
                    1.2e-3 + (k as f64 + 0.5) * 2.4 * R,
                ]);
            }
        }
    }
    let input = ParticleInput {
        radii: vec![R; positions.len()],
        positions,
        ..Default::default()
    };
    let mut walls = open_box(side, side, 0);
    let punch = Wall::new(
        Shape::Box {
            half_extents: Vec3::new(0.75e-3, 0.75e-3, 0.5e-3),
        }
        .transformed(Default::default(), Vec3::new(1.5e-3, 1.5e-3, 0.5e-3)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(0.0, 0.0, -0.05),
        start: 0.0,
        stop: 0.01,
    });
    walls.push(punch);
    let gas = gas.then(|| {
        let mut b = [Boundary::wall(); 6];
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        GasConfig::air(Grid::new([6, 6, 8], 0.5e-3, [0.0; 3], b).unwrap())
    });
    Simulation::new(
        &input,
        SimulationConfig {
            walls,
            gas,
            threads: Some(2),
            ..Default::default()
        },
    )
    .unwrap()
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    let mut out: Vec<u64> = p
        .position
        .iter()
        .chain(&p.velocity)
        .chain(&p.angular_velocity)
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect();
    if let Some(g) = sim.gas() {
        out.extend(g.pressure.iter().map(|v| v.to_bits()));
        out.extend(g.velocity.iter().flatten().map(|v| v.to_bits()));
    }
    out
}

#[test]
fn restart_continues_with_the_same_bits() {
    for gas in [false, true] {
        let n = 1500;
        let mut straight = scene(gas);
        straight.step_n(2 * n).unwrap();
        let mut first = scene(gas);
        first.step_n(n).unwrap();
        let state = first.state();
        drop(first);
        let mut second = scene(gas);
        second.restore(&state).unwrap();
        second.step_n(n).unwrap();
        assert_eq!(second.steps(), straight.steps());
        assert!(second.neighbors().builds > 1, "the run must rebuild its lists");
        assert_eq!(bits(&second), bits(&straight), "gas = {gas}");
        println!(
            "gas = {gas}: {} steps, {} neighbour builds, {} arrays in the state",
            straight.steps(),
            straight.neighbors().builds,
            state.reals.len() + state.integers.len()
        );
    }
}

#[test]
fn damaged_or_mismatched_states_are_refused() {
    let mut sim = scene(true);
    sim.step_n(10).unwrap();
    let good = sim.state();
    let mut missing = good.clone();
    missing.reals.retain(|(n, _)| n != "pair_history");
    let e = scene(true).restore(&missing).unwrap_err().to_string();
    assert!(e.contains("checkpoint") && e.contains("pair_history"), "{e}");
    let mut short = good.clone();
    for (n, v) in &mut short.reals {
        if n == "particle_velocity" {
            v.pop();
        }
    }
    let e = scene(true).restore(&short).unwrap_err().to_string();
    assert!(e.contains("particle_velocity"), "{e}");
    let e = scene(false).restore(&good).unwrap_err().to_string();
    assert!(e.contains("gas"), "{e}");
    let mut other = State::default();
    other.integers.push(("version".into(), vec![99]));
    let e = scene(true).restore(&other).unwrap_err().to_string();
    assert!(e.contains("version 99"), "{e}");
}
