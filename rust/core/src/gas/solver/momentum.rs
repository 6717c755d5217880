//! Stage 1 of a gas step, the momentum predictor (docs/method.md §3), and the advection and
//! diffusion stencils it evaluates face by face.
use super::*;

impl GasSolver {
    /// Stage 1, the momentum predictor: u* and a = ε¹/(ε¹ρ/Δt + K) of every face (into the
    /// scratch), with the drag implicit, then the immersed boundary's forcing and the box
    /// faces. Over ranks each rank predicts its share of each axis's slabs of planes (dealt out
    /// in turn) and the parts are gathered before the forcing (`ranks`; the slab a plane falls
    /// in changes no bit).
    pub(super) fn predict_momentum(&mut self, dt: f64, ranks: &dyn GasOverRanks) {
        let g = &self.config.grid;
        let GasScratch {
            previous_void,
            predicted,
            coefficient,
            carries,
            ..
        } = &mut self.scratch;
        let mut parts: [Vec<std::ops::Range<usize>>; 3] = Default::default();
        let (rank, size) = ranks.rank_and_size();
        for a in 0..3 {
            let dims = g.face_dims(a);
            let us = &mut predicted[a];
            us.clone_from(&self.velocity[a]);
            let aa = &mut coefficient[a];
            aa.clear();
            aa.resize(us.len(), 0.0);
            let predictor = Predictor {
                field: Fields {
                    grid: g,
                    u: &self.velocity,
                    eps_old: previous_void,
                    eps: &self.void_fraction,
                },
                drag: (&self.k_cell, &self.kv_cell, &self.r_cell, &self.rv_cell),
                pressure: &self.pressure,
                immersed: self.immersed.as_ref(),
                density: self.config.density,
                viscosity: self.config.viscosity,
                gravity: self.config.gravity[a],
                dt,
                axis: a,
            };
            // Slabs of planes in parallel; within a slab each control-volume flux is evaluated
            // once and carried to the next face along x, y and z (the slab size changes no bit).
            let plane = dims[0] * dims[1];
            // Never shrunk: the axis with the most slabs keeps its buffers for the next step.
            let slabs = dims[2].div_ceil(PREDICTOR_SLAB);
            if carries.len() < slabs {
                carries.resize_with(slabs, Default::default);
            }
            let slab_len = PREDICTOR_SLAB * plane;
            let len = us.len();
            if size > 1 {
                parts[a] = (0..slabs)
                    .filter(|&slab| slab % size == rank)
                    .map(|slab| slab * slab_len..((slab + 1) * slab_len).min(len))
                    .collect();
            }
            us.par_chunks_mut(slab_len)
                .zip(aa.par_chunks_mut(slab_len))
                .zip(carries[..slabs].par_iter_mut())
                .enumerate()
                .filter(|(slab, _)| slab % size == rank)
                .for_each(|(slab, ((us, aa), carry))| predictor.slab(slab * PREDICTOR_SLAB, us, aa, carry));
        }
        if !ranks.is_one_process() {
            let [ux, uy, uz] = predicted;
            let [ax, ay, az] = coefficient;
            let parts = [0, 0, 1, 1, 2, 2].map(|a| parts[a].clone());
            ranks.gather_parts(&mut [ux, ax, uy, ay, uz, az], &parts);
        }
        for a in 0..3 {
            let (us, aa) = (&mut predicted[a], &mut coefficient[a]);
            if let Some(ibm) = &mut self.immersed {
                force_walls(ibm, g, a, &self.pressure, us, aa);
            }
            outlet_and_periodic_faces(g, a, us, aa);
        }
    }
}

/// What the predictor of one axis reads: the fields, the drag the particles spread to the
/// cells (K, K v̄, R, R v̄ per cell), the pressure, the walls, the gas's properties.
struct Predictor<'a> {
    field: Fields<'a>,
    drag: (&'a [f64], &'a [Vec3], &'a [f64], &'a [Vec3]),
    pressure: &'a [f64],
    immersed: Option<&'a ImmersedBoundary>,
    /// ρ \[kg/m³\], μ \[Pa s\], g along the axis \[m/s²\], the gas step \[s\].
    density: f64,
    viscosity: f64,
    gravity: f64,
    dt: f64,
    /// The axis of the faces.
    axis: usize,
}

