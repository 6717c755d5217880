//! W — SDF walls (docs/verification.md): impacts on curved walls, rest on a curved wall, an SDF
//! incline, concave corners, a shaken closed container, a descending punch, thin walls,
//! moving walls caught by the neighbour lists, wall loads and refusals.

mod common;
use common::*;
use demcfd_core::walls::PlacedWall;
use demcfd_core::{Motion, PairLaw, SampledField, Shape, Simulation, TimeStep, Vec3, Wall};
use nalgebra::{Rotation3, UnitQuaternion};

const G: f64 = 9.81;

fn moved(shape: Shape, rotation: UnitQuaternion<f64>, t: [f64; 3]) -> Shape {
    shape.transformed(rotation, Vec3::from(t))
}

fn complement(shape: Shape) -> Shape {
    Shape::Complement(Box::new(shape))
}

/// Overlap r + φ of particle 0 with wall `w` \[m\].
fn wall_overlap(sim: &Simulation, w: usize) -> f64 {
    let x = Vec3::from(state(sim, 0).0);
    let placed = PlacedWall::new(&sim.walls()[w], sim.wall_poses()[w]);
    R + placed.evaluate(&x).value
}

/// Restitution of a radial impact at speed 0.2 m/s along `direction` from `start` on wall 0,
/// with the contact beginning at `phase` of a step.
fn curved_impact(
    wall: Shape,
    start: Vec3,
    direction: Vec3,
    restitution: f64,
    steps_per_contact: f64,
    phase: f64,
) -> f64 {
    let law = PairLaw::new(&material(restitution, 0.3).contact);
    let dt = law.contact_time(seed_mass()) / steps_per_contact;
    let v0 = 0.2;
    // Distance to the surface along the direction (radial, so φ changes at unit rate).
    let probe = Wall::new(wall.clone(), 0);
    let gap = -(PlacedWall::at(&probe, 0.0).evaluate(&start).value + R);
    let lead = gap - (2.0 + phase) * v0 * dt;
    let x0 = start + direction * lead;
    let cfg = config(material(restitution, 0.3), vec![probe], [0.0; 3], TimeStep::Fixed(dt));
    let v = direction * v0;
    let mut sim = Simulation::new(&input(&[x0.into()], &[v.into()]), cfg).unwrap();
    let mut touched = false;
    loop {
        sim.step().unwrap();
        let o = wall_overlap(&sim, 0);
        touched |= o > 0.0;
        if touched && o < -2.0 * v0 * dt {
            break;
        }
        assert!(sim.steps() < 100_000);
    }
    let v_out = Vec3::from(state(&sim, 0).1);
    v_out.norm() / v0
}

/// D1 inside a spherical container and against the curved wall of the D-shaped half-cylinder
/// container of the die-filling scene: the overlap changes exactly as for a plane along a
/// radius, so e meets the plane's bound (1e-3 at t_c/50 for e = 0.9, t_c/100 for e = 0.5).
#[test]
fn d1_against_curved_walls() {
    let r_sphere = 2e-3;
    let inside_sphere = complement(Shape::Sphere { radius: r_sphere });
    let container = complement(Shape::half_cylinder(20e-3, f64::INFINITY));
    let dir = Vec3::new(0.6, 0.8, 0.0);
    let cases = [
        ("sphere", inside_sphere, Vec3::zeros(), Vec3::new(1.0, 2.0, 2.0) / 3.0),
        ("half-cylinder arc", container.clone(), dir * 10e-3, dir),
        (
            "half-cylinder flat side",
            container,
            Vec3::new(3e-3, 5e-3, 0.0),
            -Vec3::y(),
        ),
    ];
    for (name, shape, start, direction) in cases {
        for (e, steps, bound) in [(0.9, 50.0, 1e-3), (0.5, 100.0, 1e-3)] {
            let worst = [0.1, 0.5, 0.9]
                .iter()
                .map(|&phase| (curved_impact(shape.clone(), start, direction, e, steps, phase) / e - 1.0).abs())
                .fold(0.0, f64::max);
            println!("{name}: e = {e} at t_c/{steps}: worst relative error {worst:.2e}");
            assert!(worst < bound, "{name}, e = {e}: {worst:.3e}");
        }
    }
}

