//! The geometric-multigrid hierarchy of the pressure operator and the CG solve it
//! preconditions: coarsening, restriction, prolongation, the V-cycle.

use super::*;

/// The multigrid hierarchy of a fine operator.
#[derive(Debug, Clone)]
pub struct Multigrid {
    /// Levels, finest first.
    pub levels: Vec<Level>,
    /// Which axes each level halved relative to the previous one.
    pub(super) halved: Vec<[bool; 3]>,
    /// Whether A is singular (no Dirichlet face): solutions and residuals are kept at zero mean.
    pub singular: bool,
    /// The vectors of a solve, sized with the hierarchy and reused by every solve.
    buffers: SolveBuffers,
    /// Over ranks, the fewest cells per rank a level needs to be shared by planes
    /// ([`LevelShares`]); coarser levels run whole on every rank.
    pub(super) min_shared_cells: usize,
}

/// The fewest cells per rank for which a level of the hierarchy is shared by planes over the
/// ranks: below it the two plane exchanges of every smoothing pass cost more than the halved
/// sweep saves (a level of 24 × 24 × 40 cells' second level, 2,880 cells, is shared on two
/// ranks; its third, 360, is not).
pub(super) const MIN_SHARED_CELLS: usize = 1024;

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
            min_shared_cells: MIN_SHARED_CELLS,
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

    /// z = M⁻¹ r: one V-cycle from zero (over ranks, z on this rank's fine planes and the
    /// planes next to them).
    fn precondition(&self, r: &mut Vec<f64>, z: &mut Vec<f64>, work: &mut Workspace, share: &LevelShares<'_>) {
        std::mem::swap(r, &mut work.rhs[0]);
        self.cycle(0, work, share);
        std::mem::swap(r, &mut work.rhs[0]);
        std::mem::swap(z, &mut work.x[0]);
    }

    /// The V-cycle from level `l`: on the levels `share` splits, this rank's planes (their
    /// neighbours exchanged after every pass; the restriction onto the first level it does not
    /// split gathered whole), the coarser levels whole.
    fn cycle(&self, l: usize, w: &mut Workspace, share: &LevelShares<'_>) {
        let level = &self.levels[l];
        let last = l + 1 == self.levels.len();
        let planes = share.planes(l).unwrap_or_else(|| level.all_planes());
        let mut halo = |v: &mut [f64]| share.halo(l, v);
        if last || !level.colourable() {
            w.x[l].iter_mut().for_each(|v| *v = 0.0);
        }
        if last {
            for s in 0..COARSE_SWEEPS {
                let (x, rhs, scratch) = (&mut w.x[l], &w.rhs[l], &mut w.scratch[l]);
                level.smooth(x, rhs, s % 2 == 1, scratch, planes.clone(), &mut halo);
            }
            return;
        }
        let mut sweeps = SWEEPS;
        if level.colourable() {
            level.smooth_from_zero(&mut w.x[l], &w.rhs[l], planes.clone(), &mut halo);
            sweeps -= 1;
        }
        for _ in 0..sweeps {
            level.smooth(
                &mut w.x[l],
                &w.rhs[l],
                false,
                &mut w.scratch[l],
                planes.clone(),
                &mut halo,
            );
        }
        level.residual(&w.x[l], &w.rhs[l], &mut w.scratch[l], planes.clone());
        let cut = self.halved[l + 1];
        let coarse_planes = if cut[2] {
            planes.start / 2..planes.end / 2
        } else {
            planes.clone()
        };
        let (fine_part, coarse_part) = w.rhs.split_at_mut(l + 1);
        restrict(
            &w.scratch[l],
            level.dims,
            cut,
            &mut coarse_part[0],
            coarse_planes.clone(),
        );
        let _ = fine_part;
        share.gather_restriction(l + 1, &mut coarse_part[0], &self.levels[l + 1], coarse_planes);
        self.cycle(l + 1, w, share);
        let (xf, xc) = w.x.split_at_mut(l + 1);
        prolong_add(&xc[0], self.levels[l + 1].dims, cut, &mut xf[l], planes.clone());
        halo(&mut xf[l]);
        for _ in 0..SWEEPS {
            level.smooth(
                &mut w.x[l],
                &w.rhs[l],
                true,
                &mut w.scratch[l],
                planes.clone(),
                &mut halo,
            );
        }
    }

    /// Solves A φ = b to ‖b − Aφ‖ ≤ `tolerance` ‖b‖, starting from `phi` (warm start).
    /// Returns the iterations taken; refuses to return an unconverged answer.
    pub fn solve(&mut self, b: &[f64], phi: &mut [f64], tolerance: f64, max_iterations: usize) -> Result<SolveReport> {
        self.solve_over(b, phi, tolerance, max_iterations, &OneProcess)
    }

    /// The fine level's planes along z this rank owns in [`Self::solve_over`] (every plane in
    /// one process): the planes of the right-hand side the solve reads.
    pub fn own_planes(&self, ranks: &dyn GasOverRanks) -> Range<usize> {
        LevelShares::new(ranks, self).own()
    }

    /// [`Self::solve`] with the planes of the fine level and of the coarser levels down to
    /// [`MIN_SHARED_CELLS`] per rank shared over `ranks` ([`LevelShares`]): every rank passes
    /// the same `b` and `phi` and receives the same `phi`, bit for bit the one-process
    /// solution, in the same iterations.
    pub fn solve_over(
        &mut self,
        b: &[f64],
        phi: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
        ranks: &dyn GasOverRanks,
    ) -> Result<SolveReport> {
        let mut buffers = std::mem::take(&mut self.buffers);
        let share = LevelShares::new(ranks, self);
        let report = self.solve_with(&mut buffers, b, phi, tolerance, max_iterations, &share);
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
        share: &LevelShares<'_>,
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
        // Over ranks every vector of the loop below is this rank's on its planes (and, where
        // the operator reads them, the planes next to them), the right-hand side too (`b` is
        // read on them only); φ is gathered whole at the end.
        let own = share.cells();
        rhs[own.clone()].copy_from_slice(&b[own.clone()]);
        if self.singular {
            share.remove_mean(inactive, rhs, partials);
        } else {
            inactive.zero(rhs);
        }
        inactive.zero(phi);
        let norm_b = share.dot(&rhs[own.clone()], &rhs[own.clone()], partials).sqrt();
        if norm_b == 0.0 {
            phi.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveReport {
                iterations: 0,
                relative_residual: 0.0,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        fine.residual(phi, rhs, r, share.own());
        let mut rr = share.dot(&r[own.clone()], &r[own.clone()], partials);
        let mut rz = 0.0;
        for it in 0..=max_iterations {
            let res = rr.sqrt() / norm_b;
            if !res.is_finite() {
                break;
            }
            if res <= tolerance {
                share.gather(phi);
                if self.singular {
                    inactive.remove_mean(phi, plane, partials);
                } else {
                    inactive.zero(phi);
                }
                // The recurrence's residual must stay near the true one. Rounding alone
                // separates them when a warm start is large against a small source (1e-4
                // seen); a system without solution (gas cells cut off from every outlet with
                // a net source) drives φ so far that the true residual is of order one.
                fine.residual(phi, rhs, q, share.own());
                let true_res = share.dot(&q[own.clone()], &q[own.clone()], partials).sqrt() / norm_b;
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
            self.precondition(r, z, work, share);
            if self.singular {
                share.remove_mean(inactive, z, partials);
            } else {
                inactive.zero(z);
            }
            let rz_new = share.dot(&r[own.clone()], &z[own.clone()], partials);
            if it == 0 {
                p[own.clone()].copy_from_slice(&z[own.clone()]);
            } else {
                let beta = rz_new / rz;
                p[own.clone()]
                    .par_iter_mut()
                    .zip(z[own.clone()].par_iter())
                    .with_min_len(MIN_TASK_CELLS)
                    .for_each(|(pi, zi)| *pi = zi + beta * *pi);
            }
            rz = rz_new;
            share.halo(0, p);
            fine.apply_dot_in(p, q, partials, share.own());
            let alpha = rz / share.sum(partials);
            phi[own.clone()]
                .par_iter_mut()
                .zip(p[own.clone()].par_iter())
                .with_min_len(MIN_TASK_CELLS)
                .for_each(|(x, pi)| *x += alpha * pi);
            // r −= α q, with r·r for the next test summed as `dot` sums (the same bits).
            r[own.clone()]
                .par_chunks_mut(plane)
                .zip(q[own.clone()].par_chunks(plane))
                .with_min_len(min_planes(plane))
                .map(|(rs, qs)| {
                    for (ri, qi) in rs.iter_mut().zip(qs) {
                        *ri -= alpha * qi;
                    }
                    rs.iter().map(|v| v * v).sum::<f64>()
                })
                .collect_into_vec(partials);
            rr = share.sum(partials);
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

/// Coarse residual = mean of the fine children, on the coarse planes `planes`.
pub(super) fn restrict(fine: &[f64], fd: [usize; 3], cut: [bool; 3], coarse: &mut [f64], planes: Range<usize>) {
    let cd = coarse_dims(fd, cut);
    let f = [0, 1, 2].map(|a| if cut[a] { 2 } else { 1 });
    let children = (f[0] * f[1] * f[2]) as f64;
    let first = planes.start;
    coarse[planes.start * cd[0] * cd[1]..planes.end * cd[0] * cd[1]]
        .par_chunks_mut(cd[0] * cd[1])
        .enumerate()
        .with_min_len(min_planes(cd[0] * cd[1]))
        .for_each(|(kk, plane)| {
            let kk = first + kk;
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

/// fine += coarse value of the parent (piecewise constant), on the fine planes `planes`.
pub(super) fn prolong_add(coarse: &[f64], cd: [usize; 3], cut: [bool; 3], fine: &mut [f64], planes: Range<usize>) {
    let f = [0, 1, 2].map(|a| if cut[a] { 2 } else { 1 });
    let fd = [cd[0] * f[0], cd[1] * f[1], cd[2] * f[2]];
    // Parent index along an axis: i >> 1 where the axis was halved, i where it was not.
    let shift = cut.map(usize::from);
    let first = planes.start;
    fine[planes.start * fd[0] * fd[1]..planes.end * fd[0] * fd[1]]
        .par_chunks_mut(fd[0] * fd[1])
        .enumerate()
        .with_min_len(min_planes(fd[0] * fd[1]))
        .for_each(|(kk, plane)| {
            let kk = first + kk;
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

/// How a solve's levels are shared over the ranks (docs/parallel.md §4): on the fine level and
/// on each coarser one down to [`Multigrid::min_shared_cells`] per rank, each rank owns a
/// contiguous range of the planes along z, smooths, restricts and applies the operator on them
/// with the planes next to them exchanged after every pass, and every plane's partial sums are
/// gathered and added in plane order: the one-process arithmetic, bit for bit. A level's
/// ranges are the fine level's halved wherever the hierarchy halved z, so that a rank
/// restricts onto and prolongs from its own coarse planes; the fine ranges are therefore
/// multiples of two to the number of such halvings, and a level is shared only while that keeps
/// the fine level within a tenth of an even split (or no worse than sharing the fine level
/// alone). The restriction onto the first level not shared is gathered whole, and it and the
/// coarser levels run whole on every rank. One process owns every plane and exchanges nothing.
pub(super) struct LevelShares<'a> {
    ranks: &'a dyn GasOverRanks,
    /// The shared levels, finest first (empty in one process).
    levels: Vec<LevelShare>,
    /// The fine level's cells per plane and planes.
    plane: usize,
    planes: usize,
}

/// One shared level's planes: every rank's range, this rank's, cells per plane, whether z is
/// periodic.
struct LevelShare {
    shares: Vec<Range<usize>>,
    own: Range<usize>,
    plane: usize,
    periodic: bool,
}

impl<'a> LevelShares<'a> {
    pub(super) fn new(ranks: &'a dyn GasOverRanks, mg: &Multigrid) -> Self {
        let fine = &mg.levels[0];
        let (plane, planes) = (fine.dims[0] * fine.dims[1], fine.dims[2]);
        let (rank, size) = ranks.rank_and_size();
        // One process owns every plane (and allocates nothing: a gas step allocates nothing
        // after its first).
        if size == 1 {
            return LevelShares {
                ranks,
                levels: Vec::new(),
                plane,
                planes,
            };
        }
        let dims: Vec<[usize; 3]> = mg.levels.iter().map(|l| l.dims).collect();
        let (depth, unit) = shared_depth(&dims, &mg.halved, size, mg.min_shared_cells);
        let mut shares = plane_shares(planes, unit, size);
        let mut levels = Vec::with_capacity(depth);
        for (l, level) in mg.levels.iter().enumerate().take(depth) {
            if l > 0 && z_factor(&mg.halved, l) == 2 {
                shares = shares.iter().map(|r| r.start / 2..r.end / 2).collect();
            }
            levels.push(LevelShare {
                own: shares[rank].clone(),
                shares: shares.clone(),
                plane: level.dims[0] * level.dims[1],
                periodic: level.periodic[2],
            });
        }
        LevelShares {
            ranks,
            levels,
            plane,
            planes,
        }
    }

    fn one_process(&self) -> bool {
        self.levels.is_empty()
    }

    /// This rank's planes of level `l` where it is shared (every plane of the fine level in one
    /// process), else none.
    fn planes(&self, l: usize) -> Option<Range<usize>> {
        match self.levels.get(l) {
            Some(share) => Some(share.own.clone()),
            None if l == 0 => Some(0..self.planes),
            None => None,
        }
    }

    /// This rank's fine planes.
    fn own(&self) -> Range<usize> {
        self.planes(0).expect("the fine level")
    }

    /// This rank's fine cells.
    fn cells(&self) -> Range<usize> {
        let own = self.own();
        own.start * self.plane..own.end * self.plane
    }

    /// The planes next to this rank's of level `l` brought up to date from their owners (where
    /// `l` is shared).
    fn halo(&self, l: usize, v: &mut [f64]) {
        if let Some(share) = self.levels.get(l) {
            self.ranks
                .exchange_planes(v, share.plane, &share.shares, share.periodic);
        }
    }

    /// After the restriction onto level `l` (this rank's coarse `planes`): where `l` is the
    /// first level not shared, its right-hand side whole from every rank's.
    fn gather_restriction(&self, l: usize, v: &mut [f64], coarse: &Level, planes: Range<usize>) {
        if self.one_process() || l != self.levels.len() {
            return;
        }
        let plane = coarse.dims[0] * coarse.dims[1];
        let cells = planes.start * plane..planes.end * plane;
        self.ranks.gather_parts(&mut [v], &[vec![cells]]);
    }

    /// Σ of this rank's per-plane `partials` of the fine level and every other rank's, in
    /// plane order.
    fn sum(&self, partials: &[f64]) -> f64 {
        if self.one_process() {
            return partials.iter().sum();
        }
        let mut all = vec![0.0; self.planes];
        all[self.own()].copy_from_slice(partials);
        self.ranks.gather_parts(&mut [&mut all], &[vec![self.own()]]);
        all.iter().sum()
    }

    /// [`dot`] of this rank's parts `a`, `b` of two vectors, over every rank.
    fn dot(&self, a: &[f64], b: &[f64], partials: &mut Vec<f64>) -> f64 {
        dot_partials(a, b, self.plane, partials);
        self.sum(partials)
    }

    /// `v` whole from every rank's fine planes.
    fn gather(&self, v: &mut [f64]) {
        if !self.one_process() {
            self.ranks.gather_parts(&mut [v], &[vec![self.cells()]]);
        }
    }

    /// [`Inactive::remove_mean`] of a vector this rank holds on its planes: the sum over every
    /// rank's, the mean removed on this rank's.
    fn remove_mean(&self, inactive: &Inactive, v: &mut [f64], partials: &mut Vec<f64>) {
        if self.one_process() {
            inactive.remove_mean(v, self.plane, partials);
            return;
        }
        inactive.zero(v);
        let own = self.cells();
        v[own.clone()]
            .par_chunks(self.plane)
            .with_min_len(min_planes(self.plane))
            .map(|x| x.iter().sum::<f64>())
            .collect_into_vec(partials);
        let m = self.sum(partials) / inactive.active.max(1) as f64;
        v[own].iter_mut().for_each(|x| *x -= m);
        inactive.zero(v);
    }

    /// How many levels are shared (0 in one process).
    #[cfg(test)]
    pub(super) fn shared_levels(&self) -> usize {
        self.levels.len()
    }
}

/// How many levels of a hierarchy (`dims` finest first, `halved` the axes each level halved)
/// are shared by planes over `size` ranks, and the multiple of planes the fine level's ranges
/// must keep ([`LevelShares`]): the fine level always; each next one while it has
/// `min_shared_cells` a rank and two planes a rank, is not the coarsest, and the fine ranges'
/// larger multiple keeps the widest of them within a tenth of an even split (or no wider than
/// sharing the fine level alone makes it).
pub(super) fn shared_depth(
    dims: &[[usize; 3]],
    halved: &[[bool; 3]],
    size: usize,
    min_shared_cells: usize,
) -> (usize, usize) {
    let planes = dims[0][2];
    let widest = |unit: usize| {
        plane_shares(planes, unit, size)
            .iter()
            .map(|r| r.len())
            .max()
            .unwrap_or(0)
    };
    let allowed = widest(z_factor(halved, 1)).max((11 * planes).div_ceil(10 * size));
    let (mut depth, mut unit) = (1, z_factor(halved, 1));
    while depth + 1 < dims.len() {
        let level = dims[depth];
        let next = unit * z_factor(halved, depth + 1);
        if level.iter().product::<usize>() < min_shared_cells * size || level[2] < 2 * size || widest(next) > allowed {
            break;
        }
        (depth, unit) = (depth + 1, next);
    }
    (depth, unit)
}

/// How many of level l − 1's planes along z make one of level l's (2 where the hierarchy halved
/// z there, else 1; 1 past the coarsest level).
fn z_factor(halved: &[[bool; 3]], l: usize) -> usize {
    if halved.get(l).is_some_and(|c| c[2]) {
        2
    } else {
        1
    }
}

/// The planes of each of `size` ranks of a level of `planes` planes: contiguous, in rank order,
/// on multiples of `unit` planes, as even as that allows.
pub(super) fn plane_shares(planes: usize, unit: usize, size: usize) -> Vec<Range<usize>> {
    let units = planes.div_ceil(unit);
    let (base, extra) = (units / size, units % size);
    (0..size)
        .map(|r| {
            let start = r * base + r.min(extra);
            let end = start + base + usize::from(r < extra);
            (start * unit).min(planes)..(end * unit).min(planes)
        })
        .collect()
}
