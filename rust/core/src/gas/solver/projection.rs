//! Stages 2 and 3 of a gas step: the pressure equation, assembled and solved, and the
//! correction of the velocities and the pressure (docs/method.md §3).
use super::*;

impl GasSolver {
    /// Stages 2 and 3: the pressure equation −∇·(ε a ∇φ) = −(∇·(ε u*) + (ε¹ − ε⁰)/Δt), assembled and
    /// solved (warm-started from the last correction), then the correction u = u* − a ∇φ,
    /// p += φ, after which u* (in the scratch) is the new velocity. Over ranks the multigrid
    /// solve shares its fine level's planes (`ranks`; the same φ, bit for bit).
    pub(super) fn project(&mut self, dt: f64, step: u64, ranks: &dyn GasOverRanks) -> Result<()> {
        let g = &self.config.grid;
        let eps = &self.void_fraction;
        let GasScratch {
            previous_void,
            predicted,
            coefficient,
            rhs,
            pressure_level,
            multigrid,
            ..
        } = &mut self.scratch;
        let ibm = self.immersed.as_ref();
        let dirichlet = g
            .boundaries
            .iter()
            .any(|b| matches!(b, Boundary::PressureOutlet { .. }));
        let coefficients = |k_faces: &mut [Vec<f64>; 3]| pressure_coefficients(g, eps, coefficient, k_faces);
        let periodic = [g.periodic(0), g.periodic(1), g.periodic(2)];
        let phi = &mut self.correction;
        let solved = match self.config.pressure_solver {
            PressureSolver::MultigridCg => {
                let mg = multigrid.get_or_insert_with(|| Multigrid::new(Level::zeros(g.cells, periodic), !dirichlet));
                // Over ranks the source on this rank's planes only: the solve reads no other.
                let planes = mg.own_planes(ranks);
                pressure_source(g, eps, previous_void, predicted, ibm, dt, planes, rhs);
                // 2. The pressure equation, solved for the correction φ.
                mg.update_coefficients(coefficients);
                mg.solve_over(
                    rhs,
                    phi,
                    self.config.pressure_tolerance,
                    self.config.max_pressure_iterations,
                    ranks,
                )
            }
            PressureSolver::Cholesky => {
                pressure_source(g, eps, previous_void, predicted, ibm, dt, 0..g.cells[2], rhs);
                let level = pressure_level.get_or_insert_with(|| Level::zeros(g.cells, periodic));
                coefficients(&mut level.k);
                level.refresh_diagonal();
                if self.cholesky.is_none() {
                    self.cholesky = Some(std::sync::Arc::new(CholeskySolver::new(level)?));
                }
                let chol = self.cholesky.as_ref().expect("made above");
                chol.solve(level, !dirichlet, rhs, phi)
            }
        };
        self.last_solve = solved.map_err(|e| match e {
            DemError::Unstable { stage, detail, .. } => DemError::Unstable {
                step,
                stage,
                detail: format!("gas step {step}: {detail}"),
            },
            other => other,
        })?;
        check_cells(g, phi, step, "gas pressure", "pressure correction")?;
        // 3. Correction: u = u* − a ∇φ, p += φ.
        correct_velocities(g, coefficient, phi, predicted);
        for (p, d) in self.pressure.iter_mut().zip(phi.iter()) {
            *p += d;
        }
        if let Some(ibm) = &self.immersed {
            extend_pressure_into_walls(g, &ibm.excluded, &mut self.pressure);
        }
        std::mem::swap(&mut self.velocity, predicted);
        Ok(())
    }
}