/// Rest on the curved wall of a horizontal 40 mm half-cylinder trough (the lower half of a
/// pipe: outside the cylinder and below its axis), held at angle θ from the bottom by a
/// frictionless radial plane. Force balance with the plane (normal t(θ)) and the curved wall
/// (normal along the radius at the centre's angle θ' = θ + atan(r/ρ)) gives
/// δ = m g cos θ / (k cos(θ' − θ)): the m g cos θ / k of a particle at θ, corrected by 2e-5
/// for the wedge.
#[test]
fn rest_overlap_on_half_cylinder_at_three_angles() {
    let radius = 20e-3;
    let axis_along_x = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_2);
    let trough = Shape::Intersection(vec![
        complement(Shape::cylinder(radius, 0.05).transformed(axis_along_x, Vec3::zeros())),
        Shape::HalfSpace {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        },
    ]);
    let m = seed_mass();
    for theta_deg in [10.0f64, 30.0, 60.0] {
        let th = theta_deg.to_radians();
        let down = Vec3::new(0.0, th.sin(), -th.cos()); // from the axis to the wall at θ
        let tangent = Vec3::new(0.0, th.cos(), th.sin()); // towards larger angles
        let stop = Wall::plane([0.0; 3], tangent.into(), 0).unwrap();
        let a = ((radius - R).powi(2) - R * R).sqrt();
        let x0 = down * a + tangent * R;
        let mut mat = material(0.3, 0.0);
        mat.contact.friction = 0.0;
        let cfg = config(
            mat,
            vec![Wall::new(trough.clone(), 0), stop],
            [0.0, 0.0, -G],
            seed_dt(0.05),
        );
        let mut sim = Simulation::new(&input(&[x0.into()], &[[0.0; 3]]), cfg).unwrap();
        sim.step_n((0.01 / sim.time_step()) as u64).unwrap();
        let x = Vec3::from(state(&sim, 0).0);
        let theta_centre = x.y.atan2(-x.z);
        let want = m * G * th.cos() / (50.0 * (theta_centre - th).cos());
        let got = wall_overlap(&sim, 0);
        println!("θ = {theta_deg}°: overlap {got:.5e} m, m g cos θ'/k = {want:.5e} m");
        assert!((got / want - 1.0).abs() < 1e-3, "θ = {theta_deg}: {got:e} vs {want:e}");
    }
}

fn seed_dt(fraction: f64) -> TimeStep {
    TimeStep::FractionOfContactTime(fraction)
}

/// D5 on an SDF incline: the top face of a rotated box. Rolling without slip at 30°
/// (a = 5/7 g sin θ), sliding at 60° (a = g (sin θ − μ cos θ)).
#[test]
fn d5_on_a_rotated_box() {
    for (theta_deg, exact) in [
        (30.0f64, 5.0 / 7.0 * G * 0.5),
        (60.0, G * (60f64.to_radians().sin() - 0.3 * 0.5)),
    ] {
        let th = theta_deg.to_radians();
        let tilt = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), -th);
        // A 20 mm slab whose top face passes through the origin, tilted so that +x goes down.
        let slab = moved(
            Shape::Box {
                half_extents: Vec3::new(0.05, 0.01, 0.01),
            },
            tilt,
            (tilt * Vec3::new(0.0, 0.0, -0.01)).into(),
        );
        let normal = tilt * Vec3::z();
        let rest = R - seed_mass() * G * th.cos() / 50.0;
        let cfg = config(
            material(0.9, 0.3),
            vec![Wall::new(slab, 0)],
            [0.0, 0.0, -G],
            seed_dt(0.05),
        );
        let mut sim = Simulation::new(&input(&[(normal * rest).into()], &[[0.0; 3]]), cfg).unwrap();
        let down_slope = -(tilt * Vec3::x());
        let along = |s: &Simulation| Vec3::from(state(s, 0).1).dot(&down_slope);
        sim.step_n((0.005 / sim.time_step()) as u64).unwrap();
        let (t1, v1) = (sim.time(), along(&sim));
        sim.step_n((0.025 / sim.time_step()) as u64).unwrap();
        let a = (along(&sim) - v1) / (sim.time() - t1);
        println!("{theta_deg}°: a = {a:.4} m/s² (exact {exact:.4})");
        assert!((a / exact - 1.0).abs() < 0.01);
    }
}

