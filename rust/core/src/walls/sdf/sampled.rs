//! Signed distance fields sampled on a grid, evaluated by trilinear interpolation.

use super::*;

/// Values of a signed distance function on a regular grid of nodes, x fastest; evaluated by
/// trilinear interpolation (value and the gradient of the interpolant, so the wall force is
/// the exact gradient of the interpolated potential and conserves energy).
///
/// Outside the grid the field continues as φ(c) − |x − c|, c the nearest point of the grid
/// box: the outside is taken as open space, so the grid must hold the whole surface.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledField {
    /// Position of node (0, 0, 0) \[m\].
    pub origin: Vec3,
    /// Node spacing h \[m\].
    pub spacing: f64,
    /// Nodes per axis (each ≥ 2).
    pub dims: [usize; 3],
    /// φ at the nodes \[m\], index i + nx (j + ny k).
    pub values: Vec<f64>,
}

impl SampledField {
    /// Builds and validates a sampled field.
    pub fn new(origin: [f64; 3], spacing: f64, dims: [usize; 3], values: Vec<f64>) -> Result<Self> {
        crate::error::require_finite3("sampled.origin", origin)?;
        crate::error::require_positive("sampled.spacing", spacing)?;
        if dims.iter().any(|&d| d < 2) {
            return Err(DemError::invalid(
                "sampled.values",
                format!("shape {dims:?}"),
                "at least 2 nodes per axis",
            ));
        }
        if values.len() != dims[0] * dims[1] * dims[2] {
            return Err(DemError::invalid(
                "sampled.values",
                format!("{} values for {dims:?} nodes", values.len()),
                "one value per node",
            ));
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(DemError::invalid(
                "sampled.values",
                format!("value {k} is {}", values[k]),
                "finite values",
            ));
        }
        Ok(SampledField {
            origin: Vec3::from(origin),
            spacing,
            dims,
            values,
        })
    }

    /// Samples `f` at every node of the grid with corner `origin` \[m\].
    pub fn from_function(origin: Vec3, spacing: f64, dims: [usize; 3], f: impl Fn(Vec3) -> f64) -> Self {
        let mut values = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    values.push(f(origin + Vec3::new(i as f64, j as f64, k as f64) * spacing));
                }
            }
        }
        SampledField {
            origin,
            spacing,
            dims,
            values,
        }
    }

    /// The box the nodes span \[m\].
    pub fn grid_box(&self) -> Aabb {
        let extent = Vec3::new(
            (self.dims[0] - 1) as f64,
            (self.dims[1] - 1) as f64,
            (self.dims[2] - 1) as f64,
        ) * self.spacing;
        Aabb {
            min: self.origin,
            max: self.origin + extent,
        }
    }

    #[inline]
    fn node(&self, i: usize, j: usize, k: usize) -> f64 {
        self.values[i + self.dims[0] * (j + self.dims[1] * k)]
    }

    /// Trilinear φ and its gradient inside the grid box.
    fn interpolate(&self, x: &Vec3) -> (f64, Vec3) {
        let s = (x - self.origin) / self.spacing;
        let mut cell = [0usize; 3];
        let mut t = [0.0; 3];
        for a in 0..3 {
            let c = (s[a].floor().max(0.0) as usize).min(self.dims[a] - 2);
            cell[a] = c;
            t[a] = s[a] - c as f64;
        }
        let [i, j, k] = cell;
        let c = |di: usize, dj: usize, dk: usize| self.node(i + di, j + dj, k + dk);
        let (tx, ty, tz) = (t[0], t[1], t[2]);
        // Interpolate along x, then y, then z; each derivative from the same corner values.
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(c(0, 0, 0), c(1, 0, 0), tx);
        let c10 = lerp(c(0, 1, 0), c(1, 1, 0), tx);
        let c01 = lerp(c(0, 0, 1), c(1, 0, 1), tx);
        let c11 = lerp(c(0, 1, 1), c(1, 1, 1), tx);
        let c0 = lerp(c00, c10, ty);
        let c1 = lerp(c01, c11, ty);
        let value = lerp(c0, c1, tz);
        let dz = c1 - c0;
        let dy = lerp(c10 - c00, c11 - c01, tz);
        let dx = lerp(
            lerp(c(1, 0, 0) - c(0, 0, 0), c(1, 1, 0) - c(0, 1, 0), ty),
            lerp(c(1, 0, 1) - c(0, 0, 1), c(1, 1, 1) - c(0, 1, 1), ty),
            tz,
        );
        (value, Vec3::new(dx, dy, dz) / self.spacing)
    }

    pub(super) fn evaluate(&self, x: &Vec3) -> Evaluation {
        let b = self.grid_box();
        let clamped = x.sup(&b.min).inf(&b.max);
        let (value, gradient) = self.interpolate(&clamped);
        let outside = (x - clamped).norm();
        if outside > 0.0 {
            Evaluation {
                value: value - outside,
                gradient: -(x - clamped) / outside,
            }
        } else {
            Evaluation { value, gradient }
        }
    }
}
