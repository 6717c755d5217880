//! A profiling harness (not the benchmark of record, which is benchmarks/dem_packed_bed.py):
//! pours N seed particles from a loose lattice into a walled box, lets them settle for a
//! number of steps, then times further steps and prints the cost per stage.
//!
//!     cargo run --release --example profile_bed -- 20000 30000 2000 2
//!     (particles, settle steps, timed steps, threads[, csg: the box as one CSG wall])
//!
//! The settled bed is cached in `target/profile_bed_{N}_{settle}.f64`; later runs with the
//! same arguments start from it (after 200 warm-up steps) instead of settling again.

use demcfd_core::walls::open_box;
use demcfd_core::{Material, ParticleInput, Simulation, SimulationConfig, Stage, TimeStep};
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .take(4)
        .map(|a| a.parse().expect("integer argument"))
        .collect();
    let (n, settle, timed, threads) = (args[0], args[1], args[2], args[3]);
    let d = 250e-6;
    let side = (n as f64 * std::f64::consts::PI / 6.0 * d * d * d / 0.6 / (12.0 * d)).sqrt();
    let spacing = 1.25 * d;
    let per_row = ((side - d) / spacing) as usize;
    let mut input = ParticleInput::default();
    let mut s = 1u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    'fill: for k in 0.. {
        for j in 0..per_row {
            for i in 0..per_row {
                if input.positions.len() == n {
                    break 'fill;
                }
                let mut c = |m: usize| (m as f64 + 0.5) * spacing + 0.2 * d * rnd();
                input.positions.push([c(i), c(j), c(k)]);
                input.velocities.push([0.02 * rnd(), 0.02 * rnd(), 0.02 * rnd()]);
                input.radii.push(d / 2.0);
            }
        }
    }
    // A fifth argument `csg`: the same box as one CSG wall, the complement of a tall box
    // cavity joined with the floor (its concave edges and corners then need a contact per face).
    let walls = if std::env::args().nth(5).as_deref() == Some("csg") {
        use demcfd_core::{Shape, Vec3};
        let cavity = Shape::Box {
            half_extents: Vec3::new(side / 2.0, side / 2.0, 1.0),
        }
        .transformed(
            nalgebra::UnitQuaternion::identity(),
            Vec3::new(side / 2.0, side / 2.0, 0.0),
        );
        let floor = Shape::HalfSpace {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        };
        vec![demcfd_core::Wall::new(
            Shape::Union(vec![Shape::Complement(Box::new(cavity)), floor]),
            0,
        )]
    } else {
        open_box(side, side, 0)
    };
    let config = SimulationConfig {
        materials: vec![Material::seed()],
        walls,
        time_step: TimeStep::FractionOfContactTime(0.05),
        threads: Some(threads),
        ..Default::default()
    };
    // The settled bed is cached (positions and velocities, raw f64) so that repeated
    // profiling runs skip the settle; a restart from the cache starts without contact
    // histories, which the warm-up steps rebuild.
    let cache = std::path::PathBuf::from(format!("target/profile_bed_{n}_{settle}.f64"));
    if let Ok(bytes) = std::fs::read(&cache) {
        let v: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        input.positions = v[..3 * n].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        input.velocities = v[3 * n..].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    }
    let cached = cache.exists();
    let mut sim = Simulation::new(&input, config).unwrap();
    if cached {
        sim.step_n(200).unwrap();
    } else {
        sim.step_n(settle as u64).unwrap();
        let p = sim.particles();
        let order = p.slots_by_id();
        let mut bytes = Vec::new();
        for field in [&p.position, &p.velocity] {
            for &slot in &order {
                for c in field[slot].iter() {
                    bytes.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        let _ = std::fs::write(&cache, bytes);
    }

    let before = sim.timers().clone();
    let builds = sim.neighbors().builds;
    let t = Instant::now();
    sim.step_n(timed as u64).unwrap();
    let wall = t.elapsed().as_secs_f64();
    let rate = (n * timed) as f64 / wall;
    println!(
        "N = {n}, {threads} thread(s): {:.2} M particle-steps/s, {:.1} ns/particle-step, {:.2} pairs/particle, {} rebuilds in {timed} steps, {} contacts",
        rate / 1e6,
        1e9 / rate,
        sim.neighbors().pair_count() as f64 / n as f64,
        sim.neighbors().builds - builds,
        sim.diagnostics().pair_contacts
    );
    // A digest of the final state by particle id, so that two builds meant to give the same
    // bits can be compared.
    let p = sim.particles();
    let digest = p.slots_by_id().iter().fold(0u64, |h, &slot| {
        [p.position[slot], p.velocity[slot], p.angular_velocity[slot]]
            .iter()
            .flat_map(|v| v.iter())
            .fold(h, |h, c| (h ^ c.to_bits()).wrapping_mul(0x100000001b3))
    });
    println!("  state digest {digest:016x}");
    for stage in Stage::ALL {
        let dt = (sim.timers().elapsed[stage as usize] - before.elapsed[stage as usize]).as_secs_f64();
        println!(
            "  {:<20} {:8.3} s  {:6.1} ns/particle-step",
            stage.name(),
            dt,
            dt * 1e9 / (n * timed) as f64
        );
    }
}
