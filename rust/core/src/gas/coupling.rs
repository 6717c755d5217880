//! Gas–particle coupling (docs/method.md §2): the mapping between particles and cells, the void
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
use crate::lanes::Vec3;
use rayon::prelude::*;

/// The 8 cells and weights of a point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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

/// Whether a particle is part of a packing, from its particle–particle contacts: two or more
/// (one is a particle in flight in a binary collision or touching down; a cut through a random
/// packing leaves 3 % of the particles at its faces with one contact or none).
pub fn in_packing(contacts: u32) -> bool {
    contacts >= 2
}

/// Relative gradient |∇s| h / s of the solid fraction, gathered at the particle, on cells of
/// two diameters above which a particle in a packing starts to sample the packing up the
/// gradient, and the width over which the sample reaches its full distance. Inside the random
/// packing of the tests the noise gives a median 0.017 and a 99th percentile 0.055 on 2 d cells
/// (0.06 and 0.18 on 1 d cells: it grows as (d/h)^{3/2}, the particles per cell going as
/// (h/d)³, and so does the onset); a free surface gives ≈ 1 on any cells.
pub const SURFACE_GRADIENT: (f64, f64) = (0.05, 0.05);

/// How far up the solid-fraction gradient a particle at a packing's surface samples the
/// packing \[cells\]: beyond the reach of the cloud-in-cell spread and gather (one cell
/// each), so the sample sees the packing whole.
pub const SURFACE_REACH: f64 = 2.0;

/// The void fraction of the packing a particle belongs to (docs/coupling.md).
///
/// On cells of a few diameters, the cloud-in-cell void fraction spreads a packing's sharp
/// surface over about two cells, and the closure β(ε)/(1 − ε) and the conversion of drag into
/// pressure gradient (1/ε²) are both convex in 1 − ε, so each end of a bed loses about 0.8 h of
/// its depth (8 % of a 40 d bed on 2 d cells). A particle in a packing ([`in_packing`]) takes
/// its closure at the packing's void fraction ε_pk: the solid fraction s = 1 − ε sampled at
/// x + 2 h g ∇s/|∇s| (g rising smoothly from 0 to 1 over [`SURFACE_GRADIENT`] of the relative
/// gradient |∇s| h / s), never below its own — the packing's interior where the particle sits
/// in its surface, its own place inside — weighted by (1 − s_o/s_pk)², s_o sampled 4 h the
/// other way: all of it at a surface, little at an interface between two packings. The gas solver converts its drag into pressure gradient
/// as the faces where the packing was sampled would, wherever the drag lands
/// ([`crate::gas::GasSolver::step`]).
#[derive(Debug, Clone, Default)]
pub struct PackedSurface {
    /// Solid fraction of the drag's void fraction, 1 − ε \[-\].
    solid: Vec<f64>,
    /// ∇s by central differences \[1/m\].
    gradient: Vec<Vec3>,
    /// Mean of ε_f^−2 over the cell's six faces, ε_f from the equations' void fraction \[-\].
    conversion: Vec<f64>,
}

impl PackedSurface {
    /// The fields on `grid` from the drag's void fraction `open_void` and the equations' `void`
    /// \[-\] per cell.
    pub fn new(grid: &Grid, open_void: &[f64], void: &[f64]) -> Self {
        let mut surface = PackedSurface::default();
        surface.refresh(grid, open_void, void);
        surface
    }

