//! Vectors: [`Vec3`], the 3-vector of f64 every module uses, and numbers that are either one
//! f64 or four f64 lanes (`wide::f64x4`), so that a contact kernel is written once and
//! evaluated one contact at a time (walls) or four at a time (pairs).
//!
//! Every operation is the IEEE operation of each lane (no approximate reciprocals), so a
//! contact gives the same bits whichever way it is evaluated. Branches are written as
//! `select` on masks.

use std::ops::{Add, Div, Mul, Neg, Sub};
use wide::f64x4;

/// A 3-vector of f64 (SI units wherever it appears).
pub type Vec3 = nalgebra::Vector3<f64>;

/// A real number type of the kernels: `f64` or `f64x4`.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// Lane-wise boolean.
    type Mask: Copy;
    /// Every lane `value`.
    fn splat(value: f64) -> Self;
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise absolute value.
    fn abs(self) -> Self;
    /// Lane-wise maximum (no NaN inputs in the kernels).
    fn max(self, other: Self) -> Self;
    /// Lane-wise `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// Lane-wise `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// Lane-wise `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// Lane-wise `a && b`.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise `a || b`.
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise `if mask { if_true } else { if_false }`.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;
    /// Whether every lane of `mask` is true (a shortcut for work whose result every lane
    /// would discard).
    fn all(mask: Self::Mask) -> bool;
    /// Whether any lane of `mask` is true.
    fn any(mask: Self::Mask) -> bool;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(value: f64) -> Self {
        value
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a && b
    }
    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a || b
    }
    #[inline(always)]
    fn select(mask: bool, if_true: Self, if_false: Self) -> Self {
        if mask {
            if_true
        } else {
            if_false
        }
    }
    #[inline(always)]
    fn all(mask: bool) -> bool {
        mask
    }
    #[inline(always)]
    fn any(mask: bool) -> bool {
        mask
    }
}

impl Real for f64x4 {
    type Mask = f64x4;
    #[inline(always)]
    fn splat(value: f64) -> Self {
        f64x4::splat(value)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64x4::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64x4::fast_max(self, other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> f64x4 {
        self.simd_gt(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> f64x4 {
        self.simd_ge(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> f64x4 {
        self.simd_le(other)
    }
    #[inline(always)]
    fn and(a: f64x4, b: f64x4) -> f64x4 {
        a & b
    }
    #[inline(always)]
    fn or(a: f64x4, b: f64x4) -> f64x4 {
        a | b
    }
    #[inline(always)]
    fn select(mask: f64x4, if_true: Self, if_false: Self) -> Self {
        mask.select(if_true, if_false)
    }
    #[inline(always)]
    fn all(mask: f64x4) -> bool {
        mask.all()
    }
    #[inline(always)]
    fn any(mask: f64x4) -> bool {
        mask.any()
    }
}

/// A 3-vector of [`Real`] components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Real> V3<T> {
    /// Every component zero.
    #[inline(always)]
    pub fn zero() -> Self {
        V3 {
            x: T::splat(0.0),
            y: T::splat(0.0),
            z: T::splat(0.0),
        }
    }
    /// a·b.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// |a|².
    #[inline(always)]
    pub fn norm_squared(self) -> T {
        self.dot(self)
    }
    /// a × b.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    /// a s.
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    /// Lane-wise `if mask { a } else { b }`.
    #[inline(always)]
    pub fn select(mask: T::Mask, a: Self, b: Self) -> Self {
        V3 {
            x: T::select(mask, a.x, b.x),
            y: T::select(mask, a.y, b.y),
            z: T::select(mask, a.z, b.z),
        }
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<T: Real> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

impl From<Vec3> for V3<f64> {
    #[inline(always)]
    fn from(v: Vec3) -> Self {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f64>> for Vec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}

/// Four vectors as one vector of lanes.
#[inline(always)]
pub fn pack(v: [Vec3; 4]) -> V3<f64x4> {
    V3 {
        x: f64x4::new([v[0].x, v[1].x, v[2].x, v[3].x]),
        y: f64x4::new([v[0].y, v[1].y, v[2].y, v[3].y]),
        z: f64x4::new([v[0].z, v[1].z, v[2].z, v[3].z]),
    }
}

/// Lane `l` of a vector of lanes.
#[inline(always)]
pub fn lane(v: &V3<f64x4>, l: usize) -> Vec3 {
    Vec3::new(v.x.as_array()[l], v.y.as_array()[l], v.z.as_array()[l])
}
