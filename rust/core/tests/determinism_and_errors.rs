//! Thread-count independence (bit-identical results on 1 and 2 threads) and the refusals of
//! bad set-ups (time step above the stability limit, overlapping start).

mod common;
use common::*;
use demcfd_core::{DemError, ParticleInput, Simulation, SimulationConfig, TimeStep};

/// Positions, velocities and angular velocities by id, and the number of list builds.
type PourResult = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>, u64);

/// A polydisperse cloud falling into a box: contacts, wall contacts, rebuilds and re-sorts.
fn pour(threads: usize) -> PourResult {
    pour_layers(threads, 8, 3000)
}

/// [`pour`] with `layers` layers of about 900 particles, for `steps` steps.
fn pour_layers(threads: usize, layers: usize, steps: u64) -> PourResult {
    let side = 0.01;
    let walls = demcfd_core::walls::open_box(side, side, 0);
    let mut input = ParticleInput::default();
    let mut s = 99u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let spacing = 2.6 * R;
    let per_side = (side / spacing) as usize;
    for k in 0..layers {
        for j in 0..per_side {
            for i in 0..per_side {
                input.positions.push([
                    (i as f64 + 0.5) * spacing,
                    (j as f64 + 0.5) * spacing,
                    (k as f64 + 0.5) * spacing,
                ]);
                input.velocities.push([rnd() - 0.5, rnd() - 0.5, -rnd()]);
                input.radii.push(R * (0.8 + 0.4 * rnd()));
            }
        }
    }
    let cfg = SimulationConfig {
        threads: Some(threads),
        ..config(
            material(0.5, 0.3),
            walls,
            [0.0, 0.0, -9.81],
            TimeStep::FractionOfContactTime(0.05),
        )
    };
    let mut sim = Simulation::new(&input, cfg).unwrap();
    assert!(sim.particles().len() > 4 * 1024, "several parallel chunks");
    sim.step_n(steps).unwrap();
    let p = sim.particles();
    (
        p.by_id(&p.position).iter().map(|v| (*v).into()).collect(),
        p.by_id(&p.velocity).iter().map(|v| (*v).into()).collect(),
        p.by_id(&p.angular_velocity).iter().map(|v| (*v).into()).collect(),
        sim.neighbors().builds,
    )
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    let a = pour(1);
    let b = pour(2);
    assert!(a.3 > 3, "the run rebuilds and re-sorts its lists ({} builds)", a.3);
    assert_eq!(a.3, b.3);
    let bits = |v: &Vec<[f64; 3]>| v.iter().flat_map(|x| x.map(f64::to_bits)).collect::<Vec<u64>>();
    assert!(bits(&a.0) == bits(&b.0), "positions differ");
    assert!(bits(&a.1) == bits(&b.1), "velocities differ");
    assert!(bits(&a.2) == bits(&b.2), "angular velocities differ");
}

#[test]
fn one_and_two_threads_give_identical_bits_with_many_pair_blocks() {
    // 36,000 particles: past 32,768 the pair stage's blocks stay two chunks wide, so there
    // are 18 of them here (245 at 500,000) and the bits still do not depend on the threads.
    let n = 40 * (0.01 / (2.6 * R)) as usize * (0.01 / (2.6 * R)) as usize;
    assert!(n > 32_768 && demcfd_core::determinism::block_size(n) == 2048, "{n}");
    let a = pour_layers(1, 40, 300);
    let b = pour_layers(2, 40, 300);
    let bits = |v: &Vec<[f64; 3]>| v.iter().flat_map(|x| x.map(f64::to_bits)).collect::<Vec<u64>>();
    assert!(bits(&a.0) == bits(&b.0) && bits(&a.1) == bits(&b.1) && bits(&a.2) == bits(&b.2));
}

#[test]
fn time_step_above_stability_limit_is_refused_with_the_critical_value() {
    let cfg = config(material(0.9, 0.3), vec![], [0.0; 3], TimeStep::Fixed(1e-4));
    let err = Simulation::new(&input(&[[0.0; 3], [1e-3, 0.0, 0.0]], &[]), cfg).unwrap_err();
    match &err {
        DemError::TimeStepTooLarge { critical, .. } => {
            // Tangential mode (k_t = k, with rotation): 2 sqrt(m*/(3.5 k)) (sqrt(1+ζ²) − ζ).
            let m_eff = seed_mass() / 2.0;
            let zeta = 0.033_52f64;
            let expected = 2.0 * (m_eff / (3.5 * 50.0)).sqrt() * ((1.0 + zeta * zeta).sqrt() - zeta);
            assert!((critical / expected - 1.0).abs() < 1e-3, "{critical} vs {expected}");
        }
        other => panic!("unexpected error {other}"),
    }
    let text = err.to_string();
    assert!(text.contains("stability limit") && text.contains("e-5"), "{text}");
}

