//! Operations on the MAC grid's faces and cells that the stages of a gas step share: the
//! cells on either side of a face, face fluxes and drag, boundary faces, cell-centred
//! velocities and pressure gradients, the pressure continued into walls, and the
//! finiteness checks that name the step, stage and cell.
use super::*;

/// (i, j, k) of linear index `index` on a lattice of `dims` nodes (x fastest).
pub(super) fn unflatten(index: usize, dims: [usize; 3]) -> [usize; 3] {
    [
        index % dims[0],
        (index / dims[0]) % dims[1],
        index / (dims[0] * dims[1]),
    ]
}

/// The instability error of gas step `step` at `stage` if a face value of `u` (`what`) is
/// not finite, naming the first such face: (i, j, k) of the face normal to the axis, which
/// lies on the lower side of cell (i, j, k).
pub(super) fn check_faces(g: &Grid, u: &[Vec<f64>; 3], step: u64, stage: &'static str, what: &str) -> Result<()> {
    for a in 0..3 {
        if let Some(f) = u[a].iter().position(|v| !v.is_finite()) {
            let axis = ["x", "y", "z"][a];
            return Err(DemError::Unstable {
                step,
                stage,
                detail: format!(
                    "gas step {step}: non-finite {what} u_{axis} on face {:?} normal to {axis}",
                    unflatten(f, g.face_dims(a))
                ),
            });
        }
    }
    Ok(())
}

/// The instability error of gas step `step` at `stage` if a cell value (`what`) is not
/// finite, naming the first such cell and its centre.
pub(super) fn check_cells(g: &Grid, values: &[f64], step: u64, stage: &'static str, what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(c) => {
            let [i, j, k] = unflatten(c, g.cells);
            Err(DemError::Unstable {
                step,
                stage,
                detail: format!(
                    "gas step {step}: non-finite {what} in cell ({i}, {j}, {k}) (centre {:?} m)",
                    g.cell_centre(i, j, k).as_slice()
                ),
            })
        }
    }
}

/// The cells on either side of face `idx` normal to `a` (None outside the box; a periodic
/// box face sees the cell across the box).
pub fn face_cells(g: &Grid, a: usize, idx: [usize; 3]) -> (Option<usize>, Option<usize>) {
    let n = g.cells[a];
    let at = |m: usize| {
        let mut c = idx;
        c[a] = m;
        g.cell(c[0], c[1], c[2])
    };
    let i = idx[a];
    let lo = if i > 0 {
        Some(at(i - 1))
    } else if g.periodic(a) {
        Some(at(n - 1))
    } else {
        None
    };
    let hi = if i < n {
        Some(at(i))
    } else if g.periodic(a) {
        Some(at(0))
    } else {
        None
    };
    (lo, hi)
}

/// Volume flux per unit area through face `f` normal to `a` at velocity `u` \[m/s\] of
/// the face between cells `lo` and `hi`: ε_f u, plus the part the walls carry whole
/// ([`ImmersedBoundary::wall_flux_excess`]).
#[inline]
pub(super) fn face_volume_flux(
    eps: &[f64],
    ibm: Option<&ImmersedBoundary>,
    a: usize,
    f: usize,
    (lo, hi): (Option<usize>, Option<usize>),
    u: f64,
) -> f64 {
    let e = face_eps_of(eps, lo, hi);
    e * u + ibm.map_or(0.0, |b| b.wall_flux_excess(a, f, e))
}

/// Drag coefficient of a face \[kg m⁻³ s⁻¹\] between cells `lo` and `hi`: the mean of the
/// cells' K, plus ε_f² (`face_void`) times the mean of their R of particles in packings (none
/// where `r` is empty).
#[inline]
pub(super) fn face_drag(k: &[f64], r: &[f64], face_void: f64, lo: Option<usize>, hi: Option<usize>) -> f64 {
    let mean = |f: &[f64]| 0.5 * (lo.map_or(0.0, |c| f[c]) + hi.map_or(0.0, |c| f[c]));
    let kf = mean(k);
    if r.is_empty() {
        return kf;
    }
    kf + face_void * face_void * mean(r)
}

