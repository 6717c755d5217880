//! The coupling stages of a gas step: the drag spread to the grid (before the predictor) and
//! the forces on the particles (after the correction), docs/coupling.md.
use super::*;

impl GasSolver {
    /// Drag coefficient of each particle, K_p = β V_p/(1 − ε_p) \[kg/s\], from the slip at the
    /// start of the step (β at the diameter of the original particles a coarse one stands
    /// for, [`ParticleView::drag_diameter`]); spread to cells as K \[kg m⁻³ s⁻¹\] and K v̄. A particle in a packing
    /// (docs/coupling.md) takes β at its packing's ε_pk and the slip in it, ε |u − v|/ε_pk,
    /// and is spread as R_p = K_p q_pk (q_pk the mean ε_f^−2 of the faces inside its
    /// packing), which a face converts with its own ε_f²: its share of the face's pressure
    /// drop, K U/ε_f², is then what it would be inside the packing, K_p q_pk U, however
    /// smeared the faces it lands on. Returns whether any particle has such a share.
    ///
    /// Length: one parallel pass over the particles (β, K_p, R_p) and one deterministic spread
    /// of each onto its stencil, in slot order; over processes the cells' sums are then added
    /// over them by `sums` (whether any particle is in a packing, and whether any has an R_p,
    /// asked of them all).
    pub(super) fn spread_drag(&mut self, particles: &ParticleView<'_>, sums: &dyn GasOverRanks) -> bool {
        let g = &self.config.grid;
        let n = g.cell_count();
        let rho = self.config.density;
        let mu = self.config.viscosity;
        let eps = &self.open_void_fraction;
        let cell_u = &mut self.scratch.cell_velocity;
        cell_velocities_into(g, &self.velocity, cell_u);
        let cell_u = &*cell_u;
        let drag = self.config.drag;
        let min_void = self.config.min_void_fraction;
        let packing_here = particles.contacts.iter().any(|&z| in_packing(z));
        let surface = (self.config.packed_surfaces && sums.on_any_rank(packing_here)).then(|| {
            self.scratch.packed_surface.refresh(g, eps, &self.void_fraction);
            &self.scratch.packed_surface
        });
        let immersed = self.immersed.as_ref();
        let sample_weights = |st: &mut Stencil| {
            if let Some(ibm) = immersed {
                open_weights(st, ibm.cell_solid(), &ibm.excluded);
            }
        };
        let kp = &mut self.scratch.particle_drag;
        self.stencils
            .par_iter()
            .zip(particles.velocities.par_iter().zip(particles.radii.par_iter()))
            .enumerate()
            .map(|(p, (s, (v, r)))| {
                let e = gather_scalar(s, eps).clamp(min_void, 1.0 - 1e-12);
                let u = gather_vector(s, cell_u);
                let d = 2.0 * r;
                let vol = std::f64::consts::PI / 6.0 * d * d * d;
                let d_drag = particles.drag_diameter(p, d);
                let packed = particles.contacts.get(p).is_some_and(|&z| in_packing(z));
                let Some(surface) = surface.filter(|_| packed) else {
                    let beta = drag.beta(e, (u - v).norm(), d_drag, rho, mu);
                    return (beta * vol / (1.0 - e), e, 0.0);
                };
                let (e_pk, q_pk, share) = surface.packing_void(g, s, &particles.positions[p], d, e, sample_weights);
                if share == 0.0 {
                    let beta = drag.beta(e, (u - v).norm(), d_drag, rho, mu);
                    return (beta * vol / (1.0 - e), e, 0.0);
                }
                let e_pk = e_pk.clamp(min_void, 1.0 - 1e-12);
                let k = drag.beta(e_pk, (u - v).norm() * e / e_pk, d_drag, rho, mu) * vol / (1.0 - e_pk);
                ((1.0 - share) * k, e_pk, share * k * q_pk)
            })
            .collect_into_vec(kp);
        self.drag_coefficient.clear();
        self.drag_coefficient.extend(kp.iter().map(|p| p.0));
        self.void_at_particle.clear();
        self.void_at_particle.extend(kp.iter().map(|p| p.1));
        let any_surface = sums.on_any_rank(kp.iter().any(|p| p.2 > 0.0));
        self.surface_resistance.clear();
        if any_surface {
            self.surface_resistance.extend(kp.iter().map(|p| p.2));
        }
        let (k_cell, kv_cell) = (&mut self.k_cell, &mut self.kv_cell);
        k_cell.clear();
        k_cell.resize(n, 0.0);
        kv_cell.clear();
        kv_cell.resize(n, Vec3::zeros());
        let (r_cell, rv_cell) = (&mut self.r_cell, &mut self.rv_cell);
        r_cell.clear();
        rv_cell.clear();
        if any_surface {
            r_cell.resize(n, 0.0);
            rv_cell.resize(n, Vec3::zeros());
        }
        if self.config.two_way {
            let inv_v = 1.0 / g.cell_volume();
            for (p, ((s, &kpi), v)) in self
                .stencils
                .iter()
                .zip(&self.drag_coefficient)
                .zip(particles.velocities)
                .enumerate()
            {
                let rp = self.surface_resistance.get(p).copied().unwrap_or(0.0);
                for (c, w) in s.cells.iter().zip(&s.weights) {
                    k_cell[*c as usize] += w * kpi * inv_v;
                    kv_cell[*c as usize] += v * (w * kpi * inv_v);
                    if rp > 0.0 {
                        r_cell[*c as usize] += w * rp * inv_v;
                        rv_cell[*c as usize] += v * (w * rp * inv_v);
                    }
                }
            }
            if !sums.is_one_process() {
                sum_drag_over_ranks(&mut self.scratch, k_cell, kv_cell, r_cell, rv_cell, sums);
            }
        }
        any_surface
    }

