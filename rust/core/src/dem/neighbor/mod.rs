//! Neighbour search: a cell grid sorts particles into spatial order, a Verlet list with skin
//! holds every pair (i, j > i) closer than r_i + r_j + skin, and a near-wall list holds every
//! particle closer than r + skin to a wall. Both are rebuilt when a particle has moved more
//! than skin/2 since the last build (then no pair can have closed the skin).
//!
//! Periodic axes ([`Periodicity`]): the cell grid spans the periodic box exactly and wraps,
//! and a pair that meets across a periodic face keeps the image code of its partner
//! (`pair_image`): the partner acts from x_j + s L, s ∈ {−1, 0, 1} per axis. Between rebuilds a
//! particle may drift up to skin/2 past a periodic face; the rebuild wraps it back.
//!
//! Contact histories live in the lists, one per pair and per particle–wall entry, and are
//! carried across rebuilds and re-sorts through the stable slot permutation.
//!
//! Layout (CSR): pairs of slot i are `pair_start[i]..pair_start[i+1]`, partner `pair_partner`,
//! history `pair_history`. The force stage works on fixed blocks of slots ([`block_size`]):
//! a block sums the forces of its pairs into its own slots one pair after the other, and a pair
//! whose partner lies in a later block leaves its result for that block to gather. The
//! transpose of those cross-block pairs, `cross_start`/`cross_pair`, lists for each j the
//! pairs of earlier blocks in which j is the partner. Fixed blocks and fixed orders make the
//! forces the same bits for any thread count, without atomics.

use crate::dem::particles::Particles;
use crate::determinism::{block_size, CHUNK, WALL_CHUNK};
use crate::lanes::Vec3;
use crate::state::{damaged, flat, State};
use crate::walls::sdf::Aabb;
use crate::walls::{PlacedWall, Wall};
use rayon::prelude::*;

mod build;
mod saved;

pub use build::{BuildSources, CarriedHistories, NO_OLD_SLOT};
pub use saved::SavedLists;

/// The image code of a partner that acts from where it is (no periodic shift).
pub const NO_IMAGE: u8 = 13;

/// The periodic axes of the particle domain. Along a periodic axis the box
/// `lower..lower + length` repeats: a particle that leaves it at one face re-enters at the
/// other, and two particles interact through the nearest image (minimum image convention).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Periodicity {
    /// Whether each axis is periodic.
    pub axes: [bool; 3],
    /// Lower face of the box along each axis \[m\].
    pub lower: Vec3,
    /// Length of the box along each axis \[m\].
    pub length: Vec3,
}

impl Periodicity {
    /// Whether any axis is periodic.
    pub fn any(&self) -> bool {
        self.axes.iter().any(|&a| a)
    }

    /// The shift s L \[m\] of image code `code` = Σ_k (s_k + 1) 3^k, s_k ∈ {−1, 0, 1}:
    /// the partner acts from x_j + s L.
    #[inline(always)]
    pub fn shift(&self, code: u8) -> Vec3 {
        let mut c = code as i32;
        let mut s = Vec3::zeros();
        for k in 0..3 {
            s[k] = ((c % 3) - 1) as f64 * self.length[k];
            c /= 3;
        }
        s
    }

    /// The 27 shifts as (x, y, z, 0) rows, by image code.
    pub fn shift_rows(&self) -> [[f64; 4]; 27] {
        std::array::from_fn(|c| {
            let s = self.shift(c as u8);
            [s.x, s.y, s.z, 0.0]
        })
    }

    /// The code of the image of `xj` nearest to `xi` \[m\].
    pub fn nearest_image(&self, xi: &Vec3, xj: &Vec3) -> u8 {
        let mut code = 0;
        for k in (0..3).rev() {
            let s = if self.axes[k] {
                ((xi[k] - xj[k]) / self.length[k]).round().clamp(-1.0, 1.0) as i32
            } else {
                0
            };
            code = 3 * code + (s + 1) as u8;
        }
        code
    }