/// A concave corner never returns more energy than e allows: a particle thrown at 1 m/s along
/// the diagonal into the corner of a box cavity (one CSG wall) and into the edge where a die
/// wall meets the punch face (two walls) leaves with kinetic + rotational energy <= e² of what
/// it had; elastic and frictionless, the two-wall edge returns all of it.
#[test]
fn concave_corner_gives_no_energy_gain() {
    let cavity = Shape::Box {
        half_extents: Vec3::repeat(1e-3),
    };
    let die_wall = complement(Shape::prism(
        vec![
            nalgebra::Vector2::new(-1e-3, -1e-3),
            nalgebra::Vector2::new(1e-3, -1e-3),
            nalgebra::Vector2::new(1e-3, 1e-3),
            nalgebra::Vector2::new(-1e-3, 1e-3),
        ],
        f64::INFINITY,
    ));
    let punch = moved(
        Shape::Box {
            half_extents: Vec3::new(1e-3, 1e-3, 5e-3),
        },
        UnitQuaternion::identity(),
        [0.0, 0.0, -6e-3],
    );
    let scenes = [
        (
            "box-cavity corner",
            vec![Wall::new(complement(cavity), 0)],
            Vec3::new(-1.0, -1.0, -1.0),
        ),
        (
            "die wall and punch face",
            vec![Wall::new(die_wall, 0), Wall::new(punch, 0)],
            Vec3::new(-1.0, 0.0, -1.0),
        ),
    ];
    for (e, mu) in [(1.0, 0.0), (1.0, 0.3), (0.9, 0.3)] {
        for (name, walls, dir) in scenes.clone() {
            let walls_are_separate = walls.len() > 1;
            let dir = dir.normalize();
            let v0 = 1.0;
            let cfg = config(material(e, mu), walls, [0.0; 3], seed_dt(0.05));
            let x0 = -dir * 0.5e-3;
            let mut sim = Simulation::new(&input(&[x0.into()], &[(dir * v0).into()]), cfg).unwrap();
            let e_in = sim.diagnostics().total_energy();
            let mut max_total: f64 = 0.0;
            for _ in 0..4000 {
                sim.step().unwrap();
                max_total = max_total.max(sim.diagnostics().total_energy());
            }
            let d = sim.diagnostics();
            assert_eq!(d.wall_contacts, 0, "{name}: still in contact");
            let out = d.kinetic_energy + d.rotational_energy;
            println!(
                "{name}, e = {e}, μ = {mu}: E_out/E_in = {:.6}, max total/E_in = {:.6}",
                out / e_in,
                max_total / e_in
            );
            assert!(out <= e * e * e_in * (1.0 + 1e-3), "{name}: {out:e} > e² {e_in:e}");
            if walls_are_separate {
                // Two walls give two contacts, each conservative: energy is kept to velocity
                // Verlet's in-contact swing, (ω Δt)²/4 = 0.6 % at Δt = t_c/20.
                assert!(max_total <= e_in * 1.01, "{name}: energy rose to {max_total:e}");
            } else {
                // One CSG wall gives the nearest face only (φ = max over the faces' fields): along
                // the exact diagonal the nearest face switches every step, and velocity Verlet
                // on that kink lets the measured energy swing by a few per cent during contact
                // (2.7 % at 1 m/s), returning less than it took.
                assert!(max_total <= e_in * 1.05, "{name}: energy rose to {max_total:e}");
            }
            if e == 1.0 && mu == 0.0 && walls_are_separate {
                // Elastic and frictionless: the corner returns all of it (to the integration error).
                assert!(
                    (out / e_in - 1.0).abs() < 1e-3,
                    "{name}: elastic corner keeps {:.5}",
                    out / e_in
                );
            }
        }
    }
}