impl Predictor<'_> {
    /// The predicted velocity u* \[m/s\] and a = ε¹/(ε¹ρ/Δt + K) \[m³ s kg⁻¹\] of the faces of
    /// the planes `k0..k0 + PREDICTOR_SLAB` (into `us`, `aa`, that slab's part), with the drag
    /// implicit:
    ///
    ///   (ε¹ρ/Δt + K) u* = ε⁰ρ u⁰/Δt − ρ A(u⁰) + D(u⁰) + ε¹ρ g − ε¹ ∇p⁰ + K v̄,
    ///
    /// each control-volume flux of A evaluated once and carried to the next face along x, y
    /// and z (`carry`: along z one per face of a plane, along y one per row). Faces inside a
    /// wall are left for the immersed boundary (u* = 0 there).
    #[inline(always)]
    fn slab(&self, k0: usize, us: &mut [f64], aa: &mut [f64], carry: &mut SlabCarries) {
        let (field, a) = (&self.field, self.axis);
        let g = field.grid;
        let dims = g.face_dims(a);
        let plane = dims[0] * dims[1];
        let (k_cell, kv_cell, r_cell, rv_cell) = self.drag;
        let (rho, mu, h, dt) = (self.density, self.viscosity, g.spacing, self.dt);
        let (carry_z, carry_y) = carry;
        carry_z.clear();
        carry_z.resize(plane, None);
        carry_y.clear();
        carry_y.resize(dims[0], None);
        for k in k0..(k0 + PREDICTOR_SLAB).min(dims[2]) {
            let base = (k - k0) * plane;
            carry_y.fill(None);
            for j in 0..dims[1] {
                let mut carry_x = None;
                for i in 0..dims[0] {
                    let idx = [i, j, k];
                    let (lo, hi) = field.face_cells(a, idx);
                    let ef1 = field.face_eps(field.eps, lo, hi);
                    let kf = face_drag(k_cell, r_cell, ef1, lo, hi);
                    let diag = ef1 * rho / dt + kf;
                    let at = i + dims[0] * j;
                    aa[base + at] = ef1 / diag;
                    let solved = field.solved(a, idx);
                    // Faces inside walls take the wall's velocity afterwards.
                    if !solved || self.immersed.is_some_and(|b| b.is_solid_face(a, g.face(a, i, j, k))) {
                        if solved {
                            us[base + at] = 0.0;
                        }
                        (carry_x, carry_y[i], carry_z[at]) = (None, None, None);
                        continue;
                    }
                    let (advection, highs) = field.advection_carrying(a, idx, [carry_x, carry_y[i], carry_z[at]]);
                    (carry_x, carry_y[i], carry_z[at]) = (Some(highs[0]), Some(highs[1]), Some(highs[2]));
                    let ef0 = field.face_eps(field.eps_old, lo, hi);
                    let kv = face_drag_velocity(kv_cell, rv_cell, a, ef1, lo, hi);
                    let dpdx = (self.pressure[hi.expect("solved face")] - self.pressure[lo.expect("solved face")]) / h;
                    let u0 = field.u[a][g.face(a, i, j, k)];
                    let rhs =
                        ef0 * rho * u0 / dt - rho * advection + mu * field.diffusion(a, idx) + ef1 * rho * self.gravity
                            - ef1 * dpdx
                            + kv;
                    us[base + at] = rhs / diag;
                }
            }
        }
    }
}

