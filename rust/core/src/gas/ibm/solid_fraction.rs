//! The solid fraction α of a cubic control volume from the wall's signed distance: the exact
//! volume cut by a plane (Scardovelli & Zaleski), refined by subdivision near curved
//! surfaces.

use super::*;

/// Volume of the unit cube below the plane m·x = α, for m sorted ascending, m ≥ 0, Σ m = 1
/// \[-\] (Scardovelli & Zaleski 2000, eq. 2.6 of the 3-D case), written so that no case
/// divides by a vanishing m₁ (the differences it divides are smaller than m₁).
pub(super) fn volume_below(m: [f64; 3], alpha: f64) -> f64 {
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= 1.0 {
        return 1.0;
    }
    if alpha > 0.5 {
        return 1.0 - volume_below(m, 1.0 - alpha);
    }
    let [m1, m2, m3] = m;
    let m12 = m1 + m2;
    // α³ − (α − m1)³ = m1 · a3.
    let b = alpha - m1;
    let a3 = alpha * alpha + alpha * b + b * b;
    if alpha < m1 {
        alpha * alpha * alpha / (6.0 * m1 * m2 * m3)
    } else if alpha < m2 {
        (alpha * b + m1 * m1 / 3.0) / (2.0 * m2 * m3)
    } else if alpha < m12.min(m3) {
        let t = alpha - m2;
        (a3 - t * t * t / m1) / (6.0 * m2 * m3)
    } else if m12 <= m3 {
        (alpha - 0.5 * m12) / m3
    } else {
        // m3 ≤ α ≤ 1/2 < m12: the three corners beyond the plane all cut off.
        let (t2, t3) = (alpha - m2, alpha - m3);
        (a3 - (t2 * t2 * t2 + t3 * t3 * t3) / m1) / (6.0 * m2 * m3)
    }
}

/// Solid fraction \[-\] of the cube of side `h` \[m\] centred where φ = `value` \[m\] with
/// gradient `gradient` \[-\], φ taken linear over the cube (exact for planes).
pub fn cube_solid_fraction(value: f64, gradient: Vec3, h: f64) -> f64 {
    let m = gradient.abs();
    let s = m.x + m.y + m.z;
    if s.is_nan() || s <= 1e-300 {
        return if value > 0.0 { 1.0 } else { 0.0 };
    }
    let mut sorted = [m.x / s, m.y / s, m.z / s];
    sorted.sort_by(f64::total_cmp);
    // Solid where m̂·ξ > 1/2 − φ/(h s) in cube coordinates ξ ∈ [0, 1]³ (axes flipped so that
    // m̂ ≥ 0); by the cube's symmetry its volume is V(1/2 + φ/(h s)).
    volume_below(sorted, 0.5 + value / (h * s))
}

/// The walls at one time, as one solid: φ = max over the walls, and which wall that is.
pub(super) struct Solid<'a> {
    /// All the walls; `placed` names those of the solid.
    pub(super) walls: &'a [Wall],
    /// (index into `walls`, pose, whether displaced) of each wall of the solid.
    pub(super) placed: &'a [(usize, Pose, bool)],
    pub(super) lipschitz: f64,
}

impl<'a> Solid<'a> {
    /// Wall `k` of the solid at its pose.
    #[inline]
    pub(super) fn wall(&self, k: usize) -> PlacedWall<'a> {
        let (w, pose, displaced) = self.placed[k];
        PlacedWall::from_parts(&self.walls[w], pose, displaced)
    }

    #[inline]
    pub(super) fn evaluate(&self, x: &Vec3) -> (Evaluation, usize) {
        let mut best = (self.wall(0).evaluate(x), 0);
        for w in 1..self.placed.len() {
            let e = self.wall(w).evaluate(x);
            if e.value > best.0.value {
                best = (e, w);
            }
        }
        best
    }

    /// Solid fraction of the cube of side `h` centred at `c`, where the walls give `e`.
    pub(super) fn fraction_from(&self, c: &Vec3, h: f64, subdivisions: u32, e: Evaluation) -> f64 {
        let reach = 0.5 * 3f64.sqrt() * h * self.lipschitz;
        if e.value >= reach {
            return 1.0;
        }
        if e.value <= -reach {
            return 0.0;
        }
        if subdivisions == 0 {
            if self.placed.len() == 1 {
                return cube_solid_fraction(e.value, e.gradient, h);
            }
            // Walls that touch without overlapping (a punch in its die) fill the leaf
            // together: their fractions add (overlaps are clipped at 1).
            let total: f64 = (0..self.placed.len())
                .map(|w| {
                    let e = self.wall(w).evaluate(c);
                    if e.value <= -reach {
                        0.0
                    } else {
                        cube_solid_fraction(e.value, e.gradient, h)
                    }
                })
                .sum();
            return total.min(1.0);
        }
        let q = 0.25 * h;
        let mut sum = 0.0;
        for corner in 0..8 {
            let s = |a: usize| if corner >> a & 1 == 1 { q } else { -q };
            let x = c + Vec3::new(s(0), s(1), s(2));
            let (e, _) = self.evaluate(&x);
            sum += self.fraction_from(&x, 0.5 * h, subdivisions - 1, e);
        }
        0.125 * sum
    }
}
