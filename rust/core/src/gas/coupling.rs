//! Gas–particle coupling (SPEC §2): the mapping between particles and cells, the void
//! fraction, and the drag closures.
//!
//! Mapping: cloud-in-cell (trilinear) weights on the cell centres. A particle's volume is
//! spread over the 8 cells around it, so the void fraction is smooth at Δx = 2d (the kernel is
//! two cells, four diameters wide) and conservative (the weights sum to one; near a box face
//! that is not periodic the interpolation point is clamped to the outer cell centres, which
//! folds the weight back inside). The same weights gather the gas velocity and pressure
//! gradient to a particle and spread its drag back to the cells, so the momentum exchanged
//! sums to zero exactly.

use crate::gas::grid::Grid;
use crate::Vec3;

/// The 8 cells and weights of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stencil {
    /// Cell indices.
    pub cells: [u32; 8],
    /// Weights, summing to 1.
    pub weights: [f64; 8],
}

/// The cloud-in-cell stencil of `x` \[m\] on `grid`.
pub fn stencil(grid: &Grid, x: &Vec3) -> Stencil {
    let mut lo = [0usize; 3];
    let mut hi = [0usize; 3];
    let mut t = [0.0; 3];
    for a in 0..3 {
        let n = grid.cells[a];
        // Position in units of cells, measured from the first cell centre.
        let s = (x[a] - grid.origin[a]) / grid.spacing - 0.5;
        if grid.periodic(a) {
            let f = s.floor();
            let base = (f as i64).rem_euclid(n as i64) as usize;
            lo[a] = base;
            hi[a] = (base + 1) % n;
            t[a] = s - f;
        } else if n == 1 {
            (lo[a], hi[a], t[a]) = (0, 0, 0.0);
        } else {
            let s = s.clamp(0.0, (n - 1) as f64);
            let base = (s.floor() as usize).min(n - 2);
            lo[a] = base;
            hi[a] = base + 1;
            t[a] = s - base as f64;
        }
    }
    let mut cells = [0u32; 8];
    let mut weights = [0.0; 8];
    for corner in 0..8 {
        let pick = |a: usize| corner >> a & 1 == 1;
        let (i, j, k) = (
            if pick(0) { hi[0] } else { lo[0] },
            if pick(1) { hi[1] } else { lo[1] },
            if pick(2) { hi[2] } else { lo[2] },
        );
        let w = (0..3).map(|a| if pick(a) { t[a] } else { 1.0 - t[a] }).product();
        cells[corner] = grid.cell(i, j, k) as u32;
        weights[corner] = w;
    }
    Stencil { cells, weights }
}

/// How β is chosen between the dense and the dilute closure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DragLaw {
    /// Gidaspow: Ergun for ε ≤ 0.8, Wen–Yu above (the seed's choice; β jumps at 0.8).
    Gidaspow,
    /// Ergun and Wen–Yu blended smoothly: φ = arctan(262.5 ((1 − ε) − 0.2))/π + 1/2,
    /// β = φ β_Ergun + (1 − φ) β_WenYu (Huilin & Gidaspow 2003).
    Blended,
}

/// Ergun: β = 150 (1−ε)² μ/(ε d²) + 1.75 (1−ε) ρ |Δu|/d \[kg m⁻³ s⁻¹\].
///
/// `void` ε \[-\], `slip` |u_f − v| \[m/s\], `diameter` d \[m\], `density` ρ_f \[kg/m³\],
/// `viscosity` μ_f \[Pa s\]. Reference: Ergun, Chem. Eng. Prog. 48 (1952).
pub fn beta_ergun(void: f64, slip: f64, diameter: f64, density: f64, viscosity: f64) -> f64 {
    let s = 1.0 - void;
    150.0 * s * s * viscosity / (void * diameter * diameter) + 1.75 * s * density * slip / diameter
}

/// Wen–Yu: β = ¾ C_d ε (1−ε) ρ |Δu| ε^−2.65 / d, C_d = 24/Re (1 + 0.15 Re^0.687) (Re ≤ 1000,
/// else 0.44), Re = ε ρ |Δu| d / μ. Arguments as [`beta_ergun`]. Reference: Wen & Yu, Chem.
/// Eng. Prog. Symp. Ser. 62 (1966).
pub fn beta_wen_yu(void: f64, slip: f64, diameter: f64, density: f64, viscosity: f64) -> f64 {
    let re = void * density * slip * diameter / viscosity;
    // ¾ C_d ρ |Δu| / d written with C_d Re (finite as Re → 0): C_d |Δu| = C_d Re μ/(ε ρ d).
    let cd_re = if re <= 1000.0 {
        24.0 * (1.0 + 0.15 * re.powf(0.687))
    } else {
        0.44 * re
    };
    0.75 * cd_re * viscosity / (void * density * diameter) * void * (1.0 - void) * density * void.powf(-2.65) / diameter
}

