//! The geometric-multigrid hierarchy of the pressure operator and the CG solve it
//! preconditions: coarsening, restriction, prolongation, the V-cycle.

use super::*;

/// The multigrid hierarchy of a fine operator.
#[derive(Debug, Clone)]
pub struct Multigrid {
    /// Levels, finest first.
    pub levels: Vec<Level>,
    /// Which axes each level halved relative to the previous one.
    halved: Vec<[bool; 3]>,
    /// Whether A is singular (no Dirichlet face): solutions and residuals are kept at zero mean.
    pub singular: bool,
    /// The vectors of a solve, sized with the hierarchy and reused by every solve.
    buffers: SolveBuffers,
}

/// The vectors of a multigrid-preconditioned CG solve (every entry written before it is read
/// in each solve, so reusing them changes no bit).
#[derive(Debug, Clone, Default)]
struct SolveBuffers {
    /// The V-cycle's per-level vectors.
    work: Workspace,
    /// The right-hand side with the inactive cells zeroed (or its mean removed).
    rhs: Vec<f64>,
    /// Residual r, preconditioned residual z, direction p and A p.
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// Per-plane partial sums of the dot products.
    partials: Vec<f64>,
    /// The cells left out of the solve.
    inactive: Inactive,
}

impl Multigrid {
    /// Builds the hierarchy: halve every even axis of length ≥ 4 until no axis can be halved
    /// or the level has at most `COARSEST` (64) cells.
    pub fn new(fine: Level, singular: bool) -> Self {
        let mut levels = vec![fine];
        let mut halved = vec![[false; 3]];
        loop {
            let last = levels.last().expect("one level");
            let cut = [0, 1, 2].map(|a| last.dims[a] % 2 == 0 && last.dims[a] >= 4);
            if !cut.iter().any(|&c| c) || last.len() <= COARSEST {
                break;
            }
            let coarse = coarsen(last, cut);
            levels.push(coarse);
            halved.push(cut);
        }
        let n = levels[0].len();
        let mut mg = Multigrid {
            levels,
            halved,
            singular,
            buffers: SolveBuffers::default(),
        };
        mg.buffers = SolveBuffers {
            work: Workspace::new(&mg),
            rhs: vec![0.0; n],
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
            partials: Vec::with_capacity(mg.levels[0].dims[2]),
            inactive: Inactive::default(),
        };
        mg
    }