/// The right-hand side of the pressure equation per cell \[1/s\],
///
///   b = −(∇·(ε¹ u*) + (ε¹ − ε⁰)/Δt),
///
/// from the void fractions `eps` (ε¹) and `eps_old` (ε⁰) \[-\], the predicted face velocities
/// `u_star` \[m/s\] (the flux of a face in a moving wall that of the mixture of gas and wall,
/// [`face_volume_flux`]) and the gas step `dt` \[s\]; 0 in the cells inside walls, which the
/// solve leaves out. Written on the planes along z `planes` only (a rank's, over ranks).
#[allow(clippy::too_many_arguments)]
fn pressure_source(
    g: &Grid,
    eps: &[f64],
    eps_old: &[f64],
    u_star: &[Vec<f64>; 3],
    ibm: Option<&ImmersedBoundary>,
    dt: f64,
    planes: std::ops::Range<usize>,
    rhs: &mut Vec<f64>,
) {
    let h = g.spacing;
    rhs.resize(g.cell_count(), 0.0);
    let [nx, ny, _] = g.cells;
    let cells = planes.start * nx * ny..planes.end * nx * ny;
    rhs[cells.clone()]
        .par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(dk, plane)| {
            let k = planes.start + dk;
            for j in 0..ny {
                for i in 0..nx {
                    let c = g.cell(i, j, k);
                    let mut div = 0.0;
                    for a in 0..3 {
                        let lo = [i, j, k];
                        let mut hi = [i, j, k];
                        hi[a] += 1;
                        let (flo, fhi) = (g.face(a, lo[0], lo[1], lo[2]), g.face(a, hi[0], hi[1], hi[2]));
                        let (clo, chi) = (face_cells(g, a, lo), face_cells(g, a, hi));
                        div += (face_volume_flux(eps, ibm, a, fhi, chi, u_star[a][fhi])
                            - face_volume_flux(eps, ibm, a, flo, clo, u_star[a][flo]))
                            / h;
                    }
                    plane[i + nx * j] = -(div + (eps[c] - eps_old[c]) / dt);
                }
            }
        });
    if let Some(ibm) = ibm {
        for (r, &out) in rhs[cells.clone()].iter_mut().zip(&ibm.excluded[cells]) {
            if out {
                *r = 0.0;
            }
        }
    }
}

/// The operator's face coefficients k_f \[m s kg⁻¹\] per axis: ε_f a_f / h² on interior
/// and periodic faces, twice that towards a prescribed pressure half a cell away, 0 on faces
/// with a prescribed velocity; `eps` the cells' ε \[-\], `a_coef` a = ε¹/(ε¹ρ/Δt + K) of the
/// faces \[m³ s kg⁻¹\].
fn pressure_coefficients(g: &Grid, eps: &[f64], a_coef: &[Vec<f64>; 3], k_faces: &mut [Vec<f64>; 3]) {
    let h = g.spacing;
    for a in 0..3 {
        for_each_face(g, a, &mut k_faces[a], |k_f, f, idx, (lo, hi)| {
            let c = face_eps_of(eps, lo, hi) * a_coef[a][f] / (h * h);
            *k_f = match g.box_face(a, idx) {
                None | Some(Boundary::Periodic) => c,
                Some(Boundary::PressureOutlet { .. }) => 2.0 * c,
                Some(_) => 0.0,
            };
        });
    }
}

/// The correction u −= a ∇φ of the face velocities `u` \[m/s\] by the pressure correction
/// `phi` \[Pa\] (φ = 0 at a prescribed pressure half a cell beyond the face; faces with a
/// prescribed velocity keep it); `a_coef` as [`pressure_coefficients`].
fn correct_velocities(g: &Grid, a_coef: &[Vec<f64>; 3], phi: &[f64], u: &mut [Vec<f64>; 3]) {
    let h = g.spacing;
    for a in 0..3 {
        let coef = &a_coef[a];
        for_each_face(g, a, &mut u[a], |u, f, idx, (lo, hi)| {
            let grad = match g.box_face(a, idx) {
                None | Some(Boundary::Periodic) => (phi[hi.expect("cell")] - phi[lo.expect("cell")]) / h,
                Some(Boundary::PressureOutlet { .. }) => match (lo, hi) {
                    (Some(c), None) => (0.0 - phi[c]) / (0.5 * h),
                    (None, Some(c)) => (phi[c] - 0.0) / (0.5 * h),
                    _ => 0.0,
                },
                Some(_) => return,
            };
            *u -= coef[f] * grad;
        });
    }
}
