//! Signed distance functions (SDF) of wall shapes, in the sign convention of docs/method.md §4.1:
//! φ(x) is **positive inside the solid and negative in the open space**, |φ| the distance to
//! the surface, N = ∇φ/|∇φ| points into the solid.
//!
//! A [`Shape`] is a tree: analytic primitives (half-space, box, sphere, and extrusions of a
//! 2-D profile: cylinder, half-cylinder, polygon prism) with exact distance and gradient,
//! rigid transforms, CSG nodes (union = max φ, intersection = min φ, complement = −φ,
//! difference = intersection with a complement) and grids of samples ([`SampledField`],
//! trilinear). One call, [`Shape::evaluate`], gives φ and ∇φ at a point, so the same object
//! serves the particles (one point each) and the gas grid (one point per cell or face).
//!
//! CSG of exact distance functions is exact where one operand decides and a bound elsewhere
//! (|φ| never exceeds the true distance outside a union or inside an intersection); the
//! contact force −k δ |∇φ| N is the gradient of the potential ½ k δ², so even a bound or a
//! sampled field conserves energy.
//!
//! References: Quílez, "distance functions" (exact box and extrusion formulas); Bærentzen &
//! Aanæs, IEEE TVCG 11 (2005) (signed distance of triangle meshes, see [`crate::walls::mesh`]).
//!
//! Files: the 2-D profiles of extrusions ([`profile`]), sampled fields ([`sampled`]), and the
//! split of a CSG wall into the faces that each give a particle its own contact ([`faces`]).

use crate::error::{DemError, Result};
use crate::lanes::Vec3;
use nalgebra::{UnitQuaternion, Vector2};

mod faces;
mod profile;
mod sampled;

pub use faces::MAX_CONTACT_FACES;
use profile::unit3;
pub use profile::Profile;
pub use sampled::SampledField;

/// A 2-vector of f64 \[m\].
pub type Vec2 = Vector2<f64>;

/// φ \[m\] and ∇φ \[-\] at a point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evaluation {
    /// Signed distance φ \[m\], positive inside the solid.
    pub value: f64,
    /// Gradient ∇φ \[-\], unit length for exact distance functions.
    pub gradient: Vec3,
}

/// An axis-aligned box \[m\]; extents may be infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner \[m\].
    pub min: Vec3,
    /// Upper corner \[m\].
    pub max: Vec3,
}

impl Aabb {
    /// All of space.
    pub fn everything() -> Self {
        Aabb {
            min: Vec3::repeat(f64::NEG_INFINITY),
            max: Vec3::repeat(f64::INFINITY),
        }
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    /// Squared distance from `x` to the box (zero inside) \[m²\].
    #[inline]
    pub fn distance_squared(&self, x: &Vec3) -> f64 {
        let below = (self.min - x).sup(&Vec3::zeros());
        let above = (x - self.max).sup(&Vec3::zeros());
        (below + above).norm_squared()
    }

    /// Whether every extent is finite.
    pub fn is_finite(&self) -> bool {
        self.min.iter().chain(self.max.iter()).all(|c| c.is_finite())
    }

    /// The eight corners (finite boxes).
    pub fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|k| {
            Vec3::new(
                if k & 1 == 0 { self.min.x } else { self.max.x },
                if k & 2 == 0 { self.min.y } else { self.max.y },
                if k & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }
}

/// A wall shape; see the module documentation for the conventions.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// The solid behind a plane: {x : (x − p)·n̂ < 0}; n̂ points into the open space.
    /// φ = −(x − p)·n̂.
    HalfSpace {
        /// A point of the plane \[m\].
        point: Vec3,
        /// Unit normal out of the solid \[-\].
        normal: Vec3,
    },
    /// A solid axis-aligned box centred at the origin.
    Box {
        /// Half the edge lengths \[m\].
        half_extents: Vec3,
    },
    /// A solid ball centred at the origin.
    Sphere {
        /// R \[m\].
        radius: f64,
    },
    /// A 2-D profile in the (x, y) plane extruded along z over |z| ≤ `half_length`
    /// (infinite allowed): a cylinder, a half-cylinder or a polygon prism.
    Extrusion {
        /// The cross-section.
        profile: Profile,
        /// Half the length along z \[m\].
        half_length: f64,
    },
    /// `shape` moved rigidly: x = R x_shape + t.
    Transform {
        /// The shape in its own frame.
        shape: Box<Shape>,
        /// R.
        rotation: UnitQuaternion<f64>,
        /// t \[m\].
        translation: Vec3,
    },
    /// The union of solids: φ = max φ_k.
    Union(Vec<Shape>),
    /// The intersection of solids: φ = min φ_k.
    Intersection(Vec<Shape>),
    /// The complement (a container is the complement of its cavity): φ = −φ_shape.
    Complement(Box<Shape>),
    /// A sampled field.
    Sampled(SampledField),
}

impl Shape {
    /// A solid cylinder of radius R along z, |z| ≤ `half_length`.
    pub fn cylinder(radius: f64, half_length: f64) -> Shape {
        Shape::Extrusion {
            profile: Profile::Disc { radius },
            half_length,
        }
    }