/// The immersed boundary's forcing of the faces of axis `a` ([`ImmersedBoundary::force`]):
/// faces in walls take the wall's velocity, the first gas faces the profile through it; the
/// pressure gradient \[Pa/m\] across a face is what the interpolated faces read.
fn force_walls(ibm: &mut ImmersedBoundary, g: &Grid, a: usize, pressure: &[f64], us: &mut [f64], aa: &mut [f64]) {
    let (dims, n_a) = (g.face_dims(a), g.cells[a]);
    let h = g.spacing;
    let stride = [1, dims[0], dims[0] * dims[1]][a];
    let periodic = g.periodic(a);
    let along = |f: usize| (f / stride) % dims[a];
    ibm.force(
        a,
        us,
        aa,
        |f| (along(f) > 0 && along(f) < n_a) || (periodic && along(f) == 0),
        |f| {
            let mut idx = [f % dims[0], (f / dims[0]) % dims[1], f / (dims[0] * dims[1])];
            idx[a] = along(f);
            match face_cells(g, a, idx) {
                (Some(lo), Some(hi)) => (pressure[hi] - pressure[lo]) / h,
                _ => 0.0,
            }
        },
    );
}

/// Planes of faces per parallel work item of the momentum predictor (fluxes are carried
/// from plane to plane within one; the results do not depend on it).
const PREDICTOR_SLAB: usize = 4;

/// Read access to the fields of a predictor, with the ghost values of the boundaries.
struct Fields<'a> {
    grid: &'a Grid,
    u: &'a [Vec<f64>; 3],
    eps_old: &'a [f64],
    eps: &'a [f64],
}

