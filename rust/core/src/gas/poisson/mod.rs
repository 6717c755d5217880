//! The variable-coefficient Poisson equation of the projection,
//!
//!   −∇·(c ∇φ) = b   on the cells,  c > 0 on the faces,
//!
//! discretised with the 7-point finite-volume stencil: (Aφ)_c = Σ_f k_f (φ_c − φ_nb), with
//! k_f = c_f / h_a² on interior and periodic faces, k_f = 0 on faces with a prescribed velocity
//! (Neumann) and k_f = 2 c_f / h_a² towards a prescribed pressure half a cell away (Dirichlet,
//! φ = 0 there). A is symmetric positive (semi-)definite.
//!
//! Solved by conjugate gradients preconditioned with one geometric-multigrid V-cycle
//! (cell-centred: coefficients re-discretised by averaging the fine faces that make a coarse
//! face, residuals restricted by averaging, corrections prolonged piecewise constant; symmetric
//! red–black Gauss–Seidel smoothing, or damped Jacobi where an odd periodic axis breaks the
//! colouring). Every reduction runs over fixed planes in order, so the result is the same bits
//! for any thread count. Warm-started from the previous solution by the caller.
//!
//! References: Trottenberg, Oosterlee & Schüller, Multigrid (2001), §2.8 (cell-centred
//! coarsening); Tatebe, Copper Mountain Conf. (1993) (MG-preconditioned CG).
//!
//! Files: the operator and its smoothers on one level (here), the multigrid hierarchy and the
//! preconditioned CG solve ([`multigrid`]), the direct solver ([`cholesky`]).

use crate::error::{DemError, Result};
use crate::gas::ranks::{GasOverRanks, OneProcess};
use rayon::prelude::*;
use std::ops::Range;

mod cholesky;
mod multigrid;

pub use cholesky::CholeskySolver;
pub use multigrid::Multigrid;

/// One level of the hierarchy: the operator on a grid of `dims` cells.
#[derive(Debug, Clone)]
pub struct Level {
    /// Cells per axis.
    pub dims: [usize; 3],
    /// Whether each axis is periodic.
    pub periodic: [bool; 3],
    /// k_f of the faces normal to each axis (face grids with one more node along the axis;
    /// for a periodic axis the last face repeats the first).
    pub k: [Vec<f64>; 3],
    /// Σ_f k_f of each cell.
    pub diag: Vec<f64>,
    /// The diagonal of A: `diag` less the faces by which a one-cell periodic axis couples a
    /// cell to itself.
    diag_eff: Vec<f64>,
    /// 1 / `diag_eff`, and 0 for the cells left out of the solve (diagonal 0).
    inv_diag: Vec<f64>,
}

impl Level {
    /// A level from its face coefficients k_f (face grids as in [`Level::k`]): c_f / h_a² on
    /// interior and periodic faces, 2 c_f / h_a² on Dirichlet box faces (which then enter the
    /// diagonal only), 0 on Neumann box faces.
    pub fn new(dims: [usize; 3], periodic: [bool; 3], k: [Vec<f64>; 3]) -> Self {
        let mut level = Level {
            dims,
            periodic,
            k,
            diag: vec![0.0; dims.iter().product()],
            diag_eff: vec![0.0; dims.iter().product()],
            inv_diag: vec![0.0; dims.iter().product()],
        };
        level.compute_diagonal();
        level
    }

    /// A level whose face coefficients are all zero, to be filled in place (then
    /// [`Level::refresh_diagonal`]).
    pub fn zeros(dims: [usize; 3], periodic: [bool; 3]) -> Self {
        let k = [0, 1, 2].map(|a| {
            let mut d = dims;
            d[a] += 1;
            vec![0.0; d.iter().product()]
        });
        Level::new(dims, periodic, k)
    }

    /// Recomputes the diagonal after the face coefficients `k` were changed in place.
    pub fn refresh_diagonal(&mut self) {
        self.compute_diagonal();
    }