impl DragLaw {
    /// β \[kg m⁻³ s⁻¹\] (arguments as [`beta_ergun`]).
    pub fn beta(&self, void: f64, slip: f64, diameter: f64, density: f64, viscosity: f64) -> f64 {
        let ergun = || beta_ergun(void, slip, diameter, density, viscosity);
        let wen_yu = || beta_wen_yu(void, slip, diameter, density, viscosity);
        match self {
            DragLaw::Gidaspow => {
                if void <= 0.8 {
                    ergun()
                } else {
                    wen_yu()
                }
            }
            DragLaw::Blended => {
                let phi = (262.5 * ((1.0 - void) - 0.2)).atan() / std::f64::consts::PI + 0.5;
                phi * ergun() + (1.0 - phi) * wen_yu()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gas::grid::Boundary;

    #[test]
    fn stencil_weights_sum_to_one_and_interpolate_linear_fields() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        b[1] = Boundary::Periodic;
        let g = Grid::new([5, 4, 3], 0.1, [0.0; 3], b).unwrap();
        for x in [
            Vec3::new(0.23, 0.17, 0.11),
            Vec3::new(0.01, 0.39, 0.29),
            Vec3::new(0.49, 0.05, 0.15),
        ] {
            let s = stencil(&g, &x);
            assert!((s.weights.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            // A field linear in y (not periodic direction... y is periodic here): use z inside.
            let zc = |c: u32| {
                let k = c as usize / 20;
                (k as f64 + 0.5) * 0.1
            };
            let z: f64 = s.cells.iter().zip(&s.weights).map(|(&c, &w)| w * zc(c)).sum();
            if x.z > 0.05 && x.z < 0.25 {
                assert!((z - x.z).abs() < 1e-14, "{z} vs {}", x.z);
            }
        }
    }

    #[test]
    fn drag_closures_at_known_points() {
        // VERIFICATION C1: the seed at ε = 0.4, U = 0.01 m/s: Ergun −dp/dz = β u / ε with
        // u = U/ε, i.e. β U / ε² = 2437 Pa/m.
        let (d, rho, mu) = (250e-6, 1.0, 1.8e-5);
        let eps = 0.4;
        let u_slip = 0.01 / eps;
        let beta = beta_ergun(eps, u_slip, d, rho, mu);
        let dpdz = beta * 0.01 / (eps * eps);
        assert!((dpdz / 2437.0 - 1.0).abs() < 1e-3, "{dpdz}");
        // Wen–Yu at ε → 1 is single-particle Schiller–Naumann drag: the seed particle at its
        // terminal 1.3395 m/s (Re 18.6, C_d 2.732) carries its weight.
        let v = 1.3395;
        let vol = std::f64::consts::PI / 6.0 * d * d * d;
        let eps1 = 1.0 - 1e-9;
        let f = beta_wen_yu(eps1, v, d, rho, mu) / (1.0 - eps1) * v * vol;
        let weight = (1500.0 - 1.0) * vol * 9.81;
        assert!((f / weight - 1.0).abs() < 2e-3, "{}", f / weight);
    }

    #[test]
    fn blended_beta_is_continuous_and_gidaspow_jumps() {
        let (d, rho, mu, slip) = (250e-6, 1.0, 1.8e-5, 0.05);
        let (below, above) = (0.8 - 1e-9, 0.8 + 1e-9);
        let g = |e| DragLaw::Gidaspow.beta(e, slip, d, rho, mu);
        let b = |e| DragLaw::Blended.beta(e, slip, d, rho, mu);
        let jump = (g(below) / g(above) - 1.0).abs();
        assert!(jump > 0.05, "Gidaspow should jump at 0.8: {jump}");
        // VERIFICATION C6: Ergun/Wen–Yu = 1.15 at ε = 0.8 as Re → 0.
        let creeping =
            DragLaw::Gidaspow.beta(below, 1e-12, d, rho, mu) / DragLaw::Gidaspow.beta(above, 1e-12, d, rho, mu);
        assert!((creeping - 1.15).abs() < 0.01, "{creeping}");
        assert!((b(below) / b(above) - 1.0).abs() < 1e-6);
        // Continuity over a fine sweep: no step larger than the local slope allows.
        let mut prev = b(0.5);
        for k in 1..=4000 {
            let e = 0.5 + 0.45 * k as f64 / 4000.0;
            let now = b(e);
            assert!((now / prev - 1.0).abs() < 5e-3, "blended β jumps at ε = {e}");
            prev = now;
        }
    }
}