impl Fields<'_> {
    fn face_cells(&self, a: usize, idx: [usize; 3]) -> (Option<usize>, Option<usize>) {
        face_cells(self.grid, a, idx)
    }

    fn face_eps(&self, eps: &[f64], lo: Option<usize>, hi: Option<usize>) -> f64 {
        face_eps_of(eps, lo, hi)
    }

    /// Whether face `idx` normal to `a` is solved by the predictor (interior faces, and the
    /// first face of a periodic axis).
    fn solved(&self, a: usize, idx: [usize; 3]) -> bool {
        let i = idx[a];
        let n = self.grid.cells[a];
        if i > 0 && i < n {
            return true;
        }
        self.grid.periodic(a) && i == 0
    }

    /// u_a at face index `idx` (may lie outside along any axis): ghosts by the boundaries.
    #[inline(always)]
    fn u_at(&self, a: usize, idx: [isize; 3]) -> f64 {
        let g = self.grid;
        let mut id = idx;
        let mut scale = 1.0;
        let mut offset = 0.0;
        for b in 0..3 {
            let n = g.cells[b] as isize;
            if b == a {
                // Normal direction: faces 0..=n.
                if id[b] < 0 || id[b] > n {
                    if g.periodic(b) {
                        id[b] = id[b].rem_euclid(n);
                    } else {
                        let (boundary, wall_face) = if id[b] < 0 {
                            (g.boundaries[2 * b], 0)
                        } else {
                            (g.boundaries[2 * b + 1], n)
                        };
                        let mirror = 2 * wall_face - id[b];
                        match boundary {
                            Boundary::PressureOutlet { .. } => id[b] = wall_face,
                            _ => {
                                // Antisymmetric about the boundary value u(wall_face).
                                let mut at_wall = id;
                                at_wall[b] = wall_face;
                                let mut m = id;
                                m[b] = mirror.clamp(0, n);
                                return offset + scale * (2.0 * self.u_at(a, at_wall) - self.u_at(a, m));
                            }
                        }
                    }
                }
            } else if id[b] < 0 || id[b] >= n {
                if g.periodic(b) {
                    id[b] = id[b].rem_euclid(n);
                } else {
                    let (boundary, below) = if id[b] < 0 {
                        (g.boundaries[2 * b], true)
                    } else {
                        (g.boundaries[2 * b + 1], false)
                    };
                    let mirror = if below { -1 - id[b] } else { 2 * n - 1 - id[b] };
                    id[b] = mirror.clamp(0, n - 1);
                    match boundary {
                        Boundary::Wall { velocity } | Boundary::VelocityInlet { velocity } => {
                            offset = 2.0 * velocity[a] - offset;
                            scale = -scale;
                        }
                        Boundary::FreeSlip => {}
                        Boundary::PressureOutlet { .. } => {}
                        Boundary::Periodic => unreachable!(),
                    }
                }
            }
        }
        offset + scale * self.u[a][g.face(a, id[0] as usize, id[1] as usize, id[2] as usize)]
    }

    /// ε of cell `idx` (clamped into the box; periodic axes wrap).
    #[inline(always)]
    fn eps_cell(&self, idx: [isize; 3]) -> f64 {
        let g = self.grid;
        let mut id = [0usize; 3];
        for b in 0..3 {
            let n = g.cells[b] as isize;
            id[b] = if g.periodic(b) {
                idx[b].rem_euclid(n)
            } else {
                idx[b].clamp(0, n - 1)
            } as usize;
        }
        self.eps[g.cell(id[0], id[1], id[2])]
    }

    /// Whether the whole stencil of face `idx` normal to `a` (two faces or cells either way)
    /// lies inside the box, so that no ghost value is needed.
    #[inline(always)]
    fn deep_inside(&self, a: usize, idx: [usize; 3]) -> bool {
        (0..3).all(|b| {
            let n = self.grid.cells[b];
            if b == a {
                idx[b] >= 2 && idx[b] + 2 <= n
            } else {
                idx[b] >= 2 && idx[b] + 3 <= n
            }
        })
    }

    /// u_c at face index `x` read directly (the index must lie inside the box).
    #[inline(always)]
    fn u_direct(&self, c: usize, x: [isize; 3]) -> f64 {
        self.u[c][self.grid.face(c, x[0] as usize, x[1] as usize, x[2] as usize)]
    }

    /// ε of cell `x` read directly (the index must lie inside the box).
    #[inline(always)]
    fn eps_direct(&self, x: [isize; 3]) -> f64 {
        self.eps[self.grid.cell(x[0] as usize, x[1] as usize, x[2] as usize)]
    }

    /// ∇·(ε u u_a) at face `idx` normal to `a`, face by face (the predictor carries the
    /// fluxes instead, [`Fields::advection_carrying`]; this is its reference in the tests).
    #[cfg(test)]
    fn advection(&self, a: usize, idx: [usize; 3]) -> f64 {
        if self.deep_inside(a, idx) {
            return self.advection_with(a, idx, |c, x| self.u_direct(c, x), |x| self.eps_direct(x));
        }
        self.advection_with(a, idx, |c, x| self.u_at(c, x), |x| self.eps_cell(x))
    }

    /// ∇·(ε ∇u_a) at face `idx` normal to `a` (times μ by the caller).
    fn diffusion(&self, a: usize, idx: [usize; 3]) -> f64 {
        if self.deep_inside(a, idx) {
            return self.diffusion_with(a, idx, |c, x| self.u_direct(c, x), |x| self.eps_direct(x));
        }
        self.diffusion_with(a, idx, |c, x| self.u_at(c, x), |x| self.eps_cell(x))
    }

    /// The advection term, reading u and ε through the given accessors (ghost-aware, or
    /// direct for faces whose whole stencil lies inside).
    ///
    /// ρ⁻¹-free advection term ∇·(ε u u_a) at face `idx` normal to `a` (flux form, van Leer):
    /// Σ_b (F_b⁺ − F_b⁻)/h over the control volume's faces ([`Fields::cv_flux_with`]).
    #[cfg(test)]
    fn advection_with(
        &self,
        a: usize,
        idx: [usize; 3],
        u_at: impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let h = self.grid.spacing;
        let mut total = 0.0;
        for b in 0..3 {
            let high = self.cv_flux_with(a, b, idx, 1, &u_at, &eps_cell);
            let low = self.cv_flux_with(a, b, idx, 0, &u_at, &eps_cell);
            total += (high - low) / h;
        }
        total
    }

    /// [`Fields::advection`] with the low control-volume fluxes already known (`lows[b]`, the
    /// high flux of the previous face along b: the same face of the same control-volume
    /// edge, so the same bits), returning also this face's high fluxes. The predictor carries
    /// them along each axis, evaluating every flux once instead of twice.
    fn advection_carrying(&self, a: usize, idx: [usize; 3], lows: [Option<f64>; 3]) -> (f64, [f64; 3]) {
        let h = self.grid.spacing;
        let deep = self.deep_inside(a, idx);
        let flux = |b: usize, side: isize| {
            if deep {
                self.cv_flux_with(a, b, idx, side, &|c, x| self.u_direct(c, x), &|x| self.eps_direct(x))
            } else {
                self.cv_flux_with(a, b, idx, side, &|c, x| self.u_at(c, x), &|x| self.eps_cell(x))
            }
        };
        let mut total = 0.0;
        let mut highs = [0.0; 3];
        for b in 0..3 {
            highs[b] = flux(b, 1);
            let low = lows[b].unwrap_or_else(|| flux(b, 0));
            total += (highs[b] - low) / h;
        }
        (total, highs)
    }

    /// The advective flux F = m û_a through one face of the control volume of face `idx`
    /// normal to `a`: the face normal to `b` on the high (`side` 1) or low (`side` 0) side,
    /// with m = ε u_b the mass flux there \[m/s\] and û_a the van Leer reconstruction of u_a
    /// \[m/s\] from upwind (van Leer, J. Comput. Phys. 14, 1974).
    fn cv_flux_with(
        &self,
        a: usize,
        b: usize,
        idx: [usize; 3],
        side: isize,
        u_at: &impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: &impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let f = idx.map(|v| v as isize);
        let e = |d: isize| {
            let mut x = f;
            x[b] += d;
            x
        };
        // Mass flux ε u_b through the control-volume face.
        let mass = if b == a {
            // CV face at the centre of the cell between faces (f, f+1) for side = 1 and
            // (f−1, f) for side = 0: that cell has the lower face's index.
            let (p, q) = if side == 1 { (e(0), e(1)) } else { (e(-1), e(0)) };
            let eps = eps_cell(p);
            eps * 0.5 * (u_at(a, p) + u_at(a, q))
        } else {
            // CV edge between cells a−1 and a, at b-face index f_b + side.
            let mut lo = f;
            lo[a] -= 1;
            lo[b] += side;
            let mut hi = f;
            hi[b] += side;
            let mut cl = lo;
            cl[b] -= 1;
            let mut ch = hi;
            ch[b] -= 1;
            let el = 0.5 * (eps_cell(lo) + eps_cell(cl));
            let eh = 0.5 * (eps_cell(hi) + eps_cell(ch));
            0.5 * (el * u_at(b, lo) + eh * u_at(b, hi))
        };
        // Reconstruct u_a at the CV face between e(side − 1) and e(side).
        let (w, p, q) = if mass >= 0.0 {
            (e(side - 2), e(side - 1), e(side))
        } else {
            (e(side + 1), e(side), e(side - 1))
        };
        let (uw, up, uq) = (u_at(a, w), u_at(a, p), u_at(a, q));
        let denom = uq - up;
        let ratio = if denom.abs() > 1e-300 { (up - uw) / denom } else { 0.0 };
        let limiter = (ratio + ratio.abs()) / (1.0 + ratio.abs());
        mass * (up + 0.5 * limiter * (uq - up))
    }

    /// ∇·(ε ∇u_a) at face `idx` normal to `a` (times μ by the caller).
    fn diffusion_with(
        &self,
        a: usize,
        idx: [usize; 3],
        u_at: impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let h = self.grid.spacing;
        let f = idx.map(|v| v as isize);
        let u0 = u_at(a, f);
        let mut total = 0.0;
        for b in 0..3 {
            for side in [-1isize, 1] {
                let mut nb = f;
                nb[b] += side;
                let eps = if b == a {
                    let mut cell = f;
                    if side < 0 {
                        cell[a] -= 1;
                    }
                    eps_cell(cell)
                } else {
                    let mut c1 = f;
                    c1[a] -= 1;
                    let c2 = f;
                    let mut c3 = c1;
                    let mut c4 = c2;
                    c3[b] += side;
                    c4[b] += side;
                    0.25 * (eps_cell(c1) + eps_cell(c2) + eps_cell(c3) + eps_cell(c4))
                };
                total += eps * (u_at(a, nb) - u0) / (h * h);
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Face velocities in [−0.5, 0.5) and void fractions in [0.45, 0.75) from a seeded
    /// generator, and the generator to draw more.
    fn random_fields(g: &Grid, seed: u64) -> ([Vec<f64>; 3], Vec<f64>, impl FnMut() -> f64) {
        let mut s = seed;
        let mut rnd = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let u = [0, 1, 2].map(|a| (0..g.face_count(a)).map(|_| rnd()).collect::<Vec<f64>>());
        let eps: Vec<f64> = (0..g.cell_count()).map(|_| 0.6 + 0.3 * rnd()).collect();
        (u, eps, rnd)
    }

    /// The direct accessors of deep faces give the same bits as the ghost-aware ones.
    #[test]
    fn fast_and_ghost_aware_stencils_agree_bitwise() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        b[1] = Boundary::Periodic;
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        let g = Grid::new([7, 6, 8], 1e-3, [0.0; 3], b).unwrap();
        let (u, eps, _) = random_fields(&g, 7);
        let f = Fields {
            grid: &g,
            u: &u,
            eps_old: &eps,
            eps: &eps,
        };
        let mut deep = 0;
        for a in 0..3 {
            let d = g.face_dims(a);
            for k in 0..d[2] {
                for j in 0..d[1] {
                    for i in 0..d[0] {
                        let idx = [i, j, k];
                        if !f.deep_inside(a, idx) {
                            continue;
                        }
                        deep += 1;
                        let slow_adv = f.advection_with(a, idx, |c, x| f.u_at(c, x), |x| f.eps_cell(x));
                        let slow_dif = f.diffusion_with(a, idx, |c, x| f.u_at(c, x), |x| f.eps_cell(x));
                        assert_eq!(f.advection(a, idx).to_bits(), slow_adv.to_bits());
                        assert_eq!(f.diffusion(a, idx).to_bits(), slow_dif.to_bits());
                    }
                }
            }
        }
        assert!(deep > 20);
    }

    /// Carrying each control-volume flux to the next face along x, y and z, as the predictor
    /// does (with faces skipped as walls would), gives every face the bits of the
    /// face-by-face advection term, near every kind of boundary.
    #[test]
    fn carried_fluxes_give_the_bits_of_face_by_face_advection() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        b[1] = Boundary::Periodic;
        b[2] = Boundary::FreeSlip;
        b[4] = Boundary::VelocityInlet {
            velocity: Vec3::new(0.0, 0.0, 0.3),
        };
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        let g = Grid::new([7, 6, 9], 1e-3, [0.0; 3], b).unwrap();
        let (u, eps, mut rnd) = random_fields(&g, 11);
        let f = Fields {
            grid: &g,
            u: &u,
            eps_old: &eps,
            eps: &eps,
        };
        let mut checked = 0;
        for a in 0..3 {
            let d = g.face_dims(a);
            for k0 in (0..d[2]).step_by(PREDICTOR_SLAB) {
                let mut carry_z = vec![None; d[0] * d[1]];
                for k in k0..(k0 + PREDICTOR_SLAB).min(d[2]) {
                    let mut carry_y = vec![None; d[0]];
                    for j in 0..d[1] {
                        let mut carry_x = None;
                        for i in 0..d[0] {
                            let (idx, at) = ([i, j, k], i + d[0] * j);
                            if !f.solved(a, idx) || rnd() > 0.4 {
                                (carry_x, carry_y[i], carry_z[at]) = (None, None, None);
                                continue;
                            }
                            let (total, highs) = f.advection_carrying(a, idx, [carry_x, carry_y[i], carry_z[at]]);
                            (carry_x, carry_y[i], carry_z[at]) = (Some(highs[0]), Some(highs[1]), Some(highs[2]));
                            assert_eq!(total.to_bits(), f.advection(a, idx).to_bits(), "face {a} {idx:?}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 300, "{checked}");
    }
}