/// A closed CSG container (the complement of a box merged with a sphere), shaken and turned by
/// keyframes for 10⁵ steps: no particle leaves, every centre stays in the open space.
#[test]
fn shaken_closed_container_loses_no_particle() {
    let cavity = Shape::Union(vec![
        Shape::Box {
            half_extents: Vec3::new(1.5e-3, 1.5e-3, 1.0e-3),
        },
        moved(
            Shape::Sphere { radius: 1.4e-3 },
            UnitQuaternion::identity(),
            [0.0, 0.0, 1.0e-3],
        ),
    ]);
    let times: Vec<f64> = (0..=40).map(|k| k as f64 * 0.005).collect();
    let translations = times
        .iter()
        .enumerate()
        .map(|(k, _)| {
            Vec3::new(
                if k % 2 == 1 { 0.4e-3 } else { 0.0 },
                0.0,
                if k % 4 == 1 { 0.3e-3 } else { 0.0 },
            )
        })
        .collect();
    let rotations = times
        .iter()
        .map(|&t| UnitQuaternion::from_axis_angle(&Vec3::y_axis(), 0.6 * (60.0 * t).sin()))
        .collect();
    let shake = Motion::Keyframes {
        times,
        translations,
        rotations,
    };
    let wall = Wall::new(complement(cavity), 0).moving(shake);
    let mut positions = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..3 {
                positions.push([
                    (i as f64 - 2.0) * 0.55e-3,
                    (j as f64 - 2.0) * 0.55e-3,
                    (k as f64 - 1.0) * 0.55e-3,
                ]);
            }
        }
    }
    let n = positions.len();
    let cfg = config(material(0.9, 0.3), vec![wall], [0.0, 0.0, -G], seed_dt(0.05));
    let mut sim = Simulation::new(&input(&positions, &vec![[0.0; 3]; n]), cfg).unwrap();
    let mut worst: f64 = -1.0;
    for _ in 0..100 {
        sim.step_n(1000).unwrap();
        let placed = PlacedWall::new(&sim.walls()[0], sim.wall_poses()[0]);
        for x in &sim.particles().position {
            worst = worst.max(placed.evaluate(x).value);
        }
        assert_eq!(sim.diagnostics().particles_inside_walls, 0);
    }
    println!(
        "{} steps, {} particles: largest φ(x_p) = {worst:.3e} m (r = {R:e}), max overlap {:.3e} m",
        sim.steps(),
        n,
        sim.diagnostics().max_overlap
    );
    assert_eq!(sim.steps(), 100_000);
    assert!(worst < -0.5 * R, "a centre came within r/2 of the wall: φ = {worst:e}");
}