    fn compute_diagonal(&mut self) {
        let [nx, ny, nz] = self.dims;
        for kk in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let c = i + nx * (j + ny * kk);
                    let mut d = 0.0;
                    for a in 0..3 {
                        let (lo, hi) = self.face_pair(a, i, j, kk);
                        d += self.k[a][lo] + self.k[a][hi];
                    }
                    self.diag[c] = d;
                    self.diag_eff[c] = d - self.self_coupling(i, j, kk);
                    self.inv_diag[c] = if self.diag_eff[c] > 0.0 {
                        1.0 / self.diag_eff[c]
                    } else {
                        0.0
                    };
                }
            }
        }
    }

    /// Indices of the low and high faces normal to `a` of cell (i, j, k).
    #[inline(always)]
    fn face_pair(&self, a: usize, i: usize, j: usize, k: usize) -> (usize, usize) {
        let [nx, ny, _] = self.dims;
        match a {
            0 => {
                let f = i + (nx + 1) * (j + ny * k);
                (f, f + 1)
            }
            1 => {
                let f = i + nx * (j + (ny + 1) * k);
                (f, f + nx)
            }
            _ => {
                let f = i + nx * (j + ny * k);
                (f, f + nx * ny)
            }
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// Whether the level has no cells.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// Σ_f k_f φ_nb over the neighbours of cell (i, j, k) that exist (interior or periodic).
    #[inline(always)]
    fn neighbour_sum(&self, phi: &[f64], i: usize, j: usize, kk: usize) -> f64 {
        if self.is_interior(i, j, kk) {
            return self.interior_sum(|c| phi[c], i, j, kk);
        }
        self.neighbour_sum_with(|c| phi[c], i, j, kk)
    }

    /// Whether cell (i, j, k) has all six neighbours inside the box.
    #[inline(always)]
    fn is_interior(&self, i: usize, j: usize, kk: usize) -> bool {
        let [nx, ny, nz] = self.dims;
        i > 0 && i + 1 < nx && j > 0 && j + 1 < ny && kk > 0 && kk + 1 < nz
    }

    /// [`Level::neighbour_sum`] of a cell with all six neighbours inside: no boundary tests.
    #[inline(always)]
    fn interior_sum(&self, phi: impl Fn(usize) -> f64, i: usize, j: usize, kk: usize) -> f64 {
        let [nx, ny, _] = self.dims;
        let plane = nx * ny;
        let c = i + nx * (j + ny * kk);
        let fx = i + (nx + 1) * (j + ny * kk);
        let fy = i + nx * (j + (ny + 1) * kk);
        let (kx, ky, kz) = (&self.k[0], &self.k[1], &self.k[2]);
        kx[fx] * phi(c - 1)
            + kx[fx + 1] * phi(c + 1)
            + ky[fy] * phi(c - nx)
            + ky[fy + nx] * phi(c + nx)
            + kz[c] * phi(c - plane)
            + kz[c + plane] * phi(c + plane)
    }

    /// [`Level::neighbour_sum`] reading φ through `phi`.
    #[inline(always)]
    fn neighbour_sum_with(&self, phi: impl Fn(usize) -> f64, i: usize, j: usize, kk: usize) -> f64 {
        let [nx, ny, nz] = self.dims;
        let c = i + nx * (j + ny * kk);
        let mut s = 0.0;
        // x
        let (lo, hi) = self.face_pair(0, i, j, kk);
        if i > 0 {
            s += self.k[0][lo] * phi(c - 1);
        } else if self.periodic[0] && nx > 1 {
            s += self.k[0][lo] * phi(c + nx - 1);
        }
        if i + 1 < nx {
            s += self.k[0][hi] * phi(c + 1);
        } else if self.periodic[0] && nx > 1 {
            s += self.k[0][hi] * phi(c + 1 - nx);
        }
        // y
        let (lo, hi) = self.face_pair(1, i, j, kk);
        if j > 0 {
            s += self.k[1][lo] * phi(c - nx);
        } else if self.periodic[1] && ny > 1 {
            s += self.k[1][lo] * phi(c + nx * (ny - 1));
        }
        if j + 1 < ny {
            s += self.k[1][hi] * phi(c + nx);
        } else if self.periodic[1] && ny > 1 {
            s += self.k[1][hi] * phi(c - nx * (ny - 1));
        }
        // z
        let plane = nx * ny;
        let (lo, hi) = self.face_pair(2, i, j, kk);
        if kk > 0 {
            s += self.k[2][lo] * phi(c - plane);
        } else if self.periodic[2] && nz > 1 {
            s += self.k[2][lo] * phi(c + plane * (nz - 1));
        }
        if kk + 1 < nz {
            s += self.k[2][hi] * phi(c + plane);
        } else if self.periodic[2] && nz > 1 {
            s += self.k[2][hi] * phi(c - plane * (nz - 1));
        }
        s
    }

    /// Calls `cell(c, Σ_f k_f φ_nb)` for the cells i = `first`, `first` + `step`, … of row
    /// (j, kk), φ read through `at`. The inner cells of an inner row (all six neighbours inside
    /// the box) take running offsets and no boundary tests; the row's end cells and every cell
    /// of a boundary row take [`Level::neighbour_sum_with`]. The sums have the same bits
    /// either way.
    #[inline(always)]
    fn row_sums(
        &self,
        at: impl Fn(usize) -> f64 + Copy,
        j: usize,
        kk: usize,
        first: usize,
        step: usize,
        mut cell: impl FnMut(usize, f64),
    ) {
        let [nx, ny, nz] = self.dims;
        let c0 = nx * (j + ny * kk);
        if !(j > 0 && j + 1 < ny && kk > 0 && kk + 1 < nz) {
            for i in (first..nx).step_by(step) {
                cell(c0 + i, self.neighbour_sum_with(at, i, j, kk));
            }
            return;
        }
        let plane = nx * ny;
        let (kx, ky, kz) = (&self.k[0], &self.k[1], &self.k[2]);
        let fx0 = (nx + 1) * (j + ny * kk);
        let fy0 = nx * (j + (ny + 1) * kk);
        let mut i = first;
        if i == 0 {
            cell(c0, self.neighbour_sum_with(at, 0, j, kk));
            i += step;
        }
        while i + 1 < nx {
            let (c, fx, fy) = (c0 + i, fx0 + i, fy0 + i);
            debug_assert!(fx + 1 < kx.len() && fy + nx < ky.len() && c + plane < kz.len());
            // SAFETY: 0 < i < nx − 1 in a row away from the y and z faces: c ± 1, c ± nx and
            // c ± plane are cells, fx + 1 an x face of this row, fy + nx a y face and c + plane
            // a z face (each face grid has one more layer along its axis).
            let sum = unsafe {
                kx.get_unchecked(fx) * at(c - 1)
                    + kx.get_unchecked(fx + 1) * at(c + 1)
                    + ky.get_unchecked(fy) * at(c - nx)
                    + ky.get_unchecked(fy + nx) * at(c + nx)
                    + kz.get_unchecked(c) * at(c - plane)
                    + kz.get_unchecked(c + plane) * at(c + plane)
            };
            cell(c, sum);
            i += step;
        }
        if i + 1 == nx && i > 0 {
            cell(c0 + i, self.neighbour_sum_with(at, i, j, kk));
        }
    }

    /// A periodic axis of one cell couples a cell to itself: its k cancels in A.
    #[inline(always)]
    fn self_coupling(&self, i: usize, j: usize, kk: usize) -> f64 {
        let mut s = 0.0;
        for a in 0..3 {
            if self.periodic[a] && self.dims[a] == 1 {
                let (lo, hi) = self.face_pair(a, i, j, kk);
                s += self.k[a][lo] + self.k[a][hi];
            }
        }
        s
    }

    /// out = A φ.
    pub fn apply(&self, phi: &[f64], out: &mut [f64]) {
        self.map_operator(phi, out, |_, a_phi| a_phi, None, self.all_planes());
    }

    /// Every plane of cells (along z) of this level.
    pub(crate) fn all_planes(&self) -> Range<usize> {
        0..self.dims[2]
    }

    /// out[c] = `value`(c, (A φ)_c) for every cell of the planes `planes` (φ read on them and
    /// the planes next to them), over planes in parallel; with `partials`, returns Σ φ·out of
    /// those planes summed as [`dot`] sums (their per-plane sums kept there), else 0.
    fn map_operator(
        &self,
        phi: &[f64],
        out: &mut [f64],
        value: impl Fn(usize, f64) -> f64 + Sync,
        partials: Option<&mut Vec<f64>>,
        planes: Range<usize>,
    ) -> f64 {
        let [nx, ny, _] = self.dims;
        assert!(phi.len() == self.len() && out.len() == self.len());
        let first = planes.start;
        // SAFETY (the reads): `row_sums` reads only cells of this level, and phi has them all.
        let read = |n: usize| unsafe { *phi.get_unchecked(n) };
        let diag = &self.diag_eff[..];
        let fill = |kk: usize, plane: &mut [f64]| {
            let base = kk * nx * ny;
            for j in 0..ny {
                // SAFETY: `row_sums` visits cells c of plane kk only.
                self.row_sums(read, j, kk, 0, 1, |c, sum| unsafe {
                    *plane.get_unchecked_mut(c - base) = value(c, diag.get_unchecked(c) * read(c) - sum);
                });
            }
        };
        let planes = out[planes.start * nx * ny..planes.end * nx * ny]
            .par_chunks_mut(nx * ny)
            .enumerate()
            .with_min_len(min_planes(nx * ny));
        let Some(partials) = partials else {
            planes.for_each(|(kk, plane)| fill(first + kk, plane));
            return 0.0;
        };
        planes
            .map(|(kk, plane)| {
                let kk = first + kk;
                fill(kk, plane);
                let base = kk * nx * ny;
                phi[base..base + plane.len()]
                    .iter()
                    .zip(&*plane)
                    .map(|(p, q)| p * q)
                    .sum::<f64>()
            })
            .collect_into_vec(partials);
        partials.iter().sum()
    }

    /// out = A φ, returning Σ φ·(A φ) summed as [`dot`] sums (the same bits; `partials` holds
    /// the per-plane sums).
    pub fn apply_dot(&self, phi: &[f64], out: &mut [f64], partials: &mut Vec<f64>) -> f64 {
        self.map_operator(phi, out, |_, a_phi| a_phi, Some(partials), self.all_planes())
    }

    /// [`Level::apply_dot`] on the planes `planes` only: `partials` receives their per-plane
    /// sums (the caller sums every plane's, in order).
    fn apply_dot_in(&self, phi: &[f64], out: &mut [f64], partials: &mut Vec<f64>, planes: Range<usize>) {
        self.map_operator(phi, out, |_, a_phi| a_phi, Some(partials), planes);
    }

    /// Whether red–black colouring is consistent (no odd periodic axis longer than 1).
    fn colourable(&self) -> bool {
        (0..3).all(|a| !self.periodic[a] || self.dims[a] == 1 || self.dims[a].is_multiple_of(2))
    }

    /// One smoothing sweep on A φ = b on the planes `planes`: red then black (`reverse`: black
    /// then red), or damped Jacobi where the colouring does not hold. `halo` runs after each
    /// pass (over ranks: the planes next to `planes` brought up to date; else nothing).
    fn smooth(
        &self,
        phi: &mut [f64],
        b: &[f64],
        reverse: bool,
        scratch: &mut [f64],
        planes: Range<usize>,
        halo: &mut dyn FnMut(&mut [f64]),
    ) {
        let [nx, ny, _] = self.dims;
        if !self.colourable() {
            scratch.copy_from_slice(phi);
            let old = &*scratch;
            let first = planes.start;
            phi[planes.start * nx * ny..planes.end * nx * ny]
                .par_chunks_mut(nx * ny)
                .enumerate()
                .with_min_len(min_planes(nx * ny))
                .for_each(|(kk, plane)| {
                    let kk = first + kk;
                    for j in 0..ny {
                        for i in 0..nx {
                            let c = i + nx * (j + ny * kk);
                            let d = self.diag_eff[c];
                            if d > 0.0 {
                                let jacobi = (b[c] + self.neighbour_sum(old, i, j, kk)) / d;
                                plane[i + nx * j] = old[c] + 0.8 * (jacobi - old[c]);
                            }
                        }
                    }
                });
            halo(phi);
            return;
        }
        for pass in 0..2 {
            self.colour_pass(phi, b, if reverse { 1 - pass } else { pass }, planes.clone());
            halo(phi);
        }
    }

    /// The first sweep of [`Level::smooth`] from φ = 0 (red, then black): the red pass reads
    /// only zero neighbours, so φ = b/d everywhere (the black values are overwritten next)
    /// replaces the zeroing and the red pass. Needs a colourable level.
    /// On the planes `planes`, `halo` run after each of its two writes (see [`Level::smooth`]).
    fn smooth_from_zero(&self, phi: &mut [f64], b: &[f64], planes: Range<usize>, halo: &mut dyn FnMut(&mut [f64])) {
        debug_assert!(self.colourable());
        let cells = planes.start * self.dims[0] * self.dims[1]..planes.end * self.dims[0] * self.dims[1];
        phi[cells.clone()]
            .par_iter_mut()
            .zip(b[cells.clone()].par_iter().zip(&self.inv_diag[cells]))
            .with_min_len(MIN_TASK_CELLS)
            .for_each(|(x, (bc, inv))| *x = bc * inv);
        halo(phi);
        self.colour_pass(phi, b, 1, planes);
        halo(phi);
    }

    /// Gauss–Seidel on the cells of one colour ((i + j + k) mod 2 = `colour`) of the planes
    /// `planes`.
    fn colour_pass(&self, phi: &mut [f64], b: &[f64], colour: usize, planes: Range<usize>) {
        let ny = self.dims[1];
        assert!(phi.len() == self.len() && b.len() == self.len());
        // Cells of one colour depend only on the other colour: update them in place, in
        // parallel over planes, through a raw view that never aliases a cell being read.
        let view = SharedSlice::new(phi);
        // SAFETY: cells of this pass's colour are written, each by one thread; every
        // neighbour read has the other colour, which no thread writes during this pass.
        let read = |n: usize| unsafe { view.read(n) };
        planes
            .into_par_iter()
            .with_min_len(min_planes(self.dims[0] * ny))
            .for_each(|kk| {
                for j in 0..ny {
                    let start = (colour + j + kk) % 2;
                    // SAFETY: `row_sums` visits cells of this level only; b and the diagonal
                    // have one entry per cell (checked above). A cell left out of the solve has
                    // 1/d = 0 and stays 0.
                    self.row_sums(read, j, kk, start, 2, |c, sum| unsafe {
                        view.write(c, (b.get_unchecked(c) + sum) * self.inv_diag.get_unchecked(c));
                    });
                }
            });
    }

    /// out = b − A φ on the planes `planes`.
    fn residual(&self, phi: &[f64], b: &[f64], out: &mut [f64], planes: Range<usize>) {
        assert_eq!(b.len(), self.len());
        self.map_operator(phi, out, |c, a_phi| b[c] - a_phi, None, planes);
    }
}

/// A slice written at disjoint indices from several threads (red–black sweeps).
#[derive(Clone, Copy)]
struct SharedSlice {
    ptr: *mut f64,
    len: usize,
}

unsafe impl Send for SharedSlice {}
unsafe impl Sync for SharedSlice {}

impl SharedSlice {
    fn new(data: &mut [f64]) -> Self {
        SharedSlice {
            ptr: data.as_mut_ptr(),
            len: data.len(),
        }
    }

    /// SAFETY: no other thread may write `index` during the pass.
    unsafe fn read(&self, index: usize) -> f64 {
        debug_assert!(index < self.len);
        unsafe { *self.ptr.add(index) }
    }

    /// SAFETY: `index` is written by this thread only during the pass.
    unsafe fn write(&self, index: usize, value: f64) {
        debug_assert!(index < self.len);
        unsafe { *self.ptr.add(index) = value };
    }
}

/// Σ a_i b_i over fixed planes of `plane` entries, in order (thread-count independent);
/// `partials` holds the per-plane sums.
fn dot(a: &[f64], b: &[f64], plane: usize, partials: &mut Vec<f64>) -> f64 {
    dot_partials(a, b, plane, partials);
    partials.iter().sum()
}

/// The per-plane sums of [`dot`] into `partials`, for the planes of `a` and `b` (a range of
/// planes of the level: the caller sums every plane's, in order).
fn dot_partials(a: &[f64], b: &[f64], plane: usize, partials: &mut Vec<f64>) {
    a.par_chunks(plane)
        .zip(b.par_chunks(plane))
        .with_min_len(min_planes(plane))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
        .collect_into_vec(partials);
}

/// The cells of a level that no face couples (zero diagonal: cells inside walls, which the
/// immersed boundary leaves out of the solve). They keep φ = 0 and take no part in the mean
/// of a singular problem.
#[derive(Debug, Clone, Default)]
struct Inactive {
    cells: Vec<usize>,
    active: usize,
}

impl Inactive {
    fn of(level: &Level) -> Self {
        let mut inactive = Inactive::default();
        inactive.refresh(level);
        inactive
    }

    /// The inactive cells of `level`, in place.
    fn refresh(&mut self, level: &Level) {
        self.cells.clear();
        // Room for every cell once, so that walls moving in or out never grow the buffer.
        self.cells.reserve(level.len());
        self.cells
            .extend((0..level.len()).filter(|&c| level.diag_eff[c] == 0.0));
        self.active = level.len() - self.cells.len();
    }

    fn zero(&self, v: &mut [f64]) {
        for &c in &self.cells {
            v[c] = 0.0;
        }
    }

    /// Zeroes the inactive cells and removes the mean over the active ones (the sum taken
    /// as [`dot`] of v with ones sums: v·1 is v exactly).
    fn remove_mean(&self, v: &mut [f64], plane: usize, partials: &mut Vec<f64>) {
        self.zero(v);
        v.par_chunks(plane)
            .with_min_len(min_planes(plane))
            .map(|x| x.iter().sum::<f64>())
            .collect_into_vec(partials);
        let m = partials.iter().sum::<f64>() / self.active.max(1) as f64;
        v.iter_mut().for_each(|x| *x -= m);
        self.zero(v);
    }
}

/// Pre- and post-smoothing sweeps per level.
const SWEEPS: usize = 2;
/// Sweeps on the coarsest level.
const COARSE_SWEEPS: usize = 40;
/// Cells at which the hierarchy stops coarsening.
const COARSEST: usize = 64;

/// The fewest cells a parallel task of a level's sweeps takes: the coarse levels (and small
/// grids) run on one thread instead of paying the fork–join of every sweep. The split never
/// changes a bit: cells of a pass are independent, and sums are taken per plane in order.
const MIN_TASK_CELLS: usize = 16384;

/// Planes of `plane` cells per parallel task (at least [`MIN_TASK_CELLS`] cells).
fn min_planes(plane: usize) -> usize {
    MIN_TASK_CELLS.div_ceil(plane.max(1))
}

/// Iterations and final relative residual of a solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveReport {
    /// CG iterations.
    pub iterations: usize,
    /// ‖b − Aφ‖ / ‖b‖ at the end.
    pub relative_residual: f64,
    /// Wall time of the solve \[s\].
    pub seconds: f64,
}

#[cfg(test)]
mod tests;
