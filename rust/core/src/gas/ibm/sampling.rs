//! Where the solid fractions are evaluated: the boxes of control volumes near a wall's
//! surface, their centres, the samples (α, the wall, its probe) and the cells the solve
//! leaves out.

use super::*;

/// A box of indices, `lo` inclusive, `hi` exclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct IndexBox {
    pub(super) lo: [usize; 3],
    pub(super) hi: [usize; 3],
}

impl IndexBox {
    pub(super) fn count(&self) -> usize {
        (0..3).map(|a| self.hi[a].saturating_sub(self.lo[a])).product()
    }

    pub(super) fn for_each(&self, mut f: impl FnMut([usize; 3])) {
        for k in self.lo[2]..self.hi[2] {
            for j in self.lo[1]..self.hi[1] {
                for i in self.lo[0]..self.hi[0] {
                    f([i, j, k]);
                }
            }
        }
    }
}

pub(super) fn dims_of(grid: &Grid, kind: usize) -> [usize; 3] {
    if kind == CELLS {
        grid.cells
    } else {
        grid.face_dims(kind)
    }
}

/// Centre of control volume `idx` of `kind` \[m\].
pub(super) fn centre_of(grid: &Grid, kind: usize, idx: [usize; 3]) -> Vec3 {
    let h = grid.spacing;
    Vec3::new(
        grid.origin.x + h * (idx[0] as f64 + if kind == 0 { 0.0 } else { 0.5 }),
        grid.origin.y + h * (idx[1] as f64 + if kind == 1 { 0.0 } else { 0.5 }),
        grid.origin.z + h * (idx[2] as f64 + if kind == 2 { 0.0 } else { 0.5 }),
    )
}

pub(super) fn flat(dims: [usize; 3], idx: [usize; 3]) -> usize {
    idx[0] + dims[0] * (idx[1] + dims[1] * idx[2])
}

/// Whether any cell, or any face off the box's own faces (whose velocities the box's
/// boundary conditions fix), is partly solid.
pub(super) fn reaches_into_box(grid: &Grid, solid: &[Vec<f64>; KINDS]) -> bool {
    if solid[CELLS].iter().any(|&a| a > 0.0) {
        return true;
    }
    (0..3).any(|a| {
        let dims = grid.face_dims(a);
        solid[a].iter().enumerate().any(|(f, &alpha)| {
            let along = (f / [1, dims[0], dims[0] * dims[1]][a]) % dims[a];
            alpha > 0.0 && along > 0 && along < grid.cells[a]
        })
    })
}

/// Cells whose six faces are all in walls, into `out`.
pub(super) fn excluded_cells_into(grid: &Grid, role: &[Vec<FaceRole>; 3], out: &mut Vec<bool>) {
    let [nx, ny, nz] = grid.cells;
    out.resize(grid.cell_count(), false);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                out[grid.cell(i, j, k)] = (0..3).all(|a| {
                    let mut hi = [i, j, k];
                    hi[a] += 1;
                    role[a][grid.face(a, i, j, k)] == FaceRole::Solid
                        && role[a][grid.face(a, hi[0], hi[1], hi[2])] == FaceRole::Solid
                });
            }
        }
    }
}

/// The control volumes of `kind` whose centres lie within `bounds` grown by `margin` and
/// by one control volume's half-diagonal.
pub(super) fn index_box(grid: &Grid, kind: usize, bounds: &Aabb, margin: f64) -> IndexBox {
    let dims = dims_of(grid, kind);
    let h = grid.spacing;
    let grow = margin + h;
    let mut lo = [0; 3];
    let mut hi = [0; 3];
    for a in 0..3 {
        let shift = if kind == a { 0.0 } else { 0.5 };
        // centre = origin + h (i + shift)
        let to_index = |x: f64| (x - grid.origin[a]) / h - shift;
        let l = to_index(bounds.min[a] - grow).floor();
        let u = to_index(bounds.max[a] + grow).ceil();
        let clip = |v: f64| {
            if v.is_nan() {
                0
            } else {
                v.clamp(0.0, dims[a] as f64) as usize
            }
        };
        lo[a] = if bounds.min[a].is_finite() { clip(l) } else { 0 };
        hi[a] = if bounds.max[a].is_finite() {
            clip(u + 1.0)
        } else {
            dims[a]
        };
    }
    IndexBox { lo, hi }
}

