//! Tests of [`super`].

use super::*;
use crate::gas::grid::Boundary;
use crate::walls::motion::Motion;
use crate::walls::sdf::Shape;
use std::f64::consts::PI;

/// Brute-force volume of {φ_c + g·(x − c) > 0} over the unit cube by a fine midpoint rule.
fn brute(value: f64, g: Vec3, n: usize) -> f64 {
    let mut inside = 0usize;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) / n as f64 - Vec3::repeat(0.5);
                if value + g.dot(&x) > 0.0 {
                    inside += 1;
                }
            }
        }
    }
    inside as f64 / (n * n * n) as f64
}

/// The plane–cube volume agrees with brute force for general, axis-aligned and
/// nearly degenerate normals at many offsets (error of the n = 200 midpoint rule ≈ 1e-3).
#[test]
fn plane_cube_volume_matches_brute_force() {
    let normals = [
        Vec3::new(0.3, -0.5, 0.81),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.7, 0.7),
        Vec3::new(1e-9, 0.4, -0.9),
        Vec3::new(1.0, 1.0, 1.0),
        Vec3::new(0.2, 0.9, 0.9),
    ];
    let mut worst: f64 = 0.0;
    for g in normals {
        let g = g.normalize();
        for s in -10..=10 {
            let value = s as f64 * 0.09;
            let exact = cube_solid_fraction(value, g, 1.0);
            worst = worst.max((exact - brute(value, g, 200)).abs());
            // Complement symmetry.
            let other = cube_solid_fraction(-value, -g, 1.0);
            assert!((exact + other - 1.0).abs() < 1e-12);
        }
    }
    assert!(worst < 4e-3, "{worst}");
    // Continuity across the case boundaries of a skewed normal.
    let g = Vec3::new(0.1, 0.3, 0.6);
    let mut last = 0.0;
    for s in 0..=2000 {
        let v = -0.5 + s as f64 * 0.0005;
        let f = cube_solid_fraction(v, g, 1.0);
        assert!(f >= last - 1e-15 && f - last < 2e-3, "jump at {v}: {last} -> {f}");
        last = f;
    }
}

fn grid(n: usize, h: f64, origin: [f64; 3]) -> Grid {
    Grid::new([n; 3], h, origin, [Boundary::wall(); 6]).unwrap()
}

/// Σ α V of the cells against the exact volume of a sphere and of a rotated box at
/// sub-cell offsets, for 0, 1 and 2 subdivisions.
#[test]
fn solid_volume_of_sphere_and_box_converges() {
    let h = 1.0 / 16.0;
    let g = grid(24, h, [-0.75; 3]);
    let radius: f64 = 0.37;
    let sphere_volume = 4.0 / 3.0 * PI * radius.powi(3);
    let half = Vec3::new(0.31, 0.22, 0.17);
    let box_volume = 8.0 * half.x * half.y * half.z;
    let rotation =
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(Vec3::new(1.0, 2.0, 3.0)), 0.6);
    let mut report = Vec::new();
    for subdivisions in 0..3 {
        let mut worst_sphere: f64 = 0.0;
        let mut worst_box: f64 = 0.0;
        for offset in [0.0, 0.25, 0.5, 0.13] {
            let d = Vec3::repeat(offset * h);
            let sphere = Wall::new(Shape::Sphere { radius }.transformed(Default::default(), d), 0);
            let cube = Wall::new(Shape::Box { half_extents: half }.transformed(rotation, d), 0);
            for (wall, exact, worst) in [
                (sphere, sphere_volume, &mut worst_sphere),
                (cube, box_volume, &mut worst_box),
            ] {
                let ibm = ImmersedBoundary::new(&g, vec![wall], Forcing::VolumeFraction, subdivisions, 0.0).unwrap();
                let v: f64 = ibm.cell_solid().iter().sum::<f64>() * h * h * h;
                *worst = worst.max((v / exact - 1.0).abs());
            }
        }
        report.push((subdivisions, worst_sphere, worst_box));
    }
    println!("solid volume relative errors (subdivisions, sphere, rotated box): {report:?}");
    // Measured: sphere (R = 5.9 h) 0.74 %, 0.18 %, 0.045 %; rotated box 1.9 %, 0.43 %,
    // 0.11 %: second order in the leaf size (each subdivision divides the error by 4).
    assert!(
        report[0].1 < 1e-2 && report[1].1 < 2.5e-3 && report[2].1 < 7e-4,
        "{report:?}"
    );
    assert!(
        report[0].2 < 2.5e-2 && report[1].2 < 6e-3 && report[2].2 < 1.6e-3,
        "{report:?}"
    );
    for w in report.windows(2) {
        assert!(
            w[0].1 / w[1].1 > 3.5 && w[0].2 / w[1].2 > 3.5,
            "order below 2: {report:?}"
        );
    }
}