/// K v̄ of a face along `a` \[kg m⁻² s⁻²\], as [`face_drag`].
#[inline]
pub(super) fn face_drag_velocity(
    kv: &[Vec3],
    rv: &[Vec3],
    a: usize,
    face_void: f64,
    lo: Option<usize>,
    hi: Option<usize>,
) -> f64 {
    let mean = |f: &[Vec3]| 0.5 * (lo.map_or(0.0, |c| f[c][a]) + hi.map_or(0.0, |c| f[c][a]));
    let kvf = mean(kv);
    if rv.is_empty() {
        return kvf;
    }
    kvf + face_void * face_void * mean(rv)
}

/// The drag of the share R_p \[kg/s\] of a particle with stencil `s` and velocity `v`
/// \[m/s\] converted on each face (`packed_faces`): R_p Σ_f ω_f ε_f² (u_f − v) \[N\], exactly
/// what the faces took from the gas.
#[inline]
pub(super) fn surface_drag(s: &Stencil, eu: &[Vec3], e2: &[Vec3], v: &Vec3, resistance: f64) -> Vec3 {
    if resistance == 0.0 {
        return Vec3::zeros();
    }
    (gather_vector(s, eu) - v.component_mul(&gather_vector(s, e2))) * resistance
}

/// Per cell and axis, the means over the cell's two faces normal to the axis of ε_f² u_f
/// \[m/s\] and of ε_f² \[-\] (ε_f the faces' void fraction from `eps`): what a particle in a
/// packing gathers for its drag, so that it receives exactly what the faces' ε_f² R took.
pub(super) fn packed_faces_into(g: &Grid, eps: &[f64], u: &[Vec<f64>; 3], out: &mut (Vec<Vec3>, Vec<Vec3>)) {
    let [nx, ny, _] = g.cells;
    let (eu_cells, e2_cells) = out;
    eu_cells.resize(g.cell_count(), Vec3::zeros());
    e2_cells.resize(g.cell_count(), Vec3::zeros());
    eu_cells
        .par_chunks_mut(nx * ny)
        .zip(e2_cells.par_chunks_mut(nx * ny))
        .enumerate()
        .for_each(|(k, (eu_plane, e2_plane))| {
            for j in 0..ny {
                for i in 0..nx {
                    let (mut eu, mut e2) = (Vec3::zeros(), Vec3::zeros());
                    for a in 0..3 {
                        let lo = [i, j, k];
                        let mut hi = lo;
                        hi[a] += 1;
                        for idx in [lo, hi] {
                            let (l, h) = face_cells(g, a, idx);
                            let e = face_eps_of(eps, l, h);
                            eu[a] += 0.5 * e * e * u[a][g.face(a, idx[0], idx[1], idx[2])];
                            e2[a] += 0.5 * e * e;
                        }
                    }
                    (eu_plane[i + nx * j], e2_plane[i + nx * j]) = (eu, e2);
                }
            }
        });
}

/// Calls `visit(value, f, [i, j, k], (lo, hi))` for every face normal to `a` with its entry of
/// `values` (a face array of the grid), its index, its position and the cells on either
/// side ([`face_cells`]), over planes of faces in parallel (every face on its own: the split
/// changes no bit).
pub(super) fn for_each_face(
    g: &Grid,
    a: usize,
    values: &mut [f64],
    visit: impl Fn(&mut f64, usize, [usize; 3], (Option<usize>, Option<usize>)) + Sync,
) {
    let dims = g.face_dims(a);
    values
        .par_chunks_mut(dims[0] * dims[1])
        .enumerate()
        .for_each(|(k, plane)| {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let f = g.face(a, i, j, k);
                    visit(&mut plane[i + dims[0] * j], f, [i, j, k], face_cells(g, a, [i, j, k]));
                }
            }
        });
}

pub(super) fn face_eps_of(eps: &[f64], lo: Option<usize>, hi: Option<usize>) -> f64 {
    match (lo, hi) {
        (Some(a), Some(b)) => 0.5 * (eps[a] + eps[b]),
        (Some(a), None) | (None, Some(a)) => eps[a],
        (None, None) => 1.0,
    }
}

