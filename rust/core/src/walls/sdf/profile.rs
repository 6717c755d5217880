//! The 2-D profiles that extrusions sweep: discs, half-discs and polygons, with their signed
//! distance and its gradient.

use super::*;

/// A closed 2-D region, the cross-section of an extrusion; coordinates (x, y) \[m\].
#[derive(Debug, Clone, PartialEq)]
pub enum Profile {
    /// The disc ρ ≤ R centred at the origin.
    Disc {
        /// R \[m\].
        radius: f64,
    },
    /// The half-disc {ρ ≤ R, y ≥ 0}: its flat side lies on the x axis.
    HalfDisc {
        /// R \[m\].
        radius: f64,
    },
    /// A simple polygon (either orientation), vertices in order.
    Polygon {
        /// Vertices \[m\].
        vertices: Vec<Vec2>,
    },
}

/// The closest point on a segment a–b to p.
#[inline]
pub(super) fn closest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    a + ab * t
}

impl Profile {
    /// Validates the profile: finite positive radius; a polygon of at least three distinct,
    /// finite vertices with non-zero area and no crossing edges.
    pub fn validate(&self, field: &str) -> Result<()> {
        match self {
            Profile::Disc { radius } | Profile::HalfDisc { radius } => {
                crate::error::require_positive(&format!("{field}.radius"), *radius)
            }
            Profile::Polygon { vertices } => validate_polygon(&format!("{field}.polygon"), vertices),
        }
    }

    /// Standard 2-D signed distance d (negative inside) and its gradient at p.
    pub(super) fn distance(&self, p: Vec2) -> (f64, Vec2) {
        match self {
            Profile::Disc { radius } => (p.norm() - radius, unit2(&p).unwrap_or_else(Vec2::x)),
            Profile::HalfDisc { radius } => {
                let r = *radius;
                let rho = p.norm();
                let radial = unit2(&p);
                let arc = match radial {
                    Some(u) if p.y >= 0.0 => u * r,
                    _ => Vec2::new(if p.x >= 0.0 { r } else { -r }, 0.0),
                };
                let seg = Vec2::new(p.x.clamp(-r, r), 0.0);
                let (da, ds) = ((p - arc).norm_squared(), (p - seg).norm_squared());
                let inside = rho < r && p.y > 0.0;
                let (c, feature_normal) = if ds <= da {
                    (seg, Vec2::new(0.0, -1.0))
                } else {
                    (arc, radial.unwrap_or_else(Vec2::y))
                };
                signed_from_closest(p, c, inside, feature_normal)
            }
            Profile::Polygon { vertices } => {
                let n = vertices.len();
                let mut best = (f64::INFINITY, Vec2::zeros(), 0usize);
                let mut inside = false;
                for k in 0..n {
                    let (a, b) = (vertices[k], vertices[(k + 1) % n]);
                    let c = closest_on_segment(p, a, b);
                    let d2 = (p - c).norm_squared();
                    if d2 < best.0 {
                        best = (d2, c, k);
                    }
                    // Crossing number: edges straddling the horizontal line through p.
                    if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                        inside = !inside;
                    }
                }
                let (a, b) = (vertices[best.2], vertices[(best.2 + 1) % n]);
                let e = b - a;
                // Outward normal of the edge: right of the edge for a counter-clockwise polygon.
                let orientation = polygon_area(vertices).signum();
                let feature_normal = Vec2::new(e.y, -e.x).normalize() * orientation;
                signed_from_closest(p, best.1, inside, feature_normal)
            }
        }
    }

    /// Bounding box (x, y) of the region.
    pub(super) fn bounds(&self) -> (Vec2, Vec2) {
        match self {
            Profile::Disc { radius } => (Vec2::repeat(-radius), Vec2::repeat(*radius)),
            Profile::HalfDisc { radius } => (Vec2::new(-radius, 0.0), Vec2::repeat(*radius)),
            Profile::Polygon { vertices } => vertices.iter().fold(
                (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
                |(lo, hi), v| (lo.inf(v), hi.sup(v)),
            ),
        }
    }
}

/// `v / |v|` computed on `v` scaled by its largest component first, so that vectors near
/// the underflow threshold still give unit length; `None` for the zero vector.
#[inline]
pub(super) fn unit3(v: &Vec3) -> Option<Vec3> {
    let m = v.amax();
    (m > 0.0).then(|| {
        let s = v / m;
        s / s.norm()
    })
}

/// [`unit3`] in two dimensions.
#[inline]
pub(super) fn unit2(v: &Vec2) -> Option<Vec2> {
    let m = v.amax();
    (m > 0.0).then(|| {
        let s = v / m;
        s / s.norm()
    })
}

/// d and ∇d from the closest boundary point c; on the boundary the feature's outward normal.
#[inline]
pub(super) fn signed_from_closest(p: Vec2, c: Vec2, inside: bool, feature_normal: Vec2) -> (f64, Vec2) {
    let d = (p - c).norm();
    let away = unit2(&(p - c)).unwrap_or(feature_normal);
    if inside {
        (-d, -away)
    } else {
        (d, away)
    }
}

/// Signed area (positive counter-clockwise) \[m²\].
pub(super) fn polygon_area(v: &[Vec2]) -> f64 {
    let n = v.len();
    0.5 * (0..n).map(|k| v[k].perp(&v[(k + 1) % n])).sum::<f64>()
}

pub(super) fn validate_polygon(field: &str, v: &[Vec2]) -> Result<()> {
    if v.len() < 3 {
        return Err(DemError::invalid(
            field,
            format!("{} vertices", v.len()),
            "at least 3 vertices",
        ));
    }
    if let Some(k) = v.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return Err(DemError::invalid(
            field,
            format!("vertex {k} is {:?}", v[k]),
            "finite coordinates",
        ));
    }
    let n = v.len();
    for k in 0..n {
        if (v[k] - v[(k + 1) % n]).norm() == 0.0 {
            return Err(DemError::invalid(
                field,
                format!("vertices {k} and {} coincide", (k + 1) % n),
                "distinct consecutive vertices",
            ));
        }
    }
    let scale = v.iter().map(|p| p.norm()).fold(0.0, f64::max);
    if polygon_area(v).abs() <= 1e-12 * scale * scale {
        return Err(DemError::invalid(field, "zero area", "a polygon with non-zero area"));
    }
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp(&(b - o));
    for a in 0..n {
        for b in a + 1..n {
            if b == a + 1 || (a == 0 && b == n - 1) {
                continue;
            }
            let (p1, p2, q1, q2) = (v[a], v[(a + 1) % n], v[b], v[(b + 1) % n]);
            let d1 = cross(q1, q2, p1) * cross(q1, q2, p2);
            let d2 = cross(p1, p2, q1) * cross(p1, p2, q2);
            if d1 <= 0.0 && d2 <= 0.0 {
                return Err(DemError::invalid(
                    field,
                    format!("edges {a} and {b} cross"),
                    "a simple polygon (no crossing edges)",
                ));
            }
        }
    }
    Ok(())
}
