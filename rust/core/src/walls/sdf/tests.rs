//! Tests of [`super`].

use super::*;
use proptest::prelude::*;

/// `exceeds` and `falls_below` answer as the full evaluation does, on the CSG faces of a
/// die-filling container and its whole tree, at points and thresholds around them.
#[test]
fn threshold_queries_match_the_evaluation() {
    let cavity = Shape::Complement(Box::new(Shape::Transform {
        shape: Box::new(Shape::Box {
            half_extents: Vec3::new(0.01, 0.005, 0.02),
        }),
        rotation: nalgebra::UnitQuaternion::identity(),
        translation: Vec3::new(0.0, 0.005, 0.02),
    }));
    let floor = Shape::HalfSpace {
        point: Vec3::zeros(),
        normal: Vec3::new(0.0, 0.0, -1.0),
    };
    let hole = Shape::Transform {
        shape: Box::new(Shape::Box {
            half_extents: Vec3::new(0.002, 0.002, 0.01),
        }),
        rotation: nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        translation: Vec3::new(0.001, 0.004, -0.005),
    };
    let wall = Shape::Intersection(vec![
        Shape::Union(vec![cavity, floor]),
        Shape::Complement(Box::new(hole)),
    ]);
    let mut shapes = wall.contact_faces();
    assert!(shapes.len() > 6, "{} faces", shapes.len());
    shapes.push(wall);
    let mut k = 0u64;
    let mut next = || {
        k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (k >> 11) as f64 / (1u64 << 53) as f64
    };
    for s in &shapes {
        for _ in 0..2000 {
            let x = Vec3::new(0.024 * next() - 0.012, 0.014 * next() - 0.002, 0.03 * next() - 0.01);
            let v = s.evaluate(&x).value;
            for t in [v, v - 1e-4 * next(), v + 1e-4 * next(), -3e-4, 0.0, 2e-4] {
                assert_eq!(s.exceeds(&x, t), v > t, "{x:?} {t}");
                assert_eq!(s.falls_below(&x, t), v < t, "{x:?} {t}");
            }
        }
    }
    // The faces are the tree distributed (max and min are a distributive lattice): where a
    // face is within reach of a point, so is the whole wall, to the rounding of the
    // composed transforms (the faces' φ can be smaller inside the solid, where an exact
    // box's φ is the distance to its corner and its faces' the largest plane distance), so
    // the list build's whole-wall test (φ > −2 reach before the faces' φ > −reach) skips
    // no face within reach.
    let (wall, faces) = shapes.split_last().unwrap();
    for _ in 0..20000 {
        let x = Vec3::new(0.024 * next() - 0.012, 0.014 * next() - 0.002, 0.03 * next() - 0.01);
        let largest = faces.iter().map(|f| f.evaluate(&x).value).fold(f64::MIN, f64::max);
        let whole = wall.evaluate(&x).value;
        assert!(
            largest <= whole.max(0.0) + 1e-15,
            "{x:?}: faces {largest}, wall {whole}"
        );
        if whole < 0.0 {
            assert!((largest - whole).abs() <= 1e-15, "{x:?}: faces {largest}, wall {whole}");
        }
    }
}

fn check_gradient(s: &Shape, x: Vec3, tol: f64) {
    let e = s.evaluate(&x);
    let h = 1e-7;
    for a in 0..3 {
        let mut d = Vec3::zeros();
        d[a] = h;
        let fd = (s.evaluate(&(x + d)).value - s.evaluate(&(x - d)).value) / (2.0 * h);
        assert!(
            (fd - e.gradient[a]).abs() < tol,
            "{s:?} at {x:?}: ∂{a} {fd} vs {}",
            e.gradient[a]
        );
    }
}

