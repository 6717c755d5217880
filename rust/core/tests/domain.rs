//! Particles leaving the domain (see `demcfd_core::simulation::domain`): a bed half over a shelf, half
//! over nothing, falls; the half that leaves the domain box is removed, each particle counted
//! and recorded, mass accounted for; the run goes on with the same bits on 1 and 2 threads and
//! continues exactly from a checkpoint taken after the first removals. With a gas the gas box
//! is the default domain.

use demcfd_core::gas::{Boundary, GasConfig, Grid};
use demcfd_core::walls::sdf::Shape;
use demcfd_core::walls::Wall;
use demcfd_core::{Domain, ParticleInput, Simulation, SimulationConfig, Vec3};

const R: f64 = 125e-6;
const SIDE: f64 = 5e-3;

fn input() -> ParticleInput {
    let mut positions = Vec::new();
    for k in 0..4 {
        for j in 0..16 {
            for i in 0..16 {
                let jitter = ((i * 7 + j * 13 + k * 29) % 11) as f64 * 3e-6;
                positions.push([
                    (i as f64 + 0.5) * SIDE / 16.0 + jitter,
                    (j as f64 + 0.5) * SIDE / 16.0,
                    0.4e-3 + k as f64 * 2.6 * R,
                ]);
            }
        }
    }
    ParticleInput {
        radii: vec![R; positions.len()],
        positions,
        ..Default::default()
    }
}

/// The shelf: a plate whose top is z = 0 over x < SIDE / 2.
fn shelf() -> Wall {
    Wall::new(
        Shape::Box {
            half_extents: Vec3::new(SIDE / 4.0, SIDE, 0.5e-3),
        }
        .transformed(Default::default(), Vec3::new(SIDE / 4.0, SIDE / 2.0, -0.5e-3)),
        0,
    )
}

fn scene(threads: usize, gas: bool) -> Simulation {
    let (lower, upper) = ([-1e-3, -1e-3, -0.5e-3], [6e-3, 6e-3, 9.5e-3]);
    let (domain, gas) = if gas {
        let mut b = [Boundary::wall(); 6];
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        (
            None,
            Some(GasConfig::air(Grid::new([14, 14, 20], 0.5e-3, lower, b).unwrap())),
        )
    } else {
        (Some(Domain::new(lower, upper).unwrap()), None)
    };
    Simulation::new(
        &input(),
        SimulationConfig {
            walls: vec![shelf()],
            threads: Some(threads),
            domain,
            gas,
            ..Default::default()
        },
    )
    .unwrap()
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    let mut out: Vec<u64> = [&p.position, &p.velocity, &p.angular_velocity]
        .iter()
        .flat_map(|f| p.by_id(f))
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect();
    out.extend(p.ids_ascending().iter().map(|&i| i as u64));
    out.extend(sim.lost_particles().iter().map(|l| l.id as u64));
    out
}

const STEPS: u64 = 12_000;

#[test]
fn particles_leaving_the_domain_are_removed_counted_and_recorded() {
    for gas in [false, true] {
        let mut sim = scene(2, gas);
        let n0 = sim.particles().len();
        let mass0: f64 = sim.particles().mass.iter().sum();
        let domain = sim.domain().expect("a domain: given, or the gas box");
        sim.step_n(STEPS).unwrap();
        let p = sim.particles();
        let lost = sim.lost_particles();
        let d = sim.diagnostics();
        // About half the bed is over the void; some near the edge roll off or stay.
        assert!(
            lost.len() > n0 / 3 && lost.len() < 2 * n0 / 3,
            "{} of {n0} lost",
            lost.len()
        );
        assert_eq!(d.particles_lost, lost.len());
        assert_eq!(p.len() + lost.len(), n0);
        let mass: f64 = p.mass.iter().sum();
        assert!(((mass + d.mass_lost) - mass0).abs() < 1e-12 * mass0);
        let mut ids: Vec<u32> = p.id.iter().copied().chain(lost.iter().map(|l| l.id)).collect();
        ids.sort_unstable();
        assert_eq!(ids, (0..n0 as u32).collect::<Vec<_>>(), "every id once");
        assert!(p.position.iter().all(|x| domain.contains(x)));
        for l in lost {
            assert!(l.position.z < domain.lower.z && l.velocity.z < 0.0, "{l:?}");
            assert!(
                l.position.x > SIDE / 2.0 - 2.0 * R,
                "only particles over the void: {l:?}"
            );
            assert!(l.step <= sim.steps() && (l.time - l.step as f64 * sim.time_step()).abs() < 1e-15);
        }
        if let Some(g) = sim.gas() {
            // The void fraction counts exactly the remaining particles.
            let h = g.config.grid.spacing;
            let solid: f64 = g.void_fraction.iter().map(|e| (1.0 - e) * h * h * h).sum();
            let volume: f64 = p
                .radius
                .iter()
                .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
                .sum();
            assert!((solid - volume).abs() < 1e-9 * volume, "{solid} vs {volume}");
        }
        println!(
            "gas = {gas}: {} of {n0} particles left the domain, first at step {}, last at {}",
            lost.len(),
            lost[0].step,
            lost[lost.len() - 1].step
        );
    }
}