/// A particle resting on a punch that descends at 0.083 and 0.2 m/s follows it at the rest
/// overlap m g / k: the wall velocity enters the relative velocity (a dashpot on the absolute
/// velocity would press it in by η v / k ≈ 36 m g / k at 0.083 m/s).
#[test]
fn particle_follows_a_descending_punch() {
    let m = seed_mass();
    for speed in [0.083, 0.2] {
        let punch = Wall::new(
            moved(
                Shape::Box {
                    half_extents: Vec3::new(5e-3, 5e-3, 10e-3),
                },
                UnitQuaternion::identity(),
                [0.0, 0.0, -10e-3],
            ),
            0,
        )
        .moving(Motion::Linear {
            velocity: Vec3::new(0.0, 0.0, -speed),
            start: 0.0,
            stop: 0.1,
        });
        let rest = m * G / 50.0;
        let cfg = config(material(0.9, 0.3), vec![punch], [0.0, 0.0, -G], seed_dt(0.05));
        let mut sim = Simulation::new(&input(&[[0.0, 0.0, R - rest]], &[[0.0, 0.0, -speed]]), cfg).unwrap();
        sim.step_n((0.05 / sim.time_step()) as u64).unwrap();
        let v = state(&sim, 0).1[2];
        let overlap = wall_overlap(&sim, 0);
        let load = sim.wall_loads()[0].force.z;
        println!(
            "{speed} m/s: v = {v:.6} m/s, overlap/(m g/k) = {:.5}, load/(m g) = {:.5}",
            overlap / rest,
            -load / (m * G)
        );
        assert!((v / -speed - 1.0).abs() < 1e-6);
        assert!((overlap / rest - 1.0).abs() < 1e-3);
        assert!((-load / (m * G) - 1.0).abs() < 1e-3);
        assert!(sim.diagnostics().wall_contacts == 1);
    }
}

/// Impacts at 1 m/s on a plate as thin as one particle diameter never pass through it, at any
/// angle and offset (the largest overlap at 1 m/s is v sqrt(m/k) ≈ 0.13 r).
#[test]
fn fast_impacts_never_pass_a_thin_wall() {
    let plate = Shape::Box {
        half_extents: Vec3::new(3e-3, 3e-3, R),
    };
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for k in 0..12 {
        let a = k as f64 * 0.5;
        let dir = Vec3::new(0.5 * a.cos(), 0.5 * a.sin(), if k % 2 == 0 { -1.0 } else { 1.0 }).normalize();
        let side = -dir.z.signum();
        positions.push([
            (k % 4) as f64 * 0.6e-3 - 1e-3,
            (k / 4) as f64 * 0.6e-3 - 0.6e-3,
            side * 4.0 * R,
        ]);
        velocities.push((dir * 1.0).into());
    }
    let cfg = config(material(0.9, 0.3), vec![Wall::new(plate, 0)], [0.0; 3], seed_dt(0.05));
    let mut sim = Simulation::new(&input(&positions, &velocities), cfg).unwrap();
    let mut max_overlap: f64 = 0.0;
    for _ in 0..200 {
        sim.step_n(10).unwrap();
        max_overlap = max_overlap.max(sim.diagnostics().max_overlap);
    }
    for (id, x0) in positions.iter().enumerate() {
        let (x, v, _) = state(&sim, id as u32);
        assert_eq!(x[2].signum(), x0[2].signum(), "particle {id} passed through");
        assert_eq!(v[2].signum(), x0[2].signum(), "particle {id} did not rebound");
    }
    println!("largest overlap {:.3} r", max_overlap / R);
    assert!(max_overlap < 0.2 * R);
}

/// A wall that moves onto a resting particle from beyond the skin is caught by the rebuild
/// criterion (particle travel + wall travel > skin): the particle is struck and leaves at
/// (1 + e) times the wall speed.
#[test]
fn moving_wall_from_beyond_the_skin_strikes_the_particle() {
    let speed = 0.5;
    let floor = Wall::plane([0.0, 0.0, -2e-3], [0.0, 0.0, 1.0], 0)
        .unwrap()
        .moving(Motion::Linear {
            velocity: Vec3::new(0.0, 0.0, speed),
            start: 0.0,
            stop: 1.0,
        });
    let cfg = config(material(0.9, 0.3), vec![floor], [0.0; 3], seed_dt(0.02));
    let mut sim = Simulation::new(&input(&[[0.0; 3]], &[[0.0; 3]]), cfg).unwrap();
    sim.step_n((5e-3 / sim.time_step()) as u64).unwrap();
    let v = state(&sim, 0).1[2];
    println!("particle leaves at {v:.5} m/s ({:.5} × wall speed)", v / speed);
    assert!((v / speed - 1.9).abs() < 2e-3);
}