    /// [`PackedSurface::new`] in place, reusing the fields' buffers.
    pub fn refresh(&mut self, grid: &Grid, open_void: &[f64], void: &[f64]) {
        let PackedSurface {
            solid,
            gradient,
            conversion,
        } = self;
        solid.clear();
        solid.extend(open_void.iter().map(|e| 1.0 - e));
        let [nx, ny, _] = grid.cells;
        let n = grid.cell_count();
        gradient.resize(n, Vec3::zeros());
        conversion.resize(n, 0.0);
        let neighbour = |idx: [usize; 3], a: usize, up: bool| -> Option<usize> {
            let n = grid.cells[a];
            let mut x = idx;
            if up {
                if x[a] + 1 < n {
                    x[a] += 1;
                } else if grid.periodic(a) {
                    x[a] = 0;
                } else {
                    return None;
                }
            } else if x[a] > 0 {
                x[a] -= 1;
            } else if grid.periodic(a) {
                x[a] = n - 1;
            } else {
                return None;
            }
            Some(grid.cell(x[0], x[1], x[2]))
        };
        let h = grid.spacing;
        let solid = &*solid;
        // Planes in parallel; each cell's values depend on its neighbours only (no sums across
        // cells), so the split changes no bit.
        gradient
            .par_chunks_mut(nx * ny)
            .zip(conversion.par_chunks_mut(nx * ny))
            .enumerate()
            .for_each(|(k, (gradients, conversions))| {
                for j in 0..ny {
                    for i in 0..nx {
                        let idx = [i, j, k];
                        let c = grid.cell(i, j, k);
                        let mut g = Vec3::zeros();
                        let mut q = 0.0;
                        for a in 0..3 {
                            let (lo, hi) = (neighbour(idx, a, false), neighbour(idx, a, true));
                            let (s_lo, s_hi) = (lo.map_or(solid[c], |n| solid[n]), hi.map_or(solid[c], |n| solid[n]));
                            let span = if lo.is_some() && hi.is_some() { 2.0 } else { 1.0 };
                            g[a] = (s_hi - s_lo) / (span * h);
                            let face = |other: Option<usize>| other.map_or(void[c], |n| 0.5 * (void[c] + void[n]));
                            q += (face(lo).powi(-2) + face(hi).powi(-2)) / 6.0;
                        }
                        gradients[i + nx * j] = g;
                        conversions[i + nx * j] = q;
                    }
                }
            });
    }

    /// (ε_pk \[-\], q_pk \[-\]) of a particle in a packing, of diameter `d` \[m\] at `x` \[m\]
    /// with stencil `s` and gathered void fraction `void` \[-\]; `sample_weights` turns a stencil
    /// into the one the drag gathers with (open weights next to walls). q_pk is the mean of
    /// ε_f^−2 over the faces where the packing is sampled, the conversion of drag into pressure
    /// gradient the particle would have inside its packing: ε_pk^−2 where the packing is
    /// uniform, noise and all as the faces around a particle inside a packing convert it.
    pub fn packing_void(
        &self,
        grid: &Grid,
        s: &Stencil,
        x: &Vec3,
        d: f64,
        void: f64,
        sample_weights: impl Fn(&mut Stencil),
    ) -> (f64, f64, f64) {
        let h = grid.spacing;
        let own_solid = 1.0 - void;
        let gather = |st: &Stencil, f: &[f64]| -> f64 {
            st.cells.iter().zip(&st.weights).map(|(&c, &w)| w * f[c as usize]).sum()
        };
        let grad = s
            .cells
            .iter()
            .zip(&s.weights)
            .fold(Vec3::zeros(), |acc, (&c, &w)| acc + self.gradient[c as usize] * w);
        let norm = grad.norm();
        let relative = norm * h / own_solid.max(1e-12);
        let onset = SURFACE_GRADIENT.0 * (2.0 * d / h).powf(1.5);
        let t = ((relative - onset) / SURFACE_GRADIENT.1).clamp(0.0, 1.0);
        let reach = t * t * (3.0 - 2.0 * t);
        if reach <= 0.0 {
            return (void, 0.0, 0.0);
        }
        let step = grad * (SURFACE_REACH * h * reach / norm);
        let sample = |y: Vec3| {
            let mut sy = stencil(grid, &y);
            sample_weights(&mut sy);
            sy
        };
        let (inward, outward) = (sample(x + step), sample(x - grad * (2.0 * SURFACE_REACH * h / norm)));
        let (dense, other) = (
            gather(&inward, &self.solid).max(own_solid),
            gather(&outward, &self.solid),
        );
        // A surface (gas on the other side, sampled 4 h out, past the smeared cells of a
        // particle deep in them) takes all of it; an interface between two packings as much as
        // the smooth void fraction loses there, (contrast)².
        let contrast = (1.0 - other / dense.max(1e-12)).clamp(0.0, 1.0);
        let surface = contrast * contrast;
        (
            void - surface * (dense - own_solid),
            gather(&inward, &self.conversion),
            reach * surface,
        )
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
        // docs/verification.md C1: the seed at ε = 0.4, U = 0.01 m/s: Ergun −dp/dz = β u / ε with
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
        // docs/verification.md C6: Ergun/Wen–Yu = 1.15 at ε = 0.8 as Re → 0.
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
