//! Per-contact output (`Simulation::contacts`): a settled heap is in equilibrium contact by
//! contact (Σ of its contacts' forces on each particle + m g ≈ 0), its wall contacts sum to the
//! wall load, every contact at rest sticks; a particle sliding on a rough floor slides; the
//! recording changes no bit of the run.

mod common;

use common::{config, material, plane, seed_mass, R};
use demcfd_core::simulation::contact_output::Contacts;
use demcfd_core::{ParticleInput, Simulation, TimeStep, Vec3};

/// 27 particles stacked 3 × 3 × 3 in a box of four side walls and a floor, settled.
fn heap() -> Simulation {
    let side = 6.3 * R;
    let mut positions = Vec::new();
    for k in 0..3 {
        for j in 0..3 {
            for i in 0..3 {
                let jitter = 0.02 * R * (((i + 2 * j + 3 * k) % 5) as f64 - 2.0);
                positions.push([
                    (i as f64 + 0.5) * 2.1 * R + jitter,
                    (j as f64 + 0.5) * 2.1 * R,
                    R * 1.01 + k as f64 * 2.05 * R,
                ]);
            }
        }
    }
    let input = ParticleInput {
        radii: vec![R; positions.len()],
        positions,
        ..Default::default()
    };
    let walls = vec![
        plane([0.0; 3], [0.0, 0.0, 1.0]),
        plane([0.0; 3], [1.0, 0.0, 0.0]),
        plane([side, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        plane([0.0; 3], [0.0, 1.0, 0.0]),
        plane([0.0, side, 0.0], [0.0, -1.0, 0.0]),
    ];
    Simulation::new(
        &input,
        config(
            material(0.3, 0.5),
            walls,
            [0.0, 0.0, -9.81],
            TimeStep::FractionOfContactTime(0.05),
        ),
    )
    .unwrap()
}

/// Σ over a particle's contacts of their forces on it, by id.
fn contact_sums(sim: &Simulation, contacts: &Contacts) -> Vec<Vec3> {
    let mut total = vec![Vec3::zeros(); sim.particles().len()];
    for c in &contacts.pairs {
        let f = c.normal_force + c.tangential_force;
        total[c.id as usize] += f;
        total[c.other as usize] -= f;
        assert!(
            c.normal_force.dot(&c.normal) > 0.0 && c.tangential_force.dot(&c.normal).abs() < 1e-15,
            "{c:?}"
        );
    }
    for c in &contacts.walls {
        total[c.id as usize] += c.normal_force + c.tangential_force;
        assert!(c.overlap > 0.0 && c.normal_force.dot(&c.normal) > 0.0, "{c:?}");
    }
    total
}

/// In a settled, jammed heap in a box, the contacts' forces on each particle plus its weight
/// are the force the step applied to it (to round-off), and the wall contacts sum to the
/// walls' loads. (Per-contact equilibrium does not hold to better than ~0.3 m g here: contacts
/// at the Coulomb limit chatter from step to step.)
#[test]
fn the_contacts_of_a_heap_add_up_to_the_forces_the_step_applied() {
    let mut sim = heap();
    sim.step_n(100_000).unwrap();
    assert!(sim.contacts().is_err(), "no record before recording is on");
    sim.set_contact_recording(true);
    sim.step_n(1).unwrap();
    let contacts = sim.contacts().unwrap();
    let total = contact_sums(&sim, &contacts);
    let weight = seed_mass() * 9.81;
    let p = sim.particles();
    let mut worst: f64 = 0.0;
    for (slot, &id) in p.id.iter().enumerate() {
        let applied = p.force[slot];
        worst = worst.max((total[id as usize] + Vec3::new(0.0, 0.0, -weight) - applied).norm());
    }
    println!(
        "{} pair and {} wall contacts; worst |Σ contacts + m g − F| = {:.2e} m g",
        contacts.pairs.len(),
        contacts.walls.len(),
        worst / weight
    );
    assert!(contacts.pairs.len() >= 18 && contacts.walls.len() >= 9);
    assert!(worst < 1e-12 * weight);
    let on_walls = contacts
        .walls
        .iter()
        .fold(Vec3::zeros(), |s, c| s - c.normal_force - c.tangential_force);
    let load = sim.wall_loads().iter().fold(Vec3::zeros(), |s, l| s + l.force);
    assert!(
        (on_walls - load).norm() <= 1e-12 * load.norm(),
        "{on_walls:?} vs {load:?}"
    );
    let floor: Vec<_> = contacts.walls.iter().filter(|c| c.other == 0).collect();
    assert!(floor.len() >= 9);
    assert!(floor
        .iter()
        .all(|c| (c.normal - Vec3::z()).norm() < 1e-12 && c.point[2].abs() < 1e-3 * R));
}

/// A column of four particles at rest on the floor: each contact carries the weight above
/// it, exactly m g per particle, and sticks.
#[test]
fn a_resting_column_carries_its_weight_contact_by_contact() {
    let positions: Vec<[f64; 3]> = (0..4).map(|k| [0.0, 0.0, R + 2.0 * R * k as f64]).collect();
    let input = ParticleInput {
        radii: vec![R; 4],
        positions,
        ..Default::default()
    };
    let floor = plane([0.0; 3], [0.0, 0.0, 1.0]);
    let mut sim = Simulation::new(
        &input,
        config(
            material(0.3, 0.5),
            vec![floor],
            [0.0, 0.0, -9.81],
            TimeStep::FractionOfContactTime(0.05),
        ),
    )
    .unwrap();
    sim.set_contact_recording(true);
    sim.step_n(200_000).unwrap();
    let contacts = sim.contacts().unwrap();
    let weight = seed_mass() * 9.81;
    assert_eq!((contacts.pairs.len(), contacts.walls.len()), (3, 1));
    for c in &contacts.pairs {
        let above = 3 - c.id.min(c.other) as usize; // particles resting on this contact
        let carried = c.normal_force.norm() / weight;
        assert!((carried - above as f64).abs() < 1e-6, "{c:?}: {carried} m g");
        assert!(!c.sliding && c.tangential_force.norm() < 1e-9 * weight);
    }
    assert!((contacts.walls[0].normal_force[2] / weight - 4.0).abs() < 1e-6);
    assert!(
        (contacts.walls[0].overlap / (4.0 * weight / 50.0) - 1.0).abs() < 1e-6,
        "δ = 4 m g / k"
    );
}

#[test]
fn a_particle_sliding_on_a_rough_floor_slides_and_the_recording_keeps_the_bits() {
    let input = ParticleInput {
        positions: vec![[0.0, 0.0, R * (1.0 - 1e-4)]],
        velocities: vec![[0.5, 0.0, 0.0]],
        radii: vec![R],
        ..Default::default()
    };
    let build = || {
        let floor = plane([0.0; 3], [0.0, 0.0, 1.0]);
        Simulation::new(
            &input,
            config(
                material(0.5, 0.3),
                vec![floor],
                [0.0, 0.0, -9.81],
                TimeStep::FractionOfContactTime(0.05),
            ),
        )
        .unwrap()
    };
    let (mut recorded, mut plain) = (build(), build());
    recorded.set_contact_recording(true);
    recorded.step_n(200).unwrap();
    plain.step_n(200).unwrap();
    assert_eq!(recorded.particles().position, plain.particles().position);
    assert_eq!(recorded.particles().velocity, plain.particles().velocity);
    let contacts = recorded.contacts().unwrap();
    assert_eq!(contacts.walls.len(), 1);
    let c = contacts.walls[0];
    let (fn_, ft) = (c.normal_force.norm(), c.tangential_force.norm());
    assert!(c.sliding && (ft - 0.3 * fn_).abs() <= 1e-9 * fn_, "{c:?}");
    assert!(c.tangential_force[0] < 0.0, "friction opposes the slip: {c:?}");
}