    /// A solid half-cylinder {ρ ≤ R, y ≥ 0, |z| ≤ `half_length`}: axis z, flat face y = 0.
    pub fn half_cylinder(radius: f64, half_length: f64) -> Shape {
        Shape::Extrusion {
            profile: Profile::HalfDisc { radius },
            half_length,
        }
    }

    /// A prism: the polygon `vertices` (x, y) \[m\] extruded over |z| ≤ `half_length`.
    pub fn prism(vertices: Vec<Vec2>, half_length: f64) -> Shape {
        Shape::Extrusion {
            profile: Profile::Polygon { vertices },
            half_length,
        }
    }

    /// This shape moved: first rotated by `rotation` about the origin, then shifted.
    pub fn transformed(self, rotation: UnitQuaternion<f64>, translation: Vec3) -> Shape {
        Shape::Transform {
            shape: Box::new(self),
            rotation,
            translation,
        }
    }

    /// `self` minus `other`: φ = min(φ_self, −φ_other).
    pub fn difference(self, other: Shape) -> Shape {
        Shape::Intersection(vec![self, Shape::Complement(Box::new(other))])
    }

    /// Checks every parameter of the tree; `field` names the shape in the message.
    pub fn validate(&self, field: &str) -> Result<()> {
        use crate::error::{require_finite3, require_positive};
        match self {
            Shape::HalfSpace { point, normal } => {
                require_finite3(&format!("{field}.point"), (*point).into())?;
                require_finite3(&format!("{field}.normal"), (*normal).into())?;
                if (normal.norm() - 1.0).abs() > 1e-9 {
                    return Err(DemError::invalid(
                        format!("{field}.normal"),
                        format!("length {}", normal.norm()),
                        "a unit vector",
                    ));
                }
                Ok(())
            }
            Shape::Box { half_extents } => {
                for (a, h) in half_extents.iter().enumerate() {
                    require_positive(&format!("{field}.size[{a}]"), *h)?;
                }
                Ok(())
            }
            Shape::Sphere { radius } => require_positive(&format!("{field}.radius"), *radius),
            Shape::Extrusion { profile, half_length } => {
                profile.validate(field)?;
                if half_length.is_nan() || *half_length <= 0.0 {
                    return Err(DemError::invalid(
                        format!("{field}.length"),
                        format!("got {}", 2.0 * half_length),
                        "> 0 (infinite allowed)",
                    ));
                }
                Ok(())
            }
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => {
                require_finite3(&format!("{field}.translation"), (*translation).into())?;
                if !rotation.coords.iter().all(|c| c.is_finite()) {
                    return Err(DemError::invalid(
                        format!("{field}.rotation"),
                        format!("{:?}", rotation.coords),
                        "a finite rotation",
                    ));
                }
                shape.validate(field)
            }
            Shape::Union(parts) | Shape::Intersection(parts) => {
                if parts.is_empty() {
                    return Err(DemError::invalid(field, "no shapes", "at least one shape"));
                }
                for (k, s) in parts.iter().enumerate() {
                    s.validate(&format!("{field}.shapes[{k}]"))?;
                }
                Ok(())
            }
            Shape::Complement(s) => s.validate(field),
            Shape::Sampled(_) => Ok(()),
        }
    }

