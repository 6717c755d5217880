//! A CSG wall gives a particle one contact per face within reach: at rest in the concave edges
//! and corners of one-wall containers (frictionless, tilted gravity) the overlaps are the
//! closed-form m g_n / k of each face, as with the faces given as separate walls; a particle
//! bouncing in a concave edge gains no energy.

mod common;
use common::*;
use demcfd_core::walls::sdf::Shape;
use demcfd_core::{Simulation, TimeStep, Vec3, Wall};

const G: f64 = 9.81;

/// The settled position of one frictionless seed particle started at `start` under gravity
/// `gravity` among `walls` (e = 0.9: the oscillation decays by 1e-9 in the 20,000 steps).
fn rest(walls: Vec<Wall>, start: [f64; 3], gravity: [f64; 3]) -> Vec3 {
    let cfg = config(
        material(0.9, 0.0),
        walls,
        gravity,
        TimeStep::FractionOfContactTime(0.05),
    );
    let mut sim = Simulation::new(&input(&[start], &[[0.0; 3]]), cfg).unwrap();
    sim.step_n(20_000).unwrap();
    let (x, v, _) = state(&sim, 0);
    assert!(Vec3::from(v).norm() < 1e-12, "not at rest: {v:?}");
    Vec3::from(x)
}

fn floor() -> Shape {
    Shape::HalfSpace {
        point: Vec3::zeros(),
        normal: Vec3::z(),
    }
}

fn cavity(radius: f64) -> Shape {
    Shape::half_cylinder(radius, f64::INFINITY)
}

/// The edge between the floor and the curved wall of the D-shaped container
/// `~HalfCylinder | HalfSpace` as one wall, gravity tilted 30° towards the curved wall.
#[test]
fn sphere_rests_in_the_floor_and_curved_wall_edge_of_one_wall() {
    let big = 0.02;
    let theta = 30f64.to_radians();
    let gravity = [0.0, G * theta.sin(), -G * theta.cos()];
    let start = [0.0, big - R, R];
    let one = Wall::new(Shape::Union(vec![Shape::Complement(Box::new(cavity(big))), floor()]), 0);
    assert_eq!(one.faces().len(), 3, "the curved wall, the flat wall and the floor");
    let x = rest(vec![one], start, gravity);
    let (m, k) = (seed_mass(), 50.0);
    let floor_overlap = R - x.z;
    let wall_overlap = R + (x.x.hypot(x.y) - big);
    println!(
        "floor {floor_overlap:.6e} (exact {:.6e}), wall {wall_overlap:.6e} (exact {:.6e})",
        m * G * theta.cos() / k,
        m * G * theta.sin() / k
    );
    assert!((floor_overlap / (m * G * theta.cos() / k) - 1.0).abs() < 1e-6);
    assert!((wall_overlap / (m * G * theta.sin() / k) - 1.0).abs() < 1e-6);
    // The same faces as two walls.
    let two = vec![
        Wall::new(Shape::Complement(Box::new(cavity(big))), 0),
        Wall::new(floor(), 0),
    ];
    let y = rest(two, start, gravity);
    assert!((x - y).norm() < 1e-9 * R, "one wall {x:?}, two walls {y:?}");
}

/// A corner of a box cavity: three faces, gravity into the corner.
#[test]
fn sphere_rests_in_a_box_corner_on_three_faces() {
    let h = 10.0 * R;
    let cavity = Shape::Box {
        half_extents: Vec3::new(h, h, h),
    };
    let wall = Wall::new(Shape::Complement(Box::new(cavity)), 0);
    assert_eq!(wall.faces().len(), 6);
    let g = Vec3::new(-0.3, -0.5, -0.81).normalize() * G;
    let x = rest(vec![wall], [-h + R, -h + R, -h + R], g.into());
    let (m, k) = (seed_mass(), 50.0);
    for a in 0..3 {
        let overlap = R - (x[a] + h);
        let exact = m * -g[a] / k;
        assert!(
            (overlap / exact - 1.0).abs() < 1e-6,
            "axis {a}: {overlap:.6e} vs {exact:.6e}"
        );
    }
}

