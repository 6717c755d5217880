//! The direct alternative to the multigrid-preconditioned CG: a sparse Cholesky
//! factorisation of the pressure operator (faer), its symbolic analysis reused.

use super::*;

/// The alternative direct solver: a sparse Cholesky factorisation (faer) of A, whose symbolic
/// analysis (ordering and elimination tree) is computed once per grid and reused for every
/// numeric factorisation as the coefficients change. A singular A (no Dirichlet face) is made
/// definite by fixing the mean through one extra diagonal entry on cell 0.
pub struct CholeskySolver {
    symbolic: faer::sparse::linalg::solvers::SymbolicLlt<usize>,
    dims: [usize; 3],
}

impl std::fmt::Debug for CholeskySolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CholeskySolver({:?})", self.dims)
    }
}

/// The lower triangle of A as triplets (column-major friendly), with `pin` added to the
/// diagonal of cell `pinned`, and 1 on the diagonal of uncoupled cells (φ = 0 there).
pub(super) fn lower_triplets(level: &Level, pin: f64, pinned: usize) -> Vec<faer::sparse::Triplet<usize, usize, f64>> {
    use faer::sparse::Triplet;
    let [nx, ny, nz] = level.dims;
    let mut t = Vec::with_capacity(level.len() * 4);
    for kk in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = i + nx * (j + ny * kk);
                let d = if level.diag_eff[c] == 0.0 {
                    1.0
                } else {
                    level.diag_eff[c]
                };
                t.push(Triplet::new(c, c, d + if c == pinned { pin } else { 0.0 }));
                let mut push = |nb: usize, k: f64| {
                    if nb != c {
                        let (r, col) = if nb > c { (nb, c) } else { (c, nb) };
                        t.push(Triplet::new(r, col, -k));
                    }
                };
                // Each coupling once, from its lower face.
                let (lo, _) = level.face_pair(0, i, j, kk);
                if i > 0 {
                    push(c - 1, level.k[0][lo]);
                } else if level.periodic[0] && nx > 1 {
                    push(c + nx - 1, level.k[0][lo]);
                }
                let (lo, _) = level.face_pair(1, i, j, kk);
                if j > 0 {
                    push(c - nx, level.k[1][lo]);
                } else if level.periodic[1] && ny > 1 {
                    push(c + nx * (ny - 1), level.k[1][lo]);
                }
                let (lo, _) = level.face_pair(2, i, j, kk);
                if kk > 0 {
                    push(c - nx * ny, level.k[2][lo]);
                } else if level.periodic[2] && nz > 1 {
                    push(c + nx * ny * (nz - 1), level.k[2][lo]);
                }
            }
        }
    }
    t
}

impl CholeskySolver {
    /// The symbolic analysis of the 7-point pattern of `level`.
    pub fn new(level: &Level) -> Result<Self> {
        let n = level.len();
        let a = faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &lower_triplets(level, 1.0, 0))
            .map_err(|e| DemError::invalid("pressure solver", format!("{e:?}"), "a valid sparse pattern"))?;
        let symbolic = faer::sparse::linalg::solvers::SymbolicLlt::try_new(a.symbolic(), faer::Side::Lower)
            .map_err(|e| DemError::invalid("pressure solver", format!("{e:?}"), "a factorisable pattern"))?;
        Ok(CholeskySolver {
            symbolic,
            dims: level.dims,
        })
    }

    /// Factorises A of `level` (same pattern) and solves A φ = b; `singular` as for
    /// [`Multigrid`]. Returns the relative residual.
    pub fn solve(&self, level: &Level, singular: bool, b: &[f64], phi: &mut [f64]) -> Result<SolveReport> {
        use faer::linalg::solvers::SolveCore;
        let started = std::time::Instant::now();
        let n = level.len();
        let plane = level.dims[0] * level.dims[1];
        let inactive = Inactive::of(level);
        let mut partials = Vec::new();
        let mut rhs = b.to_vec();
        if singular {
            inactive.remove_mean(&mut rhs, plane, &mut partials);
        } else {
            inactive.zero(&mut rhs);
        }
        let pinned = (0..n).find(|&c| level.diag_eff[c] != 0.0).unwrap_or(0);
        let pin = if singular {
            level.diag_eff[pinned].max(1e-300)
        } else {
            0.0
        };
        let a =
            faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &lower_triplets(level, pin, pinned))
                .map_err(|e| DemError::invalid("pressure solver", format!("{e:?}"), "a valid sparse pattern"))?;
        let llt = faer::sparse::linalg::solvers::Llt::try_new_with_symbolic(
            self.symbolic.clone(),
            a.as_ref(),
            faer::Side::Lower,
        )
        .map_err(|e| DemError::Unstable {
            step: 0,
            stage: "pressure solve",
            detail: format!("Cholesky factorisation failed: {e:?}"),
        })?;
        let mut x = faer::Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
        llt.solve_in_place_with_conj(faer::Conj::No, x.as_mut());
        for (p, i) in phi.iter_mut().zip(0..n) {
            *p = x[(i, 0)];
        }
        if singular {
            inactive.remove_mean(phi, plane, &mut partials);
        } else {
            inactive.zero(phi);
        }
        let mut r = vec![0.0; n];
        level.apply(phi, &mut r);
        for (ri, bi) in r.iter_mut().zip(&rhs) {
            *ri = bi - *ri;
        }
        let norm_b = dot(&rhs, &rhs, plane, &mut partials).sqrt();
        let res = if norm_b > 0.0 {
            dot(&r, &r, plane, &mut partials).sqrt() / norm_b
        } else {
            0.0
        };
        Ok(SolveReport {
            iterations: 1,
            relative_residual: res,
            seconds: started.elapsed().as_secs_f64(),
        })
    }
}