/// Prescribed normal velocities on the box faces normal to `a` that fix them: 0 on walls and
/// free-slip faces; on an inlet the prescribed superficial velocity U_n [m/s] (volume flux per
/// unit area) carried by the gas at u_n = U_n / ε, with ε [-] the void fraction of the cell next
/// to the face, so that the inflow ε u_n h² is U_n h² however the bed next to the inlet packs.
pub(super) fn set_boundary_velocities(g: &Grid, a: usize, eps: &[f64], u: &mut [f64]) {
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    for side in 0..2 {
        let value = match g.boundaries[2 * a + side] {
            Boundary::VelocityInlet { velocity } => Some(velocity[a]),
            Boundary::Wall { .. } | Boundary::FreeSlip => None,
            _ => continue,
        };
        let (plane, next_cell) = if side == 0 {
            (0, 0)
        } else {
            (g.cells[a], g.cells[a] - 1)
        };
        for m in 0..g.cells[c] {
            for l in 0..g.cells[b] {
                let mut idx = [0; 3];
                (idx[a], idx[b], idx[c]) = (next_cell, l, m);
                let cell = g.cell(idx[0], idx[1], idx[2]);
                idx[a] = plane;
                u[g.face(a, idx[0], idx[1], idx[2])] = value.map_or(0.0, |v| v / eps[cell]);
            }
        }
    }
}

/// Outlet faces take the predictor value of their inner neighbour (zero normal gradient) and
/// the Dirichlet correction coefficient; periodic box faces repeat face 0.
pub(super) fn outlet_and_periodic_faces(g: &Grid, a: usize, us: &mut [f64], aa: &mut [f64]) {
    let dims = g.face_dims(a);
    let n = g.cells[a];
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let idx = [i, j, k];
                let at = |m: usize| {
                    let mut c = idx;
                    c[a] = m;
                    g.face(a, c[0], c[1], c[2])
                };
                if g.periodic(a) {
                    if idx[a] == n {
                        us[at(n)] = us[at(0)];
                        aa[at(n)] = aa[at(0)];
                    }
                    continue;
                }
                for (side, plane, inner) in [(0, 0, 1.min(n)), (1, n, n.saturating_sub(1))] {
                    if idx[a] == plane {
                        if let Boundary::PressureOutlet { .. } = g.boundaries[2 * a + side] {
                            us[at(plane)] = us[at(inner)];
                        }
                    }
                }
            }
        }
    }
}

pub(super) fn cell_velocities(g: &Grid, u: &[Vec<f64>; 3]) -> Vec<Vec3> {
    let mut out = Vec::new();
    cell_velocities_into(g, u, &mut out);
    out
}

/// [`cell_velocities`] into `out`, reusing its buffer.
pub(super) fn cell_velocities_into(g: &Grid, u: &[Vec<f64>; 3], out: &mut Vec<Vec3>) {
    out.resize(g.cell_count(), Vec3::zeros());
    for k in 0..g.cells[2] {
        for j in 0..g.cells[1] {
            for i in 0..g.cells[0] {
                let c = g.cell(i, j, k);
                for a in 0..3 {
                    let mut hi = [i, j, k];
                    hi[a] += 1;
                    out[c][a] = 0.5 * (u[a][g.face(a, i, j, k)] + u[a][g.face(a, hi[0], hi[1], hi[2])]);
                }
            }
        }
    }
}