#[test]
fn sphere_box_cylinder_closed_forms() {
    let s = Shape::Sphere { radius: 2.0 };
    let e = s.evaluate(&Vec3::new(3.0, 0.0, 4.0));
    assert_eq!(e.value, -3.0);
    assert!((e.gradient - Vec3::new(-0.6, 0.0, -0.8)).norm() < 1e-15);

    let b = Shape::Box {
        half_extents: Vec3::new(1.0, 2.0, 3.0),
    };
    assert_eq!(b.evaluate(&Vec3::new(0.5, 0.0, 0.0)).value, 0.5);
    assert_eq!(
        b.evaluate(&Vec3::new(0.5, 0.0, 0.0)).gradient,
        Vec3::new(-1.0, 0.0, 0.0)
    );
    // Outside a corner: distance to the corner (1, 2, 3).
    let e = b.evaluate(&Vec3::new(4.0, 6.0, 3.0));
    assert_eq!(e.value, -5.0);
    assert!((e.gradient - Vec3::new(-0.6, -0.8, 0.0)).norm() < 1e-15);

    let c = Shape::cylinder(1.0, 2.0);
    assert!((c.evaluate(&Vec3::new(3.0, 4.0, 0.0)).value + 4.0).abs() < 1e-15);
    assert_eq!(c.evaluate(&Vec3::new(0.0, 0.0, 1.5)).value, 0.5);
    assert_eq!(
        c.evaluate(&Vec3::new(0.0, 0.0, 1.5)).gradient,
        Vec3::new(0.0, 0.0, -1.0)
    );
    // Beyond the rim: distance to the circle edge at (1, 0, 2).
    assert!((c.evaluate(&Vec3::new(4.0, 0.0, 6.0)).value + 5.0).abs() < 1e-15);
    let inf = Shape::cylinder(1.0, f64::INFINITY);
    assert_eq!(inf.evaluate(&Vec3::new(0.0, 0.5, 1e9)).value, 0.5);
}

/// Points within 1e-150 m of a centre or an edge still give a unit gradient (no underflow
/// of |x|² in the normalisation).
#[test]
fn gradients_stay_unit_near_underflow() {
    let tiny = Vec3::new(0.0, 0.0, 3e-158);
    for s in [
        Shape::Sphere { radius: 1.0 },
        Shape::cylinder(1.0, 2.0),
        Shape::half_cylinder(1.0, 2.0),
    ] {
        let g = s.evaluate(&tiny).gradient;
        assert!((g.norm() - 1.0).abs() < 1e-15, "{s:?}: {g:?}");
    }
    let corner = Shape::Box {
        half_extents: Vec3::repeat(1.0),
    };
    let g = corner.evaluate(&Vec3::new(1.0 + 1e-160, 1.0 + 1e-160, 0.0)).gradient;
    assert!((g.norm() - 1.0).abs() < 1e-15, "{g:?}");
}