    /// Re-discretises the hierarchy for new fine-level face coefficients, in place: `fill`
    /// writes every k_f of level 0 ([`Level::k`]), then each level's diagonal and the coarse
    /// levels' coefficients are recomputed (the same bits as a new hierarchy, no allocation).
    pub fn update_coefficients(&mut self, fill: impl FnOnce(&mut [Vec<f64>; 3])) {
        fill(&mut self.levels[0].k);
        self.levels[0].compute_diagonal();
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            coarsen_into(&fine[l - 1], self.halved[l], &mut coarse[0]);
        }
    }

    /// z = M⁻¹ r: one V-cycle from zero.
    fn precondition(&self, r: &mut Vec<f64>, z: &mut Vec<f64>, work: &mut Workspace) {
        std::mem::swap(r, &mut work.rhs[0]);
        self.cycle(0, work);
        std::mem::swap(r, &mut work.rhs[0]);
        std::mem::swap(z, &mut work.x[0]);
    }

    fn cycle(&self, l: usize, w: &mut Workspace) {
        let level = &self.levels[l];
        let last = l + 1 == self.levels.len();
        if last || !level.colourable() {
            w.x[l].iter_mut().for_each(|v| *v = 0.0);
        }
        if last {
            for s in 0..COARSE_SWEEPS {
                let (x, rhs, scratch) = (&mut w.x[l], &w.rhs[l], &mut w.scratch[l]);
                level.smooth(x, rhs, s % 2 == 1, scratch);
            }
            return;
        }
        let mut sweeps = SWEEPS;
        if level.colourable() {
            level.smooth_from_zero(&mut w.x[l], &w.rhs[l]);
            sweeps -= 1;
        }
        for _ in 0..sweeps {
            level.smooth(&mut w.x[l], &w.rhs[l], false, &mut w.scratch[l]);
        }
        level.residual(&w.x[l], &w.rhs[l], &mut w.scratch[l]);
        let (fine_part, coarse_part) = w.rhs.split_at_mut(l + 1);
        restrict(&w.scratch[l], level.dims, self.halved[l + 1], &mut coarse_part[0]);
        let _ = fine_part;
        self.cycle(l + 1, w);
        let (xf, xc) = w.x.split_at_mut(l + 1);
        prolong_add(&xc[0], self.levels[l + 1].dims, self.halved[l + 1], &mut xf[l]);
        for _ in 0..SWEEPS {
            level.smooth(&mut w.x[l], &w.rhs[l], true, &mut w.scratch[l]);
        }
    }

    /// Solves A φ = b to ‖b − Aφ‖ ≤ `tolerance` ‖b‖, starting from `phi` (warm start).
    /// Returns the iterations taken; refuses to return an unconverged answer.
    pub fn solve(&mut self, b: &[f64], phi: &mut [f64], tolerance: f64, max_iterations: usize) -> Result<SolveReport> {
        let mut buffers = std::mem::take(&mut self.buffers);
        let report = self.solve_with(&mut buffers, b, phi, tolerance, max_iterations);
        self.buffers = buffers;
        report
    }

    /// Length: one preconditioned CG loop; its reductions run in a fixed order over fixed
    /// planes (what makes the iterate the same bits on any thread count), and kept in one body
    /// that order reads top to bottom.
    fn solve_with(
        &self,
        buffers: &mut SolveBuffers,
        b: &[f64],
        phi: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<SolveReport> {
        let started = std::time::Instant::now();
        let SolveBuffers {
            work,
            rhs,
            r,
            z,
            p,
            q,
            partials,
            inactive,
        } = buffers;
        let fine = &self.levels[0];
        let plane = fine.dims[0] * fine.dims[1];
        inactive.refresh(fine);
        rhs.copy_from_slice(b);
        if self.singular {
            inactive.remove_mean(rhs, plane, partials);
        } else {
            inactive.zero(rhs);
        }
        inactive.zero(phi);
        let norm_b = dot(rhs, rhs, plane, partials).sqrt();
        if norm_b == 0.0 {
            phi.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveReport {
                iterations: 0,
                relative_residual: 0.0,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        fine.apply(phi, r);
        for (ri, bi) in r.iter_mut().zip(rhs.iter()) {
            *ri = bi - *ri;
        }
        let mut rz = 0.0;
        let mut rr = dot(r, r, plane, partials);
        for it in 0..=max_iterations {
            let res = rr.sqrt() / norm_b;
            if !res.is_finite() {
                break;
            }
            if res <= tolerance {
                if self.singular {
                    inactive.remove_mean(phi, plane, partials);
                } else {
                    inactive.zero(phi);
                }
                // The recurrence's residual must stay near the true one. Rounding alone
                // separates them when a warm start is large against a small source (1e-4
                // seen); a system without solution (gas cells cut off from every outlet with
                // a net source) drives φ so far that the true residual is of order one.
                fine.apply(phi, q);
                let true_res = rhs
                    .iter()
                    .zip(q.iter())
                    .map(|(b, a)| (b - a) * (b - a))
                    .sum::<f64>()
                    .sqrt()
                    / norm_b;
                if true_res.is_nan() || true_res > 1e-2 {
                    return Err(DemError::Unstable {
                        step: 0,
                        stage: "pressure solve",
                        detail: format!(
                            "the pressure equation has no solution: true relative residual {true_res:.3e} after {it} iterations (gas cells cut off from every outlet with a net source, e.g. a pocket closed by walls)"
                        ),
                    });
                }
                return Ok(SolveReport {
                    iterations: it,
                    relative_residual: res,
                    seconds: started.elapsed().as_secs_f64(),
                });
            }
            if it == max_iterations {
                return Err(DemError::Unstable {
                    step: 0,
                    stage: "pressure solve",
                    detail: format!(
                        "no convergence: relative residual {res:.3e} after {it} iterations (tolerance {tolerance:.1e}); if walls seal gas off from every outlet while its volume changes, the pressure equation has no solution"
                    ),
                });
            }
            self.precondition(r, z, work);
            if self.singular {
                inactive.remove_mean(z, plane, partials);
            } else {
                inactive.zero(z);
            }
            let rz_new = dot(r, z, plane, partials);
            if it == 0 {
                p.copy_from_slice(z);
            } else {
                let beta = rz_new / rz;
                p.par_iter_mut()
                    .zip(z.par_iter())
                    .with_min_len(MIN_TASK_CELLS)
                    .for_each(|(pi, zi)| *pi = zi + beta * *pi);
            }
            rz = rz_new;
            let alpha = rz / fine.apply_dot(p, q, partials);
            phi.par_iter_mut()
                .zip(p.par_iter())
                .with_min_len(MIN_TASK_CELLS)
                .for_each(|(x, pi)| *x += alpha * pi);
            // r −= α q, with r·r for the next test summed as `dot` sums (the same bits).
            r.par_chunks_mut(plane)
                .zip(q.par_chunks(plane))
                .with_min_len(min_planes(plane))
                .map(|(rs, qs)| {
                    for (ri, qi) in rs.iter_mut().zip(qs) {
                        *ri -= alpha * qi;
                    }
                    rs.iter().map(|v| v * v).sum::<f64>()
                })
                .collect_into_vec(partials);
            rr = partials.iter().sum();
        }
        Err(DemError::Unstable {
            step: 0,
            stage: "pressure solve",
            detail: "the residual is not finite (NaN or infinite pressure coefficients or sources)".into(),
        })
    }
}

/// Per-level vectors of a V-cycle.
#[derive(Debug, Clone, Default)]
struct Workspace {
    x: Vec<Vec<f64>>,
    rhs: Vec<Vec<f64>>,
    scratch: Vec<Vec<f64>>,
}

impl Workspace {
    fn new(mg: &Multigrid) -> Self {
        let sizes: Vec<usize> = mg.levels.iter().map(Level::len).collect();
        Workspace {
            x: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            rhs: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            scratch: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }
}

/// The coarse dims and the factor per axis.
pub(super) fn coarse_dims(dims: [usize; 3], cut: [bool; 3]) -> [usize; 3] {
    [0, 1, 2].map(|a| if cut[a] { dims[a] / 2 } else { dims[a] })
}

/// Re-discretises on the grid with the `cut` axes halved (see [`coarsen_into`]).
pub(super) fn coarsen(fine: &Level, cut: [bool; 3]) -> Level {
    let mut coarse = Level::zeros(coarse_dims(fine.dims, cut), fine.periodic);
    coarsen_into(fine, cut, &mut coarse);
    coarse
}

/// Writes `coarse` (dims `coarse_dims(fine.dims, cut)`) from `fine`: a coarse face's c is the
/// mean of the fine faces it covers; k = c / H² picks up the factor 4 of a halved axis normal
/// to it.
pub(super) fn coarsen_into(fine: &Level, cut: [bool; 3], coarse: &mut Level) {
    let cd = coarse_dims(fine.dims, cut);
    debug_assert_eq!(cd, coarse.dims);
    let f = [0, 1, 2].map(|a| if cut[a] { 2 } else { 1 });
    for a in 0..3 {
        let mut fd = fine.dims;
        fd[a] += 1;
        let mut dd = cd;
        dd[a] += 1;
        let out = &mut coarse.k[a];
        for kk in 0..dd[2] {
            for j in 0..dd[1] {
                for i in 0..dd[0] {
                    let idx = [i, j, kk];
                    // Fine faces on this coarse face: along a the same plane (index × factor),
                    // across it the f × f children.
                    let mut sum = 0.0;
                    let mut count = 0.0;
                    let ranges = [0, 1, 2].map(|b| {
                        if b == a {
                            (idx[b] * f[b], idx[b] * f[b] + 1)
                        } else {
                            (idx[b] * f[b], idx[b] * f[b] + f[b])
                        }
                    });
                    for fk in ranges[2].0..ranges[2].1 {
                        for fj in ranges[1].0..ranges[1].1 {
                            for fi in ranges[0].0..ranges[0].1 {
                                sum += fine.k[a][fi + fd[0] * (fj + fd[1] * fk)];
                                count += 1.0;
                            }
                        }
                    }
                    // k = c/H²: the mean of k_fine = c/h², divided by f_a² for a halved normal.
                    out[i + dd[0] * (j + dd[1] * kk)] = sum / count / (f[a] * f[a]) as f64;
                }
            }
        }
    }
    coarse.compute_diagonal();
}

/// Coarse residual = mean of the fine children.
pub(super) fn restrict(fine: &[f64], fd: [usize; 3], cut: [bool; 3], coarse: &mut [f64]) {
    let cd = coarse_dims(fd, cut);
    let f = [0, 1, 2].map(|a| if cut[a] { 2 } else { 1 });
    let children = (f[0] * f[1] * f[2]) as f64;
    coarse
        .par_chunks_mut(cd[0] * cd[1])
        .enumerate()
        .with_min_len(min_planes(cd[0] * cd[1]))
        .for_each(|(kk, plane)| {
            for j in 0..cd[1] {
                for i in 0..cd[0] {
                    let mut s = 0.0;
                    for dk in 0..f[2] {
                        for dj in 0..f[1] {
                            for di in 0..f[0] {
                                s += fine[(i * f[0] + di) + fd[0] * ((j * f[1] + dj) + fd[1] * (kk * f[2] + dk))];
                            }
                        }
                    }
                    plane[i + cd[0] * j] = s / children;
                }
            }
        });
}

/// fine += coarse value of the parent (piecewise constant).
pub(super) fn prolong_add(coarse: &[f64], cd: [usize; 3], cut: [bool; 3], fine: &mut [f64]) {
    let f = [0, 1, 2].map(|a| if cut[a] { 2 } else { 1 });
    let fd = [cd[0] * f[0], cd[1] * f[1], cd[2] * f[2]];
    // Parent index along an axis: i >> 1 where the axis was halved, i where it was not.
    let shift = cut.map(usize::from);
    fine.par_chunks_mut(fd[0] * fd[1])
        .enumerate()
        .with_min_len(min_planes(fd[0] * fd[1]))
        .for_each(|(kk, plane)| {
            for (j, row) in plane.chunks_exact_mut(fd[0]).enumerate() {
                let parents = &coarse[cd[0] * ((j >> shift[1]) + cd[1] * (kk >> shift[2]))..][..cd[0]];
                if shift[0] == 1 {
                    for (pair, &p) in row.chunks_exact_mut(2).zip(parents) {
                        pair[0] += p;
                        pair[1] += p;
                    }
                } else {
                    for (v, &p) in row.iter_mut().zip(parents) {
                        *v += p;
                    }
                }
            }
        });
}