/// Cell-centred ∇p by central differences (one-sided at box faces, using the outlet pressure
/// half a cell away where there is one, and zero normal gradient at walls, through which no
/// gas flows; at an inlet, through which the gas is driven, the gradient of the next face
/// inside); faces inside an immersed wall are skipped, the other face's gradient used.
pub(super) fn pressure_gradient_into(g: &Grid, p: &[f64], solid: Option<&ImmersedBoundary>, out: &mut Vec<Vec3>) {
    let h = g.spacing;
    out.resize(g.cell_count(), Vec3::zeros());
    for k in 0..g.cells[2] {
        for j in 0..g.cells[1] {
            for i in 0..g.cells[0] {
                let c = g.cell(i, j, k);
                for a in 0..3 {
                    let idx = [i, j, k];
                    let mut hi = idx;
                    hi[a] += 1;
                    let (l0, h0) = face_cells(g, a, idx);
                    let (l1, h1) = face_cells(g, a, hi);
                    let side = |b: Boundary, inner: f64, sign: f64, other: Option<f64>| match b {
                        Boundary::PressureOutlet { pressure } => sign * (inner - pressure) / (0.5 * h),
                        Boundary::VelocityInlet { .. } => other.unwrap_or(0.0),
                        _ => 0.0,
                    };
                    let inside = |lo: Option<usize>, hi: Option<usize>| match (lo, hi) {
                        (Some(x), Some(y)) => Some((p[y] - p[x]) / h),
                        _ => None,
                    };
                    let (g_lo, g_hi) = (inside(l0, h0), inside(l1, h1));
                    let g_lo = g_lo.unwrap_or_else(|| side(g.boundaries[2 * a], p[c], 1.0, g_hi));
                    let g_hi = g_hi.unwrap_or_else(|| side(g.boundaries[2 * a + 1], p[c], -1.0, Some(g_lo)));
                    out[c][a] = match solid {
                        None => 0.5 * (g_lo + g_hi),
                        Some(s) => {
                            let closed = |x: [usize; 3]| s.is_solid_face(a, g.face(a, x[0], x[1], x[2]));
                            match (closed(idx), closed(hi)) {
                                (false, false) => 0.5 * (g_lo + g_hi),
                                (true, false) => g_hi,
                                (false, true) => g_lo,
                                (true, true) => 0.0,
                            }
                        }
                    };
                }
            }
        }
    }
}

/// Scales the weights of `s` by the open fraction 1 − α of their cells (0 for a cell left out
/// of the pressure solve: its continuity is not solved, so particle volume there would leave
/// the gas's balance, and a punch would draw that much less gas) and renormalises them
/// (unchanged if every cell is solid or left out).
pub(super) fn open_weights(s: &mut Stencil, cell_solid: &[f64], excluded: &[bool]) {
    let mut open = s.weights;
    for (w, &c) in open.iter_mut().zip(&s.cells) {
        let c = c as usize;
        *w *= if excluded[c] { 0.0 } else { 1.0 - cell_solid[c] };
    }
    let total: f64 = open.iter().sum();
    if total > 0.0 && total < 1.0 {
        s.weights = open.map(|w| w / total);
    }
}

/// Pressure of the cells left out of the solve (inside walls) next to solved ones: the mean
/// of their solved neighbours, so that a cell a wall uncovers starts from its surroundings'
/// pressure (no spike) and the predictor's ∇p at a cut face sees no stale value.
pub(super) fn extend_pressure_into_walls(g: &Grid, excluded: &[bool], p: &mut [f64]) {
    let [nx, ny, nz] = g.cells;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = g.cell(i, j, k);
                if !excluded[c] {
                    continue;
                }
                let (mut sum, mut count) = (0.0, 0);
                for a in 0..3 {
                    for side in [-1isize, 1] {
                        let mut x = [i as isize, j as isize, k as isize];
                        x[a] += side;
                        let n = g.cells[a] as isize;
                        if g.periodic(a) {
                            x[a] = x[a].rem_euclid(n);
                        } else if x[a] < 0 || x[a] >= n {
                            continue;
                        }
                        let nb = g.cell(x[0] as usize, x[1] as usize, x[2] as usize);
                        if !excluded[nb] {
                            sum += p[nb];
                            count += 1;
                        }
                    }
                }
                if count > 0 {
                    p[c] = sum / count as f64;
                }
            }
        }
    }
}

pub(super) fn gather_scalar(s: &Stencil, field: &[f64]) -> f64 {
    s.cells
        .iter()
        .zip(&s.weights)
        .map(|(&c, &w)| w * field[c as usize])
        .sum()
}

pub(super) fn gather_vector(s: &Stencil, field: &[Vec3]) -> Vec3 {
    s.cells
        .iter()
        .zip(&s.weights)
        .fold(Vec3::zeros(), |acc, (&c, &w)| acc + field[c as usize] * w)
}