    /// φ \[m\] and ∇φ at `x` \[m\] (the shape's own frame).
    pub fn evaluate(&self, x: &Vec3) -> Evaluation {
        match self {
            Shape::HalfSpace { point, normal } => Evaluation {
                value: -(x - point).dot(normal),
                gradient: -normal,
            },
            Shape::Sphere { radius } => Evaluation {
                value: radius - x.norm(),
                gradient: -unit3(x).unwrap_or_else(Vec3::z),
            },
            Shape::Box { half_extents } => {
                let sign = x.map(|c| if c < 0.0 { -1.0 } else { 1.0 });
                let q = x.abs() - half_extents;
                let outer = q.sup(&Vec3::zeros());
                if let Some(direction) = unit3(&outer) {
                    Evaluation {
                        value: -outer.norm(),
                        gradient: -sign.component_mul(&direction),
                    }
                } else {
                    let a = q.imax();
                    let mut g = Vec3::zeros();
                    g[a] = -sign[a];
                    Evaluation {
                        value: -q[a],
                        gradient: g,
                    }
                }
            }
            Shape::Extrusion { profile, half_length } => {
                let (d2, g2) = profile.distance(Vec2::new(x.x, x.y));
                let sz = if x.z < 0.0 { -1.0 } else { 1.0 };
                let dz = x.z.abs() - half_length;
                let (d, g) = if d2 > 0.0 && dz > 0.0 {
                    let (c2, cz) = (d2 / d2.max(dz), dz / d2.max(dz));
                    let len = c2.hypot(cz);
                    (d2.hypot(dz), Vec3::new(c2 * g2.x, c2 * g2.y, cz * sz) / len)
                } else if d2 >= dz {
                    (d2, Vec3::new(g2.x, g2.y, 0.0))
                } else {
                    (dz, Vec3::new(0.0, 0.0, sz))
                };
                Evaluation {
                    value: -d,
                    gradient: -g,
                }
            }
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => {
                let local = rotation.inverse_transform_vector(&(x - translation));
                let e = shape.evaluate(&local);
                Evaluation {
                    value: e.value,
                    gradient: rotation.transform_vector(&e.gradient),
                }
            }
            Shape::Union(parts) => select(parts, x, |a, b| a > b),
            Shape::Intersection(parts) => select(parts, x, |a, b| a < b),
            Shape::Complement(s) => {
                let e = s.evaluate(x);
                Evaluation {
                    value: -e.value,
                    gradient: -e.gradient,
                }
            }
            Shape::Sampled(f) => f.evaluate(x),
        }
    }

    /// Whether φ(x) > `threshold` \[m\]: the answer of `self.evaluate(x).value > threshold`,
    /// bit for bit (a union's φ is one of its parts', the largest; an intersection's the
    /// smallest; a complement's the negation), without evaluating the parts that cannot change
    /// it — the first part of an intersection at or below the threshold settles it.
    pub fn exceeds(&self, x: &Vec3, threshold: f64) -> bool {
        match self {
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => shape.exceeds(&rotation.inverse_transform_vector(&(x - translation)), threshold),
            Shape::Union(parts) => parts.iter().any(|p| p.exceeds(x, threshold)),
            Shape::Intersection(parts) => parts.iter().all(|p| p.exceeds(x, threshold)),
            Shape::Complement(s) => s.falls_below(x, -threshold),
            _ => self.evaluate(x).value > threshold,
        }
    }

    /// Whether φ(x) < `threshold` \[m\], as [`Shape::exceeds`].
    pub fn falls_below(&self, x: &Vec3, threshold: f64) -> bool {
        match self {
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => shape.falls_below(&rotation.inverse_transform_vector(&(x - translation)), threshold),
            Shape::Union(parts) => parts.iter().all(|p| p.falls_below(x, threshold)),
            Shape::Intersection(parts) => parts.iter().any(|p| p.falls_below(x, threshold)),
            Shape::Complement(s) => s.exceeds(x, -threshold),
            _ => self.evaluate(x).value < threshold,
        }
    }