/// Loads on the walls: a settled heap in a box carries its whole weight into the walls, and
/// the loads are the same bits on 1 and 2 threads.
#[test]
fn wall_loads_sum_to_the_weight_and_are_deterministic() {
    let run = |threads: usize| {
        let mut positions = Vec::new();
        for i in 0..6 {
            for j in 0..6 {
                for k in 0..3 {
                    positions.push([
                        (i as f64 + 0.5) * 0.3e-3,
                        (j as f64 + 0.5) * 0.3e-3,
                        (k as f64 + 0.5) * 0.3e-3,
                    ]);
                }
            }
        }
        let n = positions.len();
        let mut cfg = config(
            material(0.3, 0.3),
            demcfd_core::walls::open_box(1.8e-3, 1.8e-3, 0),
            [0.0, 0.0, -G],
            seed_dt(0.05),
        );
        cfg.threads = Some(threads);
        let mut sim = Simulation::new(&input(&positions, &vec![[0.0; 3]; n]), cfg).unwrap();
        sim.step_n(40_000).unwrap();
        (sim.wall_loads().to_vec(), n)
    };
    let (one, n) = run(1);
    let (two, _) = run(2);
    assert_eq!(one, two, "wall loads differ between 1 and 2 threads");
    let total: Vec3 = one.iter().map(|l| l.force).sum();
    let weight = n as f64 * seed_mass() * G;
    println!("Σ wall forces {total:?}, weight {weight:e} N");
    assert!((-total.z / weight - 1.0).abs() < 1e-3);
    assert!(total.x.abs() < 1e-6 * weight && total.y.abs() < 1e-6 * weight);
}

/// Bad walls are refused with the field named: degenerate shapes, motions that end before
/// they start, sampled fields coarser than the particles.
#[test]
fn bad_walls_are_refused() {
    let build = |wall: Wall| {
        let cfg = config(
            material(0.9, 0.3),
            vec![Wall::plane([0.0; 3], [0.0, 0.0, 1.0], 0).unwrap(), wall],
            [0.0; 3],
            seed_dt(0.05),
        );
        Simulation::new(&input(&[[0.0, 0.0, 1e-3]], &[[0.0; 3]]), cfg)
            .unwrap_err()
            .to_string()
    };
    let e = build(Wall::new(Shape::Sphere { radius: 0.0 }, 0));
    assert!(e.contains("walls[1].shape.radius"), "{e}");
    let e = build(Wall::new(Shape::cylinder(1e-3, f64::NAN), 0));
    assert!(e.contains("walls[1].shape.length"), "{e}");
    let e = build(Wall::new(Shape::Sphere { radius: 1e-3 }, 0).moving(Motion::Linear {
        velocity: Vec3::z(),
        start: 0.2,
        stop: 0.1,
    }));
    assert!(e.contains("walls[1].motion.stop"), "{e}");
    let coarse = SampledField::from_function(Vec3::repeat(-5e-3), 1e-3, [11; 3], |x| 1e-3 - x.norm());
    let e = build(Wall::new(Shape::Sampled(coarse), 0));
    assert!(e.contains("walls[1].shape.spacing") && e.contains("diameter"), "{e}");
    let rot = Rotation3::from_axis_angle(&Vec3::z_axis(), 0.1);
    let e = build(Wall::new(
        Shape::Transform {
            shape: Box::new(Shape::Box {
                half_extents: Vec3::new(1.0, -1.0, 1.0),
            }),
            rotation: UnitQuaternion::from_rotation_matrix(&rot),
            translation: Vec3::zeros(),
        },
        0,
    ));
    assert!(e.contains("walls[1].shape.size[1]"), "{e}");
}
