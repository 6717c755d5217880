//! Walls for the particles: a [`Shape`] (signed distance function), a material and a
//! prescribed [`Motion`]. The sign convention is that of docs/method.md §4.1: φ(x) is **positive
//! inside the wall and negative in the open space**; a particle of radius r overlaps the wall
//! by δ = r + φ(x) where that is positive, and the wall pushes it along −N, N = ∇φ/|∇φ|.
//!
//! A moving wall is evaluated in its reference frame: φ(x, t) = φ_ref(R(t)ᵀ (x − d(t))),
//! ∇φ = R ∇φ_ref, and its material velocity v(x) = ḋ + ω × (x − d) enters the relative
//! velocity of a contact.

use crate::error::{require_finite3, DemError, Result};
use crate::lanes::Vec3;
use crate::walls::motion::{Motion, Pose};
use crate::walls::sdf::{Aabb, Evaluation, Shape};

/// A wall: its shape as built (the reference placement), its material and its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// Geometry at the reference placement.
    pub shape: Shape,
    /// Index into the material list \[-\].
    pub material: u16,
    /// Prescribed rigid motion.
    pub motion: Motion,
    /// The shape split into its contact faces ([`Shape::contact_faces`]): a particle gets one
    /// contact per face within reach, so that it rests in a concave edge of a single CSG wall
    /// as between two walls. Set by [`Wall::new`] from `shape`.
    faces: Vec<Shape>,
}

/// How far inside another face of the same wall the foot point of a face contact may lie
/// before that contact is taken as buried, relative to the particle radius \[-\].
pub const BURIED_TOLERANCE: f64 = 1e-6;

impl Wall {
    /// A static wall.
    pub fn new(shape: Shape, material: u16) -> Self {
        let faces = shape.contact_faces();
        Wall {
            shape,
            material,
            motion: Motion::Static,
            faces,
        }
    }

    /// The contact faces of the wall (one, the shape itself, for most walls).
    pub fn faces(&self) -> &[Shape] {
        &self.faces
    }

    /// The half-space behind the plane through `point` \[m\] whose normal `normal` points out
    /// of the wall into the open space (normalised here; must be finite and non-zero).
    pub fn plane(point: [f64; 3], normal: [f64; 3], material: u16) -> Result<Self> {
        require_finite3("wall.point", point)?;
        require_finite3("wall.normal", normal)?;
        let n = Vec3::from(normal);
        let len = n.norm();
        if len.is_nan() || len <= 1e-12 {
            return Err(DemError::invalid(
                "wall.normal",
                format!("got {normal:?}"),
                "a non-zero vector",
            ));
        }
        Ok(Wall::new(
            Shape::HalfSpace {
                point: Vec3::from(point),
                normal: n / len,
            },
            material,
        ))
    }

    /// This wall with a motion.
    pub fn moving(self, motion: Motion) -> Self {
        Wall { motion, ..self }
    }

    /// Validates shape and motion; `field` names the wall (`"walls[2]"`), the messages its
    /// settings (`"walls[2].shape.radius"`, `"walls[2].motion.stop"`).
    pub fn validate(&self, field: &str) -> Result<()> {
        self.shape.validate(&format!("{field}.shape"))?;
        self.motion.validate(&format!("{field}.motion"))
    }
}

/// A wall at one time: its pose, and whether it is displaced at all (the static fast path).
#[derive(Debug, Clone, Copy)]
pub struct PlacedWall<'a> {
    /// The wall.
    pub wall: &'a Wall,
    /// Its pose now.
    pub pose: Pose,
    displaced: bool,
}

impl<'a> PlacedWall<'a> {
    /// `wall` at time `t` \[s\].
    pub fn at(wall: &'a Wall, t: f64) -> Self {
        Self::new(wall, wall.motion.pose(t))
    }

    /// `wall` at `pose`.
    pub fn new(wall: &'a Wall, pose: Pose) -> Self {
        let displaced = pose.translation != Vec3::zeros() || pose.rotation.angle() != 0.0;
        PlacedWall { wall, pose, displaced }
    }

    /// Whether the pose moves the wall from its reference placement.
    pub(crate) fn displaced(&self) -> bool {
        self.displaced
    }