#[test]
fn removals_are_thread_independent_and_survive_a_restart() {
    let mut one = scene(1, false);
    one.step_n(STEPS).unwrap();
    let mut two = scene(2, false);
    let (first, rest) = (9_000, STEPS - 9_000);
    two.step_n(first).unwrap();
    assert!(!two.lost_particles().is_empty(), "the checkpoint must follow removals");
    let state = two.state();
    two.step_n(rest).unwrap();
    assert_eq!(bits(&one), bits(&two), "1 and 2 threads");
    let mut restarted = scene(2, false);
    restarted.restore(&state).unwrap();
    restarted.step_n(rest).unwrap();
    assert_eq!(bits(&restarted), bits(&two), "restart");
    assert_eq!(restarted.lost_particles(), two.lost_particles());
}

#[test]
fn a_particle_outside_the_gas_box_at_start_is_refused() {
    let mut input = input();
    input.positions[5][2] = 20e-3;
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let gas = GasConfig::air(Grid::new([14, 14, 20], 0.5e-3, [-1e-3, -1e-3, -0.5e-3], b).unwrap());
    let e = Simulation::new(
        &input,
        SimulationConfig {
            walls: vec![shelf()],
            gas: Some(gas),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("particle 5") && e.contains("gas box"), "{e}");
}

/// `step_n` takes a step's gather and the next step's first half kick and drift in one sweep
/// (except before a gas step): the same bits as single steps, through removals, rebuilds and
/// gas steps, whatever the chunks of steps the caller asks for, and with `step_n_checked`
/// stopped by its caller on the way.
#[test]
fn step_n_gives_the_bits_of_single_steps() {
    for gas in [false, true] {
        let steps = 10_000;
        let mut fused = scene(2, gas);
        fused.step_n(steps).unwrap();
        assert!(!fused.lost_particles().is_empty(), "removals on the way");
        let mut single = scene(2, gas);
        for _ in 0..steps {
            single.step().unwrap();
        }
        assert!(
            bits(&fused) == bits(&single),
            "gas = {gas}: step_n({steps}) against single steps"
        );
        let mut chunked = scene(1, gas);
        for chunk in [1, 2, 3_333, 6_664] {
            chunked.step_n(chunk).unwrap();
        }
        assert!(bits(&fused) == bits(&chunked), "gas = {gas}: chunks of step_n");
        // Batches of ~2 ms of wall time, stopped by the caller at its tenth question, then
        // run to the end.
        let mut checked = scene(2, gas);
        let mut asked = 0;
        let taken = checked
            .step_n_checked(steps, std::time::Duration::from_millis(2), || {
                asked += 1;
                asked < 10
            })
            .unwrap();
        assert!(
            asked == 10 && taken > 10 && taken < steps,
            "stopped after {taken} steps"
        );
        checked
            .step_n_checked(steps - taken, std::time::Duration::from_millis(2), || true)
            .unwrap();
        assert!(bits(&fused) == bits(&checked), "gas = {gas}: step_n_checked");
        if gas {
            let fields = |s: &Simulation| {
                let g = s.gas().unwrap();
                g.void_fraction
                    .iter()
                    .chain(g.pressure.iter())
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            };
            assert!(fields(&fused) == fields(&single), "gas fields");
        }
    }
}