    /// Moves `x` \[m\] back into the box along each periodic axis it has left (by at most one
    /// length); returns whether it moved. Points inside are left as they are, bit for bit.
    #[inline]
    pub fn wrap(&self, x: &mut Vec3) -> bool {
        let mut moved = false;
        for k in 0..3 {
            if self.axes[k] {
                if x[k] < self.lower[k] {
                    x[k] += self.length[k];
                    moved = true;
                } else if x[k] >= self.lower[k] + self.length[k] {
                    x[k] -= self.length[k];
                    moved = true;
                }
            }
        }
        moved
    }
}

/// A uniform cell grid over the particles' bounding box (over the box along periodic axes,
/// where it wraps), with its axes ordered from the longest (slowest index) to the shortest
/// (fastest index).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    origin: Vec3,
    /// 1 / cell size along each coordinate axis \[1/m\].
    inverse_cell_size: [f64; 3],
    /// Cell counts along the permuted axes (slow, middle, fast).
    dims: [usize; 3],
    /// Which coordinate each permuted axis is.
    axes: [usize; 3],
    /// Sorted particles of cell c: `cell_start[c]..cell_start[c+1]`.
    cell_start: Vec<u32>,
}

impl CellGrid {
    #[inline(always)]
    fn coords(&self, x: &Vec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let a = self.axes[k];
            let f = ((x[a] - self.origin[a]) * self.inverse_cell_size[a]).floor();
            c[k] = (f.max(0.0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn linear(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.dims.iter().product()
    }

    /// Calls `visit(cell, NO_IMAGE)` for the forward half of the 27 cells around cell `c`:
    /// the cells whose linear index is at least its own, so that each pair of particles is
    /// met once.
    #[inline(always)]
    fn forward_cells(&self, c: [usize; 3], visit: &mut impl FnMut(usize, u8)) {
        for d0 in 0..=1usize {
            let i0 = c[0] + d0;
            if i0 >= self.dims[0] {
                continue;
            }
            let d1_range: &[isize] = if d0 == 0 { &[0, 1] } else { &[-1, 0, 1] };
            for &d1 in d1_range {
                let i1 = c[1] as isize + d1;
                if i1 < 0 || i1 >= self.dims[1] as isize {
                    continue;
                }
                let d2_range: &[isize] = if d0 == 0 && d1 == 0 { &[0, 1] } else { &[-1, 0, 1] };
                for &d2 in d2_range {
                    let i2 = c[2] as isize + d2;
                    if i2 < 0 || i2 >= self.dims[2] as isize {
                        continue;
                    }
                    visit(self.linear([i0, i1 as usize, i2 as usize]), NO_IMAGE);
                }
            }
        }
    }

    /// [`CellGrid::forward_cells`] for a cell next to a periodic face: of the 27 cells
    /// around, wrapping, those whose linear index is above its own (and its own cell), each
    /// with the image code of the partners there; with at least 3 cells along a periodic axis
    /// each pair is met once.
    fn wrapped_forward_cells(&self, c: [usize; 3], periodic_axes: [bool; 3], visit: &mut impl FnMut(usize, u8)) {
        // Along each axis: the neighbour indices and the image shift s of the partners there.
        let along: [([(usize, i32); 3], usize); 3] = std::array::from_fn(|k| {
            let mut out = [(0usize, 0i32); 3];
            let mut len = 0;
            let n_k = self.dims[k] as isize;
            for d in -1..=1isize {
                let i = c[k] as isize + d;
                if (0..n_k).contains(&i) {
                    out[len] = (i as usize, 0);
                } else if periodic_axes[self.axes[k]] {
                    // The partner's image lies one box length beyond the face.
                    out[len] = (i.rem_euclid(n_k) as usize, if i < 0 { -1 } else { 1 });
                } else {
                    continue;
                }
                len += 1;
            }
            (out, len)
        });
        let power = self.axes.map(|axis| [1, 3, 9][axis]);
        for &(t0, s0) in &along[0].0[..along[0].1] {
            for &(t1, s1) in &along[1].0[..along[1].1] {
                for &(t2, s2) in &along[2].0[..along[2].1] {
                    if [t0, t1, t2] < c {
                        continue;
                    }
                    let code = NO_IMAGE as i32 + s0 * power[0] + s1 * power[1] + s2 * power[2];
                    visit(self.linear([t0, t1, t2]), code as u8);
                }
            }
        }
    }
}

/// Verlet lists of pairs and of particle–wall entries, with their contact histories.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Skin distance \[m\].
    pub skin: f64,
    /// Pairs of slot i: `pair_start[i]..pair_start[i+1]` (len n+1).
    pub pair_start: Vec<u32>,
    /// Partner slot j > i of each pair.
    pub pair_partner: Vec<u32>,
    /// Image code of each pair's partner ([`Periodicity::shift`]); empty without periodic axes.
    pub pair_image: Vec<u8>,
    /// The periodic axes of the domain.
    pub periodicity: Periodicity,
    /// Tangential history δ_t of each pair, from the first slot's side \[m\].
    pub pair_history: Vec<Vec3>,
    /// Pairs of earlier blocks ([`block_size`]) in which slot j is the partner:
    /// `cross_pair[cross_start[j]..cross_start[j+1]]`, ascending.
    pub cross_start: Vec<u32>,
    /// Cross-block slots (see `cross_slot`) of those pairs, see `cross_start`.
    pub cross_pair: Vec<u32>,
    /// For each pair, its index among the cross-block pairs in pair order (where its result
    /// is left for the partner's block), or `u32::MAX` for a pair within one block.
    pub cross_slot: Vec<u32>,
    /// Wall entries of slot i: `wall_start[i]..wall_start[i+1]` (len n+1).
    pub wall_start: Vec<u32>,
    /// Wall index of each entry.
    pub wall_index: Vec<u16>,
    /// Contact face of each entry within its wall ([`crate::walls::Wall::faces`]); a particle
    /// has one entry per face within reach, the faces of one wall consecutive.
    pub wall_face: Vec<u16>,
    /// Tangential history of each particle–wall entry \[m\].
    pub wall_history: Vec<Vec3>,
    /// Positions at the last build \[m\].
    pub position_at_build: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
    grid: CellGrid,
    pub(crate) pair_chunk_bounds: Vec<usize>,
    /// Pair offsets at every [`block_size`]-th slot (and the end).
    pub(crate) pair_block_bounds: Vec<usize>,
    /// Cross-block slot offsets at every [`block_size`]-th slot (and the end).
    pub(crate) cross_block_bounds: Vec<usize>,
    pub(crate) wall_chunk_bounds: Vec<usize>,
    /// Slots that have at least one wall entry, ascending: the wall stage visits only these.
    pub wall_particles: Vec<u32>,
    /// Wall-entry offsets at every [`WALL_CHUNK`]-th slot of `wall_particles` (and the end).
    pub(crate) wall_particle_bounds: Vec<usize>,
}

impl NeighborList {
    /// An empty list with the given skin \[m\].
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Sets the periodic axes of the domain (before the first build).
    pub fn set_periodicity(&mut self, periodicity: Periodicity) {
        self.periodicity = periodicity;
    }

    /// The separation x_i − (x_j + s L) \[m\] of pair `q` = (i, j) at `positions`.
    #[inline]
    pub fn separation(&self, positions: &[Vec3], i: usize, q: usize) -> Vec3 {
        let j = self.pair_partner[q] as usize;
        match self.pair_image.get(q) {
            Some(&code) => positions[i] - positions[j] - self.periodicity.shift(code),
            None => positions[i] - positions[j],
        }
    }

    /// Particle–particle contacts of every slot at `positions` with `radii` \[m\]: the pairs
    /// of the list whose centres are no farther apart than r_i + r_j (to 1 ppm, so that
    /// spheres placed touching count whatever the rounding).
    pub fn contact_counts(&self, positions: &[Vec3], radii: &[f64]) -> Vec<u32> {
        let mut counts = vec![0u32; positions.len()];
        for i in 0..self.pair_start.len().saturating_sub(1) {
            for q in self.pair_start[i] as usize..self.pair_start[i + 1] as usize {
                let j = self.pair_partner[q] as usize;
                let reach = (radii[i] + radii[j]) * (1.0 + 1e-6);
                if self.separation(positions, i, q).norm_squared() <= reach * reach {
                    counts[i] += 1;
                    counts[j] += 1;
                }
            }
        }
        counts
    }

    /// Number of pairs in the list.
    pub fn pair_count(&self) -> usize {
        self.pair_partner.len()
    }

    /// The Verlet skin \[m\].
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// True when some particle moved more than skin/2 since the last build, given the largest
    /// squared displacement `max_displacement_squared` \[m²\].
    pub fn needs_rebuild(&self, max_displacement_squared: f64) -> bool {
        self.builds == 0 || max_displacement_squared.is_nan() || 4.0 * max_displacement_squared > self.skin * self.skin
    }

    /// Pair offsets of the fixed particle chunks (for splitting per-pair arrays).
    pub fn pair_chunk_bounds(&self) -> &[usize] {
        &self.pair_chunk_bounds
    }

    /// Wall-entry offsets of the fixed particle chunks.
    pub fn wall_chunk_bounds(&self) -> &[usize] {
        &self.wall_chunk_bounds
    }

    /// Computes the cell grid of `positions` and returns the spatial order: new slot k takes
    /// old slot `order[k]` (a counting sort by cell, stable in the old slot order).
    ///
    /// Length: the grid's extent and axes, then the counting sort's three passes.
    pub fn spatial_order(&mut self, positions: &[Vec3], max_radius: f64) -> Vec<u32> {
        let n = positions.len();
        let (lo, hi) = positions
            .par_chunks(CHUNK)
            .map(|c| {
                c.iter().fold(
                    (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
                    |(lo, hi), x| (lo.inf(x), hi.sup(x)),
                )
            })
            .reduce(
                || (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
                |a, b| (a.0.inf(&b.0), a.1.sup(&b.1)),
            );
        let periodic = self.periodicity;
        let (mut lo, mut extent) = (lo, hi - lo);
        for k in (0..3).filter(|&k| periodic.axes[k]) {
            (lo[k], extent[k]) = (periodic.lower[k], periodic.length[k]);
        }
        let min_cell = 2.0 * max_radius + self.skin;
        let mut cell = min_cell;
        // Bound the cell count (a far-flung particle must not blow up memory): coarser cells
        // are still correct, only slower. Periodic axes keep whole cells of at least
        // `min_cell` across the box (at least 3, checked when the domain is set).
        let max_cells = (4 * n).max(64) as f64;
        let counts = |c: f64| -> [f64; 3] {
            std::array::from_fn(|k| {
                if periodic.axes[k] {
                    (extent[k] / min_cell).floor().max(1.0)
                } else {
                    (extent[k] / c).floor() + 1.0
                }
            })
        };
        let count = |c: f64| counts(c).iter().product::<f64>();
        let open_count = |c: f64| {
            (0..3)
                .filter(|&k| !periodic.axes[k])
                .map(|k| counts(c)[k])
                .product::<f64>()
        };
        while count(cell) > max_cells && open_count(cell) > 1.0 {
            cell *= (count(cell) / max_cells).cbrt().max(1.01);
        }
        let per_axis = counts(cell);
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&a, &b| extent[b].partial_cmp(&extent[a]).unwrap_or(std::cmp::Ordering::Equal));
        let dims = axes.map(|a| per_axis[a] as usize);
        let mut grid = CellGrid {
            origin: lo,
            inverse_cell_size: std::array::from_fn(|k| {
                if periodic.axes[k] {
                    per_axis[k] / extent[k]
                } else {
                    1.0 / cell
                }
            }),
            dims,
            axes,
            cell_start: Vec::new(),
        };
        let keys: Vec<u32> = positions
            .par_iter()
            .map(|x| grid.linear(grid.coords(x)) as u32)
            .collect();
        let cells = grid.cell_count();
        let mut start = vec![0u32; cells + 1];
        for &k in &keys {
            start[k as usize + 1] += 1;
        }
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; n];
        for (old, &k) in keys.iter().enumerate() {
            let slot = &mut fill[k as usize];
            order[*slot as usize] = old as u32;
            *slot += 1;
        }
        grid.cell_start = start;
        self.grid = grid;
        order
    }

    /// The transposed pair list, the chunk bounds and the near-wall slots, from the lists.
    fn derive(&mut self) {
        let n = self.pair_start.len() - 1;
        let block = block_size(n);
        // Transpose of the cross-block pairs: for each slot, the pairs of earlier blocks in
        // which it is the partner, in ascending pair order.
        let (start, partner) = (&self.pair_start, &self.pair_partner);
        let cross: Vec<(u32, u32)> = (0..n)
            .flat_map(|i| {
                (start[i] as usize..start[i + 1] as usize)
                    .filter(move |&q| partner[q] as usize / block != i / block)
                    .map(|q| (partner[q], q as u32))
            })
            .collect();
        let mut cross_slot = vec![u32::MAX; partner.len()];
        for (c, &(_, q)) in cross.iter().enumerate() {
            cross_slot[q as usize] = c as u32;
        }
        // Cross slots are numbered in pair order, so each block's are one contiguous range.
        let mut cross_block_bounds = vec![0usize];
        for b in (0..n).step_by(block).skip(1).chain(std::iter::once(n)) {
            let first_pair = start[b] as usize;
            cross_block_bounds.push(cross.partition_point(|&(_, q)| (q as usize) < first_pair));
        }
        let mut cross_start = vec![0u32; n + 1];
        for &(j, _) in &cross {
            cross_start[j as usize + 1] += 1;
        }
        for i in 0..n {
            cross_start[i + 1] += cross_start[i];
        }
        let mut fill = cross_start.clone();
        let mut cross_pair = vec![0u32; cross.len()];
        for (c, &(j, _)) in cross.iter().enumerate() {
            let slot = &mut fill[j as usize];
            cross_pair[*slot as usize] = c as u32;
            *slot += 1;
        }
        self.cross_start = cross_start;
        self.cross_pair = cross_pair;
        self.cross_slot = cross_slot;
        self.cross_block_bounds = cross_block_bounds;
        let bounds_every = |start: &[u32], step: usize| -> Vec<usize> {
            (0..n)
                .step_by(step)
                .chain(std::iter::once(n))
                .map(|i| start[i] as usize)
                .collect()
        };
        self.pair_chunk_bounds = bounds_every(&self.pair_start, CHUNK);
        self.pair_block_bounds = bounds_every(&self.pair_start, block);
        self.wall_chunk_bounds = bounds_every(&self.wall_start, CHUNK);
        self.wall_particles = (0..n as u32)
            .filter(|&i| self.wall_start[i as usize + 1] > self.wall_start[i as usize])
            .collect();
        self.wall_particle_bounds = self
            .wall_particles
            .iter()
            .step_by(WALL_CHUNK)
            .map(|&i| self.wall_start[i as usize] as usize)
            .chain(std::iter::once(self.wall_index.len()))
            .collect();
    }

    /// History of the pair (old slots `a`, `b`) in the lists before a rebuild, from a's side.
    #[inline]
    fn old_pair_history(&self, a: usize, b: usize) -> Option<Vec3> {
        let (first, second, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
        let (s, e) = (self.pair_start[first] as usize, self.pair_start[first + 1] as usize);
        (s..e)
            .find(|&p| self.pair_partner[p] as usize == second)
            .map(|p| self.pair_history[p] * sign)
    }

    /// History of (old slot `a`, wall `w`, face `f`) before a rebuild.
    #[inline]
    fn old_wall_history(&self, a: usize, w: u16, f: u16) -> Option<Vec3> {
        let (s, e) = (self.wall_start[a] as usize, self.wall_start[a + 1] as usize);
        (s..e)
            .find(|&k| self.wall_index[k] == w && self.wall_face[k] == f)
            .map(|k| self.wall_history[k])
    }
}

#[cfg(test)]
mod tests;