/// The samples of `solid` (the moving walls) for the control volumes of `b`, in index order;
/// None where every wall of `solid` is farther than a cell (the static values stand). Deep
/// inside, one evaluation; only the control volumes the surface cuts are subdivided. Over
/// ranks (`(rank, size)`) the box's rows along x are dealt out in turn, row n to rank n mod
/// size, and only this rank's are evaluated (the others left None).
pub(super) fn evaluate_box_near_into(
    grid: &Grid,
    solid: &Solid<'_>,
    kind: usize,
    b: IndexBox,
    subdivisions: u32,
    (rank, size): (usize, usize),
    out: &mut Vec<Option<Sample>>,
) {
    out.clear();
    if b.count() == 0 {
        return;
    }
    // A moving wall's box keeps its size within a layer as the wall moves: room for one more
    // layer on every side, so that the next updates reuse the buffer.
    let grown: usize = (0..3).map(|a| b.hi[a] - b.lo[a] + 2).product();
    out.reserve(grown);
    out.resize(b.count(), None);
    let h = grid.spacing;
    // Beyond `far` a wall neither cuts the control volume nor forces its face (d < h).
    let far = 1.01 * h * (0.5 * 3f64.sqrt() * solid.lipschitz).max(1.0);
    let plane = (b.hi[0] - b.lo[0]) * (b.hi[1] - b.lo[1]);
    let rows = b.hi[1] - b.lo[1];
    out.par_chunks_mut(plane).enumerate().for_each(|(kk, values)| {
        let k = b.lo[2] + kk;
        let mut n = 0;
        for j in b.lo[1]..b.hi[1] {
            if (kk * rows + j - b.lo[1]) % size != rank {
                n += b.hi[0] - b.lo[0];
                continue;
            }
            for i in b.lo[0]..b.hi[0] {
                let c = centre_of(grid, kind, [i, j, k]);
                let (e, w) = solid.evaluate(&c);
                values[n] = if e.value <= -far {
                    None
                } else if e.value >= far {
                    Some(Sample {
                        alpha: 1.0,
                        owner: w,
                        velocity: solid.wall(w).velocity_at(&c),
                        probe: probe_of(&e),
                    })
                } else {
                    let alpha = solid.fraction_from(&c, h, subdivisions, e);
                    Some(Sample {
                        alpha: snap(alpha),
                        owner: w,
                        velocity: solid.wall(w).velocity_at(&c),
                        probe: probe_of(&e),
                    })
                };
                n += 1;
            }
        }
    });
}

/// A solid fraction within 1e-9 of 1 is 1: a face left open by rounding alone would carry a
/// correction coefficient of 1e-12 and a pressure to match.
pub(super) fn snap(alpha: f64) -> f64 {
    if alpha > 1.0 - 1e-9 {
        1.0
    } else {
        alpha
    }
}

pub(super) fn probe_of(e: &Evaluation) -> Probe {
    let n = e.gradient;
    let axis = n.iamax();
    let towards = if (n[axis] > 0.0) == (e.value < 0.0) { 1 } else { -1 };
    if n[axis] != 0.0 && e.value.is_finite() {
        Probe {
            phi: e.value,
            step: towards * (axis as i8 + 1),
            distance: e.value.abs() / n[axis].abs(),
        }
    } else {
        Probe { phi: e.value, ..FAR }
    }
}

/// The sample of the control volume of side `h` centred at `c`.
pub(super) fn sample_at(solid: &Solid<'_>, c: &Vec3, h: f64, subdivisions: u32) -> Sample {
    let (e, w) = solid.evaluate(c);
    let alpha = solid.fraction_from(c, h, subdivisions, e);
    Sample {
        alpha: snap(alpha),
        owner: w,
        velocity: solid.wall(w).velocity_at(c),
        probe: probe_of(&e),
    }
}

/// The samples of every control volume of `b`, in index order, evaluated in parallel over
/// planes.
pub(super) fn evaluate_box(
    grid: &Grid,
    solid: &Solid<'_>,
    kind: usize,
    b: IndexBox,
    subdivisions: u32,
) -> Vec<Option<Sample>> {
    if b.count() == 0 {
        return Vec::new();
    }
    let h = grid.spacing;
    let planes: Vec<Vec<Option<Sample>>> = (b.lo[2]..b.hi[2])
        .into_par_iter()
        .map(|k| {
            let mut out = Vec::with_capacity((b.hi[0] - b.lo[0]) * (b.hi[1] - b.lo[1]));
            for j in b.lo[1]..b.hi[1] {
                for i in b.lo[0]..b.hi[0] {
                    out.push(Some(sample_at(
                        solid,
                        &centre_of(grid, kind, [i, j, k]),
                        h,
                        subdivisions,
                    )));
                }
            }
            out
        })
        .collect();
    planes.into_iter().flatten().collect()
}