#[test]
fn half_cylinder_closed_forms() {
    let h = Shape::half_cylinder(2.0, 1.0);
    // Inside near the flat face: distance to y = 0.
    let e = h.evaluate(&Vec3::new(0.0, 0.3, 0.0));
    assert!((e.value - 0.3).abs() < 1e-15 && e.gradient == Vec3::new(0.0, 1.0, 0.0));
    // Inside near the arc.
    let e = h.evaluate(&Vec3::new(0.0, 1.9, 0.0));
    assert!((e.value - 0.1).abs() < 1e-15 && (e.gradient - Vec3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
    // Below the flat face, beyond the edge: distance to the edge line (2, 0, z).
    let e = h.evaluate(&Vec3::new(5.0, -4.0, 0.0));
    assert!((e.value + 5.0).abs() < 1e-15);
    // Below the flat face within |x| < R: distance to the face.
    assert!((h.evaluate(&Vec3::new(1.0, -0.5, 0.0)).value + 0.5).abs() < 1e-15);
    // Outside the arc.
    assert!((h.evaluate(&Vec3::new(0.0, 3.0, 0.0)).value + 1.0).abs() < 1e-15);
}

#[test]
fn prism_of_a_square_is_a_box() {
    let square = vec![
        Vec2::new(-1.0, -2.0),
        Vec2::new(1.0, -2.0),
        Vec2::new(1.0, 2.0),
        Vec2::new(-1.0, 2.0),
    ];
    let box_ = Shape::Box {
        half_extents: Vec3::new(1.0, 2.0, 3.0),
    };
    for reversed in [false, true] {
        let mut v = square.clone();
        if reversed {
            v.reverse();
        }
        let p = Shape::prism(v, 3.0);
        for x in [
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(5.0, 1.0, -7.0),
            Vec3::new(-0.9, 1.95, 2.5),
            Vec3::new(1.0, 0.0, 0.0),
        ] {
            let (a, b) = (p.evaluate(&x), box_.evaluate(&x));
            assert!((a.value - b.value).abs() < 1e-14, "{x:?}");
            assert!((a.gradient - b.gradient).norm() < 1e-14, "{x:?}");
        }
    }
}

#[test]
fn csg_union_intersection_complement() {
    let a = Shape::Sphere { radius: 1.0 };
    let b = Shape::Sphere { radius: 1.0 }.transformed(UnitQuaternion::identity(), Vec3::new(1.5, 0.0, 0.0));
    let x = Vec3::new(0.2, 0.1, -0.3);
    let (ea, eb) = (a.evaluate(&x), b.evaluate(&x));
    let u = Shape::Union(vec![a.clone(), b.clone()]).evaluate(&x);
    let i = Shape::Intersection(vec![a.clone(), b.clone()]).evaluate(&x);
    assert_eq!(u.value, ea.value.max(eb.value));
    assert_eq!(i.value, ea.value.min(eb.value));
    let c = Shape::Complement(Box::new(a.clone())).evaluate(&x);
    assert_eq!(c.value, -ea.value);
    let d = a.clone().difference(b.clone()).evaluate(&x);
    assert_eq!(d.value, ea.value.min(-eb.value));
}

#[test]
fn transform_rotates_the_gradient() {
    let rot = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2);
    // A half-cylinder along z turned to lie along y... the flat face y = 0 becomes z = 0.
    let h = Shape::half_cylinder(1.0, 5.0).transformed(rot, Vec3::new(0.0, 0.0, 1.0));
    let e = h.evaluate(&Vec3::new(0.0, 0.0, 1.2));
    assert!((e.value - 0.2).abs() < 1e-12);
    assert!((e.gradient - Vec3::z()).norm() < 1e-12);
}

#[test]
fn surface_bounds_and_exterior() {
    let cavity = Shape::Box {
        half_extents: Vec3::new(1.0, 1.0, 1.0),
    };
    let container = Shape::Complement(Box::new(cavity.clone()));
    assert!(container.exterior_is_solid());
    assert!(!cavity.exterior_is_solid());
    let b = cavity
        .transformed(UnitQuaternion::identity(), Vec3::new(5.0, 0.0, 0.0))
        .surface_bounds();
    assert_eq!(b.min, Vec3::new(4.0, -1.0, -1.0));
    assert!(!Shape::HalfSpace {
        point: Vec3::zeros(),
        normal: Vec3::z()
    }
    .surface_bounds()
    .is_finite());
}

/// A sampled sphere converges as O(h²) in φ away from the centre.
#[test]
fn sampled_sphere_converges_second_order() {
    let exact = Shape::Sphere { radius: 1.0 };
    let probe: Vec<Vec3> = (0..200)
        .map(|k| {
            let t = k as f64 * 0.61803398875;
            let z = 2.0 * (k as f64 + 0.5) / 200.0 - 1.0;
            let r = 0.6 + 0.8 * (t.fract());
            let s = (1.0 - z * z).sqrt();
            Vec3::new(s * (7.0 * t).cos(), s * (7.0 * t).sin(), z) * r
        })
        .collect();
    let errors: Vec<f64> = [0.2, 0.1, 0.05]
        .iter()
        .map(|&h| {
            let n = (4.0 / h) as usize + 1;
            let f = SampledField::from_function(Vec3::repeat(-2.0), h, [n; 3], |x| exact.evaluate(&x).value);
            let s = Shape::Sampled(f);
            probe
                .iter()
                .map(|x| (s.evaluate(x).value - exact.evaluate(x).value).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    assert!(orders.iter().all(|&p| p > 1.8), "errors {errors:?} orders {orders:?}");
    assert!(errors[2] < 1e-3, "{errors:?}");
}

#[test]
fn sampled_plane_is_exact_and_continues_outside() {
    let plane = |x: Vec3| 0.3 - x.z;
    let f = Shape::Sampled(SampledField::from_function(Vec3::zeros(), 0.1, [11; 3], plane));
    let e = f.evaluate(&Vec3::new(0.37, 0.51, 0.23));
    assert!((e.value - 0.07).abs() < 1e-14 && (e.gradient - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    // Above the grid: φ(c) − |x − c|.
    let e = f.evaluate(&Vec3::new(0.5, 0.5, 1.5));
    assert!((e.value - (-0.7 - 0.5)).abs() < 1e-14);
}

#[test]
fn bad_shapes_are_refused_with_the_field() {
    let bad = [
        (Shape::Sphere { radius: -1.0 }, "wall.radius"),
        (
            Shape::Box {
                half_extents: Vec3::new(1.0, 0.0, 1.0),
            },
            "wall.size[1]",
        ),
        (Shape::cylinder(f64::NAN, 1.0), "wall.radius"),
        (Shape::half_cylinder(1.0, 0.0), "wall.length"),
        (
            Shape::prism(vec![Vec2::zeros(), Vec2::x(), Vec2::x() * 2.0], 1.0),
            "wall.polygon",
        ),
        (
            Shape::prism(
                vec![
                    Vec2::zeros(),
                    Vec2::new(1.0, 1.0),
                    Vec2::new(1.0, 0.0),
                    Vec2::new(0.0, 1.0),
                ],
                1.0,
            ),
            "wall.polygon",
        ),
        (Shape::Union(vec![]), "wall"),
    ];
    for (s, field) in bad {
        let e = s.validate("wall").unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
    assert!(SampledField::new([0.0; 3], 0.1, [2, 2, 2], vec![0.0; 7]).is_err());
    assert!(SampledField::new([0.0; 3], 0.0, [2, 2, 2], vec![0.0; 8]).is_err());
}

fn arb_point() -> impl Strategy<Value = Vec3> {
    (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn primitives() -> Vec<Shape> {
    let rot = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
    vec![
        Shape::Sphere { radius: 1.3 },
        Shape::Box {
            half_extents: Vec3::new(0.5, 1.0, 1.5),
        },
        Shape::cylinder(0.8, 1.2),
        Shape::half_cylinder(1.5, 0.7),
        Shape::prism(
            vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(2.0, 0.0),
                Vec2::new(1.0, 0.5),
                Vec2::new(1.5, 1.5),
                Vec2::new(-0.5, 1.0),
            ],
            0.9,
        ),
        Shape::HalfSpace {
            point: Vec3::new(0.1, 0.2, 0.3),
            normal: Vec3::new(1.0, 2.0, 2.0) / 3.0,
        },
        Shape::half_cylinder(1.5, 0.7).transformed(rot, Vec3::new(0.2, -0.1, 0.4)),
    ]
}

/// Brute-force distance to the surface by sampling a fine shell of directions: the sign of
/// φ is the side of the surface, and |∇φ| = 1 away from the medial axis.
fn is_inside_reference(s: &Shape, x: &Vec3) -> bool {
    match s {
        Shape::Sphere { radius } => x.norm() < *radius,
        Shape::Box { half_extents } => (0..3).all(|a| x[a].abs() < half_extents[a]),
        Shape::Extrusion { profile, half_length } => {
            x.z.abs() < *half_length
                && match profile {
                    Profile::Disc { radius } => x.xy().norm() < *radius,
                    Profile::HalfDisc { radius } => x.xy().norm() < *radius && x.y > 0.0,
                    Profile::Polygon { .. } => profile.distance(x.xy()).0 < 0.0,
                }
        }
        Shape::HalfSpace { point, normal } => (x - point).dot(normal) < 0.0,
        Shape::Transform {
            shape,
            rotation,
            translation,
        } => is_inside_reference(shape, &rotation.inverse_transform_vector(&(x - translation))),
        _ => unreachable!(),
    }
}

proptest! {
    #[test]
    fn primitives_sign_unit_gradient_and_derivative(x in arb_point()) {
        for s in primitives() {
            let e = s.evaluate(&x);
            if e.value.abs() > 1e-9 {
                prop_assert_eq!(e.value > 0.0, is_inside_reference(&s, &x), "{:?} at {:?}", s, x);
            }
            prop_assert!((e.gradient.norm() - 1.0).abs() < 1e-12);
            // The gradient is the derivative of φ (away from kinks of the distance).
            let h = 1e-6;
            let kinked = (0..3).any(|a| {
                let mut d = Vec3::zeros();
                d[a] = h;
                (s.evaluate(&(x + d)).gradient - e.gradient).norm() > 1e-3
                    || (s.evaluate(&(x - d)).gradient - e.gradient).norm() > 1e-3
            });
            if !kinked {
                check_gradient(&s, x, 1e-6);
            }
        }
    }

    #[test]
    fn exact_distance_is_one_lipschitz(x in arb_point(), y in arb_point()) {
        for s in primitives() {
            let (a, b) = (s.evaluate(&x).value, s.evaluate(&y).value);
            prop_assert!((a - b).abs() <= (x - y).norm() * (1.0 + 1e-12) + 1e-14);
        }
    }

    #[test]
    fn union_is_max_and_bounds_the_distance(x in arb_point()) {
        let p = primitives();
        let u = Shape::Union(p[..5].to_vec());
        let each: Vec<f64> = p[..5].iter().map(|s| s.evaluate(&x).value).collect();
        let ev = u.evaluate(&x);
        prop_assert_eq!(ev.value, each.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        // In the open space of the union, its distance is the nearest part's: |φ| ≤ min |φ_k|.
        if ev.value < 0.0 {
            prop_assert!(-ev.value <= each.iter().map(|v| v.abs()).fold(f64::INFINITY, f64::min) + 1e-15);
        }
        let i = Shape::Intersection(p[..5].to_vec()).evaluate(&x);
        prop_assert_eq!(i.value, each.iter().cloned().fold(f64::INFINITY, f64::min));
    }
}