    /// A box that holds the whole surface (φ = 0); outside it φ has one sign. Infinite for
    /// unbounded surfaces.
    pub fn surface_bounds(&self) -> Aabb {
        match self {
            Shape::HalfSpace { .. } => Aabb::everything(),
            Shape::Sphere { radius } => Aabb {
                min: Vec3::repeat(-radius),
                max: Vec3::repeat(*radius),
            },
            Shape::Box { half_extents } => Aabb {
                min: -half_extents,
                max: *half_extents,
            },
            Shape::Extrusion { profile, half_length } => {
                let (lo, hi) = profile.bounds();
                Aabb {
                    min: Vec3::new(lo.x, lo.y, -half_length),
                    max: Vec3::new(hi.x, hi.y, *half_length),
                }
            }
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => {
                let inner = shape.surface_bounds();
                if !inner.is_finite() {
                    // Axis-aligned rotations keep infinite extents along axes; others spread them.
                    return Aabb::everything();
                }
                let corners = inner.corners().map(|c| rotation.transform_vector(&c) + translation);
                corners.iter().skip(1).fold(
                    Aabb {
                        min: corners[0],
                        max: corners[0],
                    },
                    |b, c| Aabb {
                        min: b.min.inf(c),
                        max: b.max.sup(c),
                    },
                )
            }
            Shape::Union(parts) | Shape::Intersection(parts) => parts
                .iter()
                .map(Shape::surface_bounds)
                .reduce(|a, b| a.union(&b))
                .unwrap_or_else(Aabb::everything),
            Shape::Complement(s) => s.surface_bounds(),
            Shape::Sampled(f) => {
                let b = f.grid_box();
                // The continuation φ(c) − |x − c| reaches zero at most max φ beyond the box.
                let reach = f.values.iter().cloned().fold(0.0, f64::max);
                Aabb {
                    min: b.min - Vec3::repeat(reach),
                    max: b.max + Vec3::repeat(reach),
                }
            }
        }
    }

    /// Whether the space outside [`Shape::surface_bounds`] is solid (φ > 0 there), e.g. for a
    /// container, the complement of its cavity.
    pub fn exterior_is_solid(&self) -> bool {
        let b = self.surface_bounds();
        if !b.is_finite() {
            return false;
        }
        let far = b.max + Vec3::repeat(1.0 + (b.max - b.min).norm());
        self.evaluate(&far).value > 0.0
    }

    /// The smallest node spacing of the sampled fields in the tree \[m\], if any.
    pub fn finest_sample_spacing(&self) -> Option<f64> {
        match self {
            Shape::Sampled(f) => Some(f.spacing),
            Shape::Transform { shape, .. } | Shape::Complement(shape) => shape.finest_sample_spacing(),
            Shape::Union(parts) | Shape::Intersection(parts) => {
                parts.iter().filter_map(Shape::finest_sample_spacing).reduce(f64::min)
            }
            _ => None,
        }
    }

    /// The largest node spacing of the sampled fields in the tree \[m\], if any.
    pub fn coarsest_sample_spacing(&self) -> Option<f64> {
        match self {
            Shape::Sampled(f) => Some(f.spacing),
            Shape::Transform { shape, .. } | Shape::Complement(shape) => shape.coarsest_sample_spacing(),
            Shape::Union(parts) | Shape::Intersection(parts) => {
                parts.iter().filter_map(Shape::coarsest_sample_spacing).reduce(f64::max)
            }
            _ => None,
        }
    }
}

/// The evaluation of the part that `better` prefers (first on ties, so the result does not
/// depend on evaluation order beyond the listed order).
#[inline]
fn select(parts: &[Shape], x: &Vec3, better: impl Fn(f64, f64) -> bool) -> Evaluation {
    let mut best = parts[0].evaluate(x);
    for s in &parts[1..] {
        let e = s.evaluate(x);
        if better(e.value, best.value) {
            best = e;
        }
    }
    best
}

#[cfg(test)]
mod tests {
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
}