/// An inner corner of the die of the die-filling container, ((~cavity | floor) − hole): a
/// particle pushed into the corner of two die walls below the floor.
#[test]
fn sphere_rests_in_the_inner_corner_of_the_die() {
    let (big, w, dy) = (0.02, 40.0 * R, 0.005);
    let hole = Shape::Box {
        half_extents: Vec3::new(w / 2.0, w / 2.0, 0.05),
    }
    .transformed(nalgebra::UnitQuaternion::identity(), Vec3::new(0.0, dy, 0.0));
    let container = Shape::Union(vec![Shape::Complement(Box::new(cavity(big))), floor()]).difference(hole);
    let wall = Wall::new(container, 0);
    let g = Vec3::new(0.6, 0.8, 0.0) * G;
    let start = [w / 2.0 - R, dy + w / 2.0 - R, -20.0 * R];
    let x = rest(vec![wall], start, g.into());
    let (m, k) = (seed_mass(), 50.0);
    let ox = R + x.x - w / 2.0;
    let oy = R + (x.y - dy) - w / 2.0;
    assert!((ox / (m * g.x / k) - 1.0).abs() < 1e-6, "{ox:.6e}");
    assert!((oy / (m * g.y / k) - 1.0).abs() < 1e-6, "{oy:.6e}");
    assert!((x.z - start[2]).abs() < 1e-12, "no vertical force");
}

/// Released at zero overlap in the floor/curved-wall edge with e = 1, μ = 0 and gravity tilted
/// into the edge, a particle oscillates on both faces at once; energy conservation bounds each
/// overlap by twice its static value (to the integrator's O(Δt²)): a single contact that
/// switches faces would pump energy in.
#[test]
fn no_energy_is_gained_in_a_concave_edge() {
    let big = 0.02;
    let theta = 30f64.to_radians();
    let gravity = [0.0, G * theta.sin(), -G * theta.cos()];
    let one = Wall::new(Shape::Union(vec![Shape::Complement(Box::new(cavity(big))), floor()]), 0);
    let cfg = config(
        material(1.0, 0.0),
        vec![one],
        gravity,
        TimeStep::FractionOfContactTime(0.02),
    );
    let mut sim = Simulation::new(&input(&[[0.0, big - R, R]], &[[0.0; 3]]), cfg).unwrap();
    let (m, k) = (seed_mass(), 50.0);
    let (floor_static, wall_static) = (m * G * theta.cos() / k, m * G * theta.sin() / k);
    let (mut floor_max, mut wall_max, mut both) = (0.0f64, 0.0f64, 0);
    for _ in 0..20_000 {
        sim.step_n(1).unwrap();
        let (x, _, _) = state(&sim, 0);
        floor_max = floor_max.max(R - x[2]);
        wall_max = wall_max.max(R + x[0].hypot(x[1]) - big);
        both += usize::from(sim.diagnostics().wall_contacts == 2);
    }
    println!(
        "largest overlaps / static: floor {:.5}, wall {:.5}; both faces in {both} of 20000 steps",
        floor_max / floor_static,
        wall_max / wall_static
    );
    assert!(floor_max <= 2.0 * floor_static * 1.01 && wall_max <= 2.0 * wall_static * 1.01);
    assert!(both > 19_000);
}

/// Flowing and with friction: 1,200 particles poured into a corner of a box cavity built as
/// one CSG wall (concave edges and corners on every side) give the same bits on 1 and 2
/// threads (the particles in the edges and corners touching several faces).
#[test]
fn pour_into_a_one_wall_box_is_thread_count_independent() {
    let h = 8.0 * R;
    let cavity = Shape::Box {
        half_extents: Vec3::new(h, h, 200.0 * R),
    };
    let run = |threads: usize| {
        let wall = Wall::new(
            Shape::Union(vec![Shape::Complement(Box::new(cavity.clone())), floor()]),
            0,
        );
        let mut cfg = config(
            material(0.9, 0.3),
            vec![wall],
            [0.0, 0.0, -G],
            TimeStep::FractionOfContactTime(0.05),
        );
        cfg.threads = Some(threads);
        let (mut positions, mut velocities) = (Vec::new(), Vec::new());
        for k in 0..1200 {
            let (i, j, l) = (k % 6, (k / 6) % 6, k / 36);
            positions.push([
                (i as f64 - 2.5) * 2.5 * R,
                (j as f64 - 2.5) * 2.5 * R,
                (l as f64 + 1.0) * 2.5 * R,
            ]);
            velocities.push([
                0.01 * ((k * 7) % 5) as f64 - 0.02,
                0.01 * ((k * 3) % 5) as f64 - 0.02,
                0.0,
            ]);
        }
        let mut sim = Simulation::new(&input(&positions, &velocities), cfg).unwrap();
        sim.step_n(12_000).unwrap();
        let faces_at_once = sim.diagnostics().wall_contacts;
        (
            sim.particles().position.clone(),
            sim.particles().velocity.clone(),
            faces_at_once,
        )
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert!(a.2 > 0);
    println!("wall contacts after 12,000 steps: {}", a.2);
}
