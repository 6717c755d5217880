//! Walls for the particles. The sign convention is the seed's (SPEC §4.1): the signed
//! distance φ(x) is **positive inside the wall and negative in the open space**; a particle of
//! radius r overlaps the wall by δ = r + φ(x) where that is positive, and the wall pushes it
//! along −N with N = ∇φ/|∇φ|.
//!
//! This module holds the plane (half-space); general SDF shapes plug into [`Wall`] through the
//! same two queries, `signed_distance` and `gradient`, and reuse the same contact law.

use crate::error::{require_finite3, DemError, Result};
use crate::Vec3;

/// The half-space behind a plane: the wall occupies {x : (x − p)·n̂ < 0}, n̂ points into
/// the open space. φ(x) = −(x − p)·n̂, ∇φ = −n̂.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneWall {
    /// A point on the surface \[m\].
    pub point: Vec3,
    /// Unit normal pointing out of the wall into the open space \[-\].
    pub normal: Vec3,
}

impl PlaneWall {
    /// A plane through `point` \[m\] with outward normal `normal` (normalised here; must be
    /// finite and non-zero).
    pub fn new(point: [f64; 3], normal: [f64; 3]) -> Result<Self> {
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
        Ok(PlaneWall {
            point: Vec3::from(point),
            normal: n / len,
        })
    }
}

/// A wall shape with its material index into the simulation's material list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallShape {
    /// An infinite plane (half-space).
    Plane(PlaneWall),
}

/// A wall: its shape and its material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Geometry.
    pub shape: WallShape,
    /// Index into the material list \[-\].
    pub material: u16,
}

impl Wall {
    /// Signed distance φ(x) \[m\]: positive inside the wall.
    #[inline(always)]
    pub fn signed_distance(&self, x: &Vec3) -> f64 {
        match &self.shape {
            WallShape::Plane(p) => -(x - p.point).dot(&p.normal),
        }
    }

    /// Gradient ∇φ(x) \[-\] (unit length for exact distance functions).
    #[inline(always)]
    pub fn gradient(&self, _x: &Vec3) -> Vec3 {
        match &self.shape {
            WallShape::Plane(p) => -p.normal,
        }
    }

    /// Velocity of the wall surface at `x` \[m/s\] (static walls: zero).
    #[inline(always)]
    pub fn velocity_at(&self, _x: &Vec3) -> Vec3 {
        Vec3::zeros()
    }
}

/// A floor at z = 0 and four side walls enclosing [0, `side_x`] × [0, `side_y`] \[m\], all of
/// material `material`: a box open at the top.
pub fn open_box(side_x: f64, side_y: f64, material: u16) -> Vec<Wall> {
    let plane = |point: [f64; 3], normal: [f64; 3]| Wall {
        shape: WallShape::Plane(PlaneWall::new(point, normal).expect("unit axis normals")),
        material,
    };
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

    #[test]
    fn plane_sign_convention_positive_inside() {
        let w = Wall {
            shape: WallShape::Plane(PlaneWall::new([0.0, 0.0, 1.0], [0.0, 0.0, 2.0]).unwrap()),
            material: 0,
        };
        assert_eq!(w.signed_distance(&Vec3::new(5.0, 1.0, 0.5)), 0.5);
        assert_eq!(w.signed_distance(&Vec3::new(0.0, 0.0, 3.0)), -2.0);
        assert_eq!(w.gradient(&Vec3::zeros()), Vec3::new(0.0, 0.0, -1.0));
    }

    #[test]
    fn zero_normal_is_refused() {
        let e = PlaneWall::new([0.0; 3], [0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("wall.normal"));
    }
}