    /// Forces on the particles: drag with the new gas velocity, and −V ∇p. A particle in a
    /// packing (`packed`: some particle is) receives exactly what the faces took from the gas,
    /// R_p Σ_f ω_f ε_f² (u_f − v): the gather of the cells' face means of ε_f² u_f and ε_f²
    /// (`packed_faces`).
    pub(super) fn particle_forces(&mut self, particles: &ParticleView<'_>, packed: bool, forces: &mut [Vec3]) {
        let g = &self.config.grid;
        let scratch = &mut self.scratch;
        cell_velocities_into(g, &self.velocity, &mut scratch.cell_velocity);
        pressure_gradient_into(
            g,
            &self.pressure,
            self.immersed.as_ref(),
            &mut scratch.pressure_gradient,
        );
        if packed {
            packed_faces_into(g, &self.void_fraction, &self.velocity, &mut scratch.packed_faces);
        }
        let (cell_u, grad_p) = (&scratch.cell_velocity, &scratch.pressure_gradient);
        let packed_faces = packed.then_some(&scratch.packed_faces);
        let resistance = &self.surface_resistance;
        forces
            .par_iter_mut()
            .enumerate()
            .zip(self.stencils.par_iter())
            .zip(
                self.drag_coefficient
                    .par_iter()
                    .zip(particles.velocities.par_iter().zip(particles.radii.par_iter())),
            )
            .for_each(|(((p, f), s), (kp, (v, r)))| {
                let u = gather_vector(s, cell_u);
                let gp = gather_vector(s, grad_p);
                let vol = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
                *f = (u - v) * *kp - gp * vol;
                if let Some((eu, e2)) = packed_faces {
                    *f += surface_drag(s, eu, e2, v, resistance[p]);
                }
            });
    }
}

/// The cells' K, K v̄ (and R, R v̄ when some particle has an R_p) summed over the processes: one
/// row of 4 (or 8) numbers per cell, this process's touched cells sent.
fn sum_drag_over_ranks(
    scratch: &mut GasScratch,
    k_cell: &mut [f64],
    kv_cell: &mut [Vec3],
    r_cell: &mut [f64],
    rv_cell: &mut [Vec3],
    sums: &dyn GasOverRanks,
) {
    let width = if r_cell.is_empty() { 4 } else { 8 };
    let rows = &mut scratch.rows;
    rows.clear();
    rows.resize(width * k_cell.len(), 0.0);
    for (c, row) in rows.chunks_exact_mut(width).enumerate() {
        row[0] = k_cell[c];
        row[1..4].copy_from_slice(kv_cell[c].as_slice());
        if width == 8 {
            row[4] = r_cell[c];
            row[5..8].copy_from_slice(rv_cell[c].as_slice());
        }
    }
    let touched = &scratch.touched;
    sums.sum_over_ranks(rows, width * touched.start..width * touched.end);
    for (c, row) in rows.chunks_exact(width).enumerate() {
        k_cell[c] = row[0];
        kv_cell[c] = Vec3::new(row[1], row[2], row[3]);
        if width == 8 {
            r_cell[c] = row[4];
            rv_cell[c] = Vec3::new(row[5], row[6], row[7]);
        }
    }
}
