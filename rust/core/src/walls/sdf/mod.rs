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
mod tests;