#[test]
fn overlapping_start_is_refused_naming_the_particles() {
    let cfg = config(
        material(0.9, 0.3),
        vec![],
        [0.0; 3],
        TimeStep::FractionOfContactTime(0.05),
    );
    let err = Simulation::new(&input(&[[0.0; 3], [2.0 * R * 0.8, 0.0, 0.0]], &[]), cfg)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("positions") && err.contains("ids 0 and 1") && err.contains("max_initial_overlap"),
        "{err}"
    );
    let cfg = config(
        material(0.9, 0.3),
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0; 3],
        TimeStep::FractionOfContactTime(0.05),
    );
    let err = Simulation::new(&input(&[[0.0, 0.0, 0.5 * R]], &[]), cfg)
        .unwrap_err()
        .to_string();
    assert!(err.contains("0 and wall 0"), "{err}");
}

#[test]
fn non_finite_and_non_positive_inputs_name_their_field() {
    let cfg = || {
        config(
            material(0.9, 0.3),
            vec![],
            [0.0; 3],
            TimeStep::FractionOfContactTime(0.05),
        )
    };
    let mut bad = input(&[[0.0; 3], [1e-3, f64::NAN, 0.0]], &[]);
    assert!(Simulation::new(&bad, cfg())
        .unwrap_err()
        .to_string()
        .contains("positions[1]"));
    bad = input(&[[0.0; 3]], &[]);
    bad.radii[0] = -1.0;
    assert!(Simulation::new(&bad, cfg())
        .unwrap_err()
        .to_string()
        .contains("radii[0]"));
    let mut c = cfg();
    c.materials[0].density = 0.0;
    assert!(Simulation::new(&input(&[[0.0; 3]], &[]), c)
        .unwrap_err()
        .to_string()
        .contains("materials[0].density"));
    let mut c = cfg();
    c.materials[0].contact.friction = -0.1;
    assert!(Simulation::new(&input(&[[0.0; 3]], &[]), c)
        .unwrap_err()
        .to_string()
        .contains("materials[0].friction"));
}

#[test]
fn a_blown_up_state_stops_with_step_stage_and_particle() {
    let cfg = config(
        material(0.9, 0.3),
        vec![],
        [0.0; 3],
        TimeStep::FractionOfContactTime(0.05),
    );
    let mut sim = Simulation::new(&input(&[[0.0; 3], [2.02 * R, 0.0, 0.0]], &[]), cfg).unwrap();
    sim.step_n(2).unwrap();
    let mut v = vec![[0.0; 3]; 2];
    v[1] = [f64::INFINITY, 0.0, 0.0];
    assert!(sim
        .set_velocities_by_id(&v)
        .unwrap_err()
        .to_string()
        .contains("velocities[1]"));
    // Inject a NaN as a diverging scheme would produce it.
    let slot = sim.particles().id.iter().position(|&i| i == 1).unwrap();
    sim.particles_mut_unchecked().velocity[slot].x = f64::NAN;
    let err = sim.step_n(5).unwrap_err().to_string();
    assert!(
        err.contains("step 3") && err.contains("kick and drift") && err.contains("particle id 1"),
        "{err}"
    );
}

/// A particle that crosses more than half a radius per step (energy running away) stops the
/// run at the kick and drift, naming it, before its contacts go unresolved.
#[test]
fn a_runaway_particle_stops_the_run() {
    let cfg = config(
        material(0.9, 0.3),
        vec![],
        [0.0; 3],
        TimeStep::FractionOfContactTime(0.05),
    );
    let mut sim = Simulation::new(&input(&[[0.0; 3], [2.02 * R, 0.0, 0.0]], &[]), cfg).unwrap();
    let dt = sim.time_step();
    sim.step_n(2).unwrap();
    let mut v = vec![[0.0; 3]; 2];
    v[0] = [0.4 * R / dt, 0.0, 0.0];
    sim.set_velocities_by_id(&v).unwrap();
    sim.step_n(1).unwrap();
    v[0] = [0.6 * R / dt, 0.0, 0.0];
    sim.set_velocities_by_id(&v).unwrap();
    let err = sim.step_n(1).unwrap_err().to_string();
    assert!(
        err.contains("runaway") && err.contains("particle id 0") && err.contains("step 4"),
        "{err}"
    );
}