/// A moving wall's α follows it, and the static values come back where it has left.
#[test]
fn moving_wall_updates_and_restores() {
    let h = 0.1;
    let g = grid(10, h, [0.0; 3]);
    let floor = Wall::plane([0.0, 0.0, 0.2], [0.0, 0.0, 1.0], 0).unwrap();
    let ball = Wall::new(
        Shape::Sphere { radius: 0.15 }.transformed(Default::default(), Vec3::new(0.3, 0.55, 0.65)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(1.0, 0.0, 0.0),
        start: 0.0,
        stop: f64::INFINITY,
    });
    let mut ibm = ImmersedBoundary::new(&g, vec![floor.clone(), ball], Forcing::Interpolated, 2, 0.0).unwrap();
    let volume = |ibm: &ImmersedBoundary| ibm.cell_solid().iter().sum::<f64>() * h * h * h;
    let floor_only = ImmersedBoundary::new(&g, vec![floor], Forcing::Interpolated, 2, 0.0).unwrap();
    let sphere = 4.0 / 3.0 * PI * 0.15f64.powi(3);
    for t in [0.0, 0.2, 0.4] {
        ibm.update(t);
        let v = volume(&ibm) - volume(&floor_only);
        // R = 1.5 h: two subdivisions give the volume within 1 %.
        assert!((v / sphere - 1.0).abs() < 1e-2, "t = {t}: {v} vs {sphere}");
        // Face velocity of the ball where it is solid, zero in the floor.
        let c = g.face(0, 3 + (t / h).round() as usize, 5, 6);
        assert_eq!(ibm.solid[0][c], 1.0);
        assert_eq!(ibm.wall_velocity[0][c], 1.0);
        assert_eq!(ibm.owner[0][c], 1);
    }
    // Where the ball was at t = 0, only the floor remains; once it has left the box, the
    // static values are back everywhere.
    assert_eq!(ibm.cell_solid()[g.cell(3, 5, 6)], 0.0);
    ibm.update(2.0);
    assert_eq!(ibm.solid, floor_only.solid);
    assert!(ibm.wall_velocity.iter().all(|u| u.iter().all(|&v| v == 0.0)));
}

/// Cells wholly inside a wall are excluded; a scene whose walls stay outside the box
/// needs no immersed boundary.
#[test]
fn excluded_cells_and_no_ibm_when_walls_are_outside() {
    let g = grid(8, 0.1, [0.0; 3]);
    let floor = Wall::plane([0.0, 0.0, 0.32], [0.0, 0.0, 1.0], 0).unwrap();
    let ibm = ImmersedBoundary::new(&g, vec![floor.clone()], Forcing::VolumeFraction, 1, 0.0).unwrap();
    // Cells k = 0, 1, 2 are solid; the face at z = 0.3 is 70 % solid (its control volume
    // straddles the plane), so with volume fractions k = 0, 1 are excluded...
    assert_eq!(ibm.excluded_count(), 2 * 64);
    assert!((ibm.solid[2][g.face(2, 4, 4, 3)] - 0.7).abs() < 1e-12);
    // ...and with interpolation, which takes a face whose centre is in the wall as solid,
    // k = 2 as well; the faces at z = 0.35 are the forced first gas faces, 0.03 from the
    // wall: weight h/(d + h).
    let ibm = ImmersedBoundary::new(&g, vec![floor], Forcing::Interpolated, 1, 0.0).unwrap();
    assert_eq!(ibm.excluded_count(), 3 * 64);
    let FaceRole::Forced { partner, wall_weight } = ibm.role[0][g.face(0, 4, 4, 3)] else {
        panic!("{:?}", ibm.role[0][g.face(0, 4, 4, 3)]);
    };
    assert_eq!(partner as usize, g.face(0, 4, 4, 4));
    assert!((wall_weight - 0.1 / 0.13).abs() < 1e-12);
    let outside = Wall::plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0).unwrap();
    assert!(ImmersedBoundary::new(&g, vec![outside], Forcing::Interpolated, 1, 0.0).is_none());
}