    /// `wall` at `pose`, with [`Self::displaced`] as [`Self::new`] found it (no recomputation).
    pub(crate) fn from_parts(wall: &'a Wall, pose: Pose, displaced: bool) -> Self {
        PlacedWall { wall, pose, displaced }
    }

    /// φ \[m\] and ∇φ at world point `x` \[m\].
    #[inline]
    pub fn evaluate(&self, x: &Vec3) -> Evaluation {
        self.evaluate_shape(&self.wall.shape, x)
    }

    /// φ \[m\] and ∇φ of contact face `face` at world point `x` \[m\].
    #[inline]
    pub fn evaluate_face(&self, face: u16, x: &Vec3) -> Evaluation {
        self.evaluate_shape(&self.wall.faces[face as usize], x)
    }

    /// Whether φ > `threshold` \[m\] at world point `x` \[m\] for the whole wall (`face` None)
    /// or one contact face, as `evaluate(..).value > threshold` ([`Shape::exceeds`]).
    #[inline]
    pub fn exceeds(&self, face: Option<u16>, x: &Vec3, threshold: f64) -> bool {
        let shape = face.map_or(&self.wall.shape, |f| &self.wall.faces[f as usize]);
        if !self.displaced {
            return shape.exceeds(x, threshold);
        }
        shape.exceeds(&self.pose.inverse_apply(x), threshold)
    }

    /// Whether φ < `threshold` \[m\] at `x` \[m\], as [`Self::exceeds`] ([`Shape::falls_below`]).
    #[inline]
    pub fn falls_below(&self, face: Option<u16>, x: &Vec3, threshold: f64) -> bool {
        let shape = face.map_or(&self.wall.shape, |f| &self.wall.faces[f as usize]);
        if !self.displaced {
            return shape.falls_below(x, threshold);
        }
        shape.falls_below(&self.pose.inverse_apply(x), threshold)
    }

    #[inline]
    fn evaluate_shape(&self, shape: &Shape, x: &Vec3) -> Evaluation {
        if !self.displaced {
            return shape.evaluate(x);
        }
        let e = shape.evaluate(&self.pose.inverse_apply(x));
        Evaluation {
            value: e.value,
            gradient: self.pose.rotation.transform_vector(&e.gradient),
        }
    }

    /// The contacts of a particle of radius `radius` \[m\] at `x` \[m\] with the faces
    /// `faces` of this wall (those within its reach, from the near-wall list): `evals[k]` is
    /// face k's φ and ∇φ at x, and `live[k]` whether it acts. A face acts unless the foot
    /// point of its contact, x − φ ∇φ/|∇φ|, lies within another listed face's solid or on its
    /// surface (up to [`BURIED_TOLERANCE`] r): that part of the face is buried, or it is the
    /// same surface as the other's. The face nearest x always acts (the first of equals), so
    /// that a wall acts at least as its whole shape does. `evals` and `live` are as long as
    /// `faces`.
    pub fn face_contacts(&self, faces: &[u16], x: &Vec3, radius: f64, evals: &mut [Evaluation], live: &mut [bool]) {
        let mut primary = 0;
        for (k, &f) in faces.iter().enumerate() {
            evals[k] = self.evaluate_face(f, x);
            if evals[k].value > evals[primary].value {
                primary = k;
            }
        }
        let tolerance = BURIED_TOLERANCE * radius;
        for k in 0..faces.len() {
            let e = &evals[k];
            live[k] = k == primary || {
                let foot = x - e.gradient * (e.value / e.gradient.norm());
                faces
                    .iter()
                    .enumerate()
                    .all(|(j, &f)| j == k || self.falls_below(Some(f), &foot, -tolerance))
            };
        }
    }

    /// Whether the wall is moving now.
    #[inline]
    pub fn is_moving(&self) -> bool {
        !self.pose.is_at_rest()
    }

    /// Velocity of the wall at world point `x` \[m/s\].
    #[inline]
    pub fn velocity_at(&self, x: &Vec3) -> Vec3 {
        self.pose.velocity_at(x)
    }

    /// A world box holding the wall's surface now (infinite for unbounded surfaces).
    pub fn surface_bounds(&self) -> Aabb {
        self.bounds_of(self.wall.shape.surface_bounds())
    }

    /// A world box holding contact face `face`'s surface now.
    pub fn face_surface_bounds(&self, face: u16) -> Aabb {
        self.bounds_of(self.wall.faces[face as usize].surface_bounds())
    }

    fn bounds_of(&self, b: Aabb) -> Aabb {
        if !self.displaced {
            return b;
        }
        if !b.is_finite() {
            return Aabb::everything();
        }
        let c = b.corners().map(|c| self.pose.apply(&c));
        c.iter().skip(1).fold(Aabb { min: c[0], max: c[0] }, |acc, p| Aabb {
            min: acc.min.inf(p),
            max: acc.max.sup(p),
        })
    }
}

/// Resultant load of the particles on one wall \[N, N m\].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WallLoad {
    /// Σ of the contact forces the particles exert on the wall \[N\].
    pub force: Vec3,
    /// Σ (x_c − d) × F about the wall's reference point d(t) (its translation) \[N m\].
    pub torque: Vec3,
}

impl std::ops::AddAssign for WallLoad {
    fn add_assign(&mut self, o: WallLoad) {
        self.force += o.force;
        self.torque += o.torque;
    }
}

/// A floor at z = 0 and four side walls enclosing [0, `side_x`] × [0, `side_y`] \[m\], all of
/// material `material`: a box open at the top.
pub fn open_box(side_x: f64, side_y: f64, material: u16) -> Vec<Wall> {
    let plane = |point: [f64; 3], normal: [f64; 3]| Wall::plane(point, normal, material).expect("unit axis normals");
    vec![
        plane([0.0; 3], [0.0, 0.0, 1.0]),
        plane([0.0; 3], [1.0, 0.0, 0.0]),
        plane([side_x, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        plane([0.0; 3], [0.0, 1.0, 0.0]),
        plane([0.0, side_y, 0.0], [0.0, -1.0, 0.0]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn plane_sign_convention_positive_inside() {
        let w = Wall::plane([0.0, 0.0, 1.0], [0.0, 0.0, 2.0], 0).unwrap();
        let p = PlacedWall::at(&w, 0.0);
        assert_eq!(p.evaluate(&Vec3::new(5.0, 1.0, 0.5)).value, 0.5);
        assert_eq!(p.evaluate(&Vec3::new(0.0, 0.0, 3.0)).value, -2.0);
        assert_eq!(p.evaluate(&Vec3::zeros()).gradient, Vec3::new(0.0, 0.0, -1.0));
    }

    #[test]
    fn zero_normal_is_refused() {
        let e = Wall::plane([0.0; 3], [0.0; 3], 0).unwrap_err().to_string();
        assert!(e.contains("wall.normal"));
    }

    #[test]
    fn moving_wall_carries_its_field_and_velocity() {
        let punch = Wall::new(
            Shape::Box {
                half_extents: Vec3::new(1.0, 1.0, 1.0),
            },
            0,
        )
        .moving(Motion::Linear {
            velocity: Vec3::new(0.0, 0.0, -0.5),
            start: 0.0,
            stop: 2.0,
        });
        let p = PlacedWall::at(&punch, 1.0);
        // Top face moved from z = 1 to z = 0.5.
        let e = p.evaluate(&Vec3::new(0.0, 0.0, 0.4));
        assert!((e.value - 0.1).abs() < 1e-15 && e.gradient == Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(p.velocity_at(&Vec3::zeros()), Vec3::new(0.0, 0.0, -0.5));
        assert_eq!(p.surface_bounds().max.z, 0.5);

        let turning = Wall::new(
            Shape::HalfSpace {
                point: Vec3::zeros(),
                normal: Vec3::z(),
            },
            0,
        )
        .moving(Motion::Spin {
            axis: Vec3::x_axis(),
            center: Vec3::zeros(),
            rate: 1.0,
            start: 0.0,
            stop: f64::INFINITY,
        });
        let p = PlacedWall::at(&turning, std::f64::consts::FRAC_PI_2);
        // The floor has turned into the plane y = 0 with the solid at y > 0.
        let e = p.evaluate(&Vec3::new(0.0, 0.3, 0.0));
        assert!((e.value - 0.3).abs() < 1e-12);
        let expect = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2) * Vec3::z();
        assert!((e.gradient + expect).norm() < 1e-12);
    }
}
