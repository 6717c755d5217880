//! The immersed boundary of the gas (docs/method.md §4.2): the walls that the particles see, seen by
//! the gas through the same signed distance functions.
//!
//! Every gas control volume — a cell, or the cube of side h centred on a face, which is the
//! control volume of that face's velocity — gets a **solid fraction** α ∈ \[0, 1\], the part of
//! its volume inside a wall. The cells' α sets the open volume of the void fraction. The
//! momentum predictor's velocity u* is blended with the wall velocity U_B in the seed's form
//!
//!   u = (1 − α) u_f + α U_B,   i.e. the force  f_IB = α ε ρ_f (U_B − u_f)/Δt  \[N/m³\],
//!
//! in one of two ways ([`Forcing`]):
//!
//! * **volume fraction** (the seed's): α the face's solid fraction, u_f its own predictor.
//!   Simple and smooth in time, but the no-slip wall sits where α first reaches 1 when the
//!   step is small: up to half a cell off (first order, 3–14 % L2 error in Poiseuille flow at
//!   20 cells, tests/f_ibm.rs);
//! * **interpolated** (default, Fadlun et al. 2000): faces whose centre lies in a wall take
//!   U_B (α = 1); the first gas face next to them takes the linear profile through U_B at the
//!   wall and the predictor u_f of its neighbour one cell farther out along the axis closest to
//!   the wall normal, α = h/(d + h) with d the distance to the wall along that axis. The wall
//!   is where the SDF puts it, at any sub-cell offset.
//!
//! In both, the projection corrects only the gas part of a face, u = u** − (1 − α_p) a ∇φ (α_p
//! the face's α with volume fractions, 0 or 1 with interpolation), so the velocity in a wall
//! stays the wall's own and the mixture velocity (gas in the gas, wall velocity in the walls)
//! is discretely divergence-free: a descending punch draws exactly its swept volume through
//! every plane above it. Cells whose six faces are all solid are left out of the pressure
//! solve.
//!
//! α from the SDF: a control volume whose centre is farther than L·(√3/2)·h from the surface
//! (L the Lipschitz bound of φ: 1 for exact distance functions, √3 for sampled fields) is
//! wholly in or out, one evaluation. A cut one is split into 2³ sub-cubes `subdivisions`
//! times, and each leaf takes the exact volume of the unit cube below the plane
//! φ_c + ∇φ_c·(x − c) = 0 (Scardovelli & Zaleski 2000), so planes are exact at any offset and
//! curved or cornered surfaces converge with the leaf size.
//!
//! References: Kajishima, Takiguchi, Hamasaki & Miyake, JSME Int. J. B 44 (2001) (volume-
//! fraction body-force IBM); Scardovelli & Zaleski, J. Comput. Phys. 164 (2000) (plane–cube
//! volume); Fadlun, Verzicco, Orlandi & Mohd-Yusof, J. Comput. Phys. 161 (2000).

use crate::gas::grid::Grid;
use crate::gas::ranks::{GasOverRanks, OneProcess};
use crate::lanes::Vec3;
use crate::walls::motion::Pose;
use crate::walls::sdf::{Aabb, Evaluation};
use crate::walls::{PlacedWall, Wall};
use rayon::prelude::*;
use std::time::{Duration, Instant};

mod sampling;
mod solid_fraction;

use sampling::*;
pub use solid_fraction::cube_solid_fraction;
use solid_fraction::Solid;

/// No wall holds this control volume.
pub const NO_WALL: u16 = u16::MAX;

/// How the wall velocity is imposed on the gas faces near a wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Forcing {
    /// u = (1 − α) u* + α U_B with α the face's solid fraction (the seed's form).
    VolumeFraction,
    /// Faces inside walls take U_B, the first gas faces the linear profile through the wall
    /// (second-order wall position; the default).
    Interpolated,
}

/// What the forcing does to one face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaceRole {
    /// Gas: the predictor's value (blended with U_B by α under volume-fraction forcing).
    Open,
    /// Inside a wall: U_B, no pressure correction.
    Solid,
    /// First gas face by a wall: u = U_B + (1 − w)(u*_partner − U_B), w = h/(d + h).
    Forced {
        /// The face one cell farther from the wall \[index\].
        partner: u32,
        /// w \[-\].
        wall_weight: f64,
    },
}

/// The control volumes of one kind: the faces normal to axis 0, 1, 2, or the cells (3).
const KINDS: usize = 4;
const CELLS: usize = 3;

/// φ at a face centre and the way to the nearest wall surface from it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Probe {
    /// φ of the deepest wall at the centre \[m\] (−∞ with no wall near).
    phi: f64,
    /// ±(b + 1): the axis b closest to the wall normal and the direction along it towards
    /// the surface (for a centre in the gas, into the wall; inside a wall, out of it).
    step: i8,
    /// Distance to the surface along that axis, |φ| / |n_b| \[m\].
    distance: f64,
}

const FAR: Probe = Probe {
    phi: f64::NEG_INFINITY,
    step: 0,
    distance: f64::INFINITY,
};

/// What one evaluation of a control volume gives.
#[derive(Debug, Clone, Copy)]
struct Sample {
    alpha: f64,
    owner: usize,
    velocity: Vec3,
    probe: Probe,
}

/// Solid fractions, wall velocities and the forcing of every gas control volume, kept up to
/// date as the walls move.
#[derive(Debug, Clone)]
pub struct ImmersedBoundary {
    /// The walls (the same as the particles').
    pub walls: Vec<Wall>,
    /// How the wall velocity is imposed.
    pub forcing: Forcing,
    /// Times each cut control volume is split into 2³ (0: one plane per control volume).
    pub subdivisions: u32,
    /// α of the faces normal to x, y, z, and of the cells \[-\].
    pub solid: [Vec<f64>; KINDS],
    /// Wall velocity along the face normal at the faces normal to x, y, z \[m/s\].
    pub wall_velocity: [Vec<f64>; 3],
    /// The wall deepest at each face centre, where it is within two cells ([`NO_WALL`]
    /// elsewhere).
    pub owner: [Vec<u16>; 3],
    /// The forcing of each face (interpolated forcing; all `Open` or `Solid` by α otherwise).
    pub role: [Vec<FaceRole>; 3],
    /// Whether each cell is left out of the pressure solve (all six faces solid).
    pub excluded: Vec<bool>,
    /// Time of the placement \[s\].
    pub time: f64,
    /// Wall time spent on placements.
    pub update_time: Duration,
    /// Control volumes re-evaluated at the last update.
    pub last_update_volumes: usize,
    probe: [Vec<Probe>; 3],
    static_solid: [Vec<f64>; KINDS],
    static_owner: [Vec<u16>; 3],
    static_probe: [Vec<Probe>; 3],
    static_role: [Vec<FaceRole>; 3],
    /// Index boxes (per kind) re-evaluated at the last update for the moving walls.
    moving_boxes: Vec<[IndexBox; KINDS]>,
    grid: Grid,
    lipschitz: f64,
    /// The buffers of [`ImmersedBoundary::update`], reused from one update to the next.
    scratch: UpdateScratch,
}

/// Buffers of a moving-wall update (not state: every update overwrites them).
#[derive(Debug, Clone, Default)]
struct UpdateScratch {
    /// The moving walls: (index, pose, whether displaced).
    placed: Vec<(usize, Pose, bool)>,
    /// Their indices.
    moving: Vec<usize>,
    /// The samples of each moving wall's boxes, per kind of control volume.
    samples: Vec<[Vec<Option<Sample>>; KINDS]>,
    /// The predictor and correction coefficients before forcing ([`ImmersedBoundary::force`]).
    unforced: (Vec<f64>, Vec<f64>),
}

/// Numbers per control volume in a sample's message: present, α, wall, velocity, φ, step,
/// distance.
const SAMPLE_NUMBERS: usize = 9;

/// Every rank's share of the samples of `boxes` (each rank evaluated its rows of each box,
/// [`GasOverRanks::owns`]) put in place on every rank.
fn gather_samples(boxes: &[[IndexBox; KINDS]], samples: &mut [[Vec<Option<Sample>>; KINDS]], ranks: &dyn GasOverRanks) {
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut parts = Vec::new();
    for (bs, values) in boxes.iter().zip(samples.iter()) {
        for (b, v) in bs.iter().zip(values.iter()) {
            let width = b.hi[0] - b.lo[0];
            let mut row = vec![0.0; SAMPLE_NUMBERS * v.len()];
            let mut own = Vec::new();
            for (n, (r, s)) in row
                .chunks_exact_mut(SAMPLE_NUMBERS * width.max(1))
                .zip(v.chunks(width.max(1)))
                .enumerate()
            {
                if !ranks.owns(n) {
                    continue;
                }
                own.push(SAMPLE_NUMBERS * n * width..SAMPLE_NUMBERS * (n + 1) * width);
                for (r, s) in r.chunks_exact_mut(SAMPLE_NUMBERS).zip(s) {
                    let Some(s) = s else { continue };
                    let p = s.probe;
                    r.copy_from_slice(&[
                        1.0,
                        s.alpha,
                        s.owner as f64,
                        s.velocity.x,
                        s.velocity.y,
                        s.velocity.z,
                        p.phi,
                        p.step as f64,
                        p.distance,
                    ]);
                }
            }
            rows.push(row);
            parts.push(own);
        }
    }
    let mut fields: Vec<&mut [f64]> = rows.iter_mut().map(|r| r.as_mut_slice()).collect();
    ranks.gather_parts(&mut fields, &parts);
    for (values, row) in samples.iter_mut().flat_map(|v| v.iter_mut()).zip(&rows) {
        for (s, r) in values.iter_mut().zip(row.chunks_exact(SAMPLE_NUMBERS)) {
            *s = (r[0] != 0.0).then(|| Sample {
                alpha: r[1],
                owner: r[2] as usize,
                velocity: Vec3::new(r[3], r[4], r[5]),
                probe: Probe {
                    phi: r[6],
                    step: r[7] as i8,
                    distance: r[8],
                },
            });
        }
    }
}

impl ImmersedBoundary {
    /// The walls on `grid` at time `t` \[s\]. `None` when no wall reaches into the box and none
    /// moves (the scene needs no immersed boundary).
    ///
    /// Length: the static walls' solid fractions of every control volume kind are evaluated
    /// once here, cached for every later update of the moving ones.
    pub fn new(grid: &Grid, walls: Vec<Wall>, forcing: Forcing, subdivisions: u32, t: f64) -> Option<Self> {
        if walls.is_empty() {
            return None;
        }
        let started = Instant::now();
        let lipschitz = walls
            .iter()
            .map(|w| {
                if w.shape.finest_sample_spacing().is_some() {
                    3f64.sqrt()
                } else {
                    1.0
                }
            })
            .fold(1.0, f64::max);
        let mut ibm = ImmersedBoundary {
            solid: std::array::from_fn(|k| vec![0.0; dims_of(grid, k).iter().product()]),
            wall_velocity: std::array::from_fn(|k| vec![0.0; grid.face_count(k)]),
            owner: std::array::from_fn(|k| vec![NO_WALL; grid.face_count(k)]),
            role: std::array::from_fn(|k| vec![FaceRole::Open; grid.face_count(k)]),
            excluded: Vec::new(),
            time: t,
            update_time: Duration::ZERO,
            last_update_volumes: 0,
            probe: std::array::from_fn(|k| vec![FAR; grid.face_count(k)]),
            static_solid: Default::default(),
            static_owner: Default::default(),
            static_probe: Default::default(),
            static_role: Default::default(),
            moving_boxes: Vec::new(),
            scratch: UpdateScratch::default(),
            grid: grid.clone(),
            lipschitz,
            forcing,
            subdivisions,
            walls,
        };
        let fixed: Vec<usize> = (0..ibm.walls.len())
            .filter(|&w| ibm.walls[w].motion.is_static())
            .collect();
        if !fixed.is_empty() {
            let placed: Vec<(usize, Pose, bool)> = fixed
                .iter()
                .map(|&w| {
                    let wall = PlacedWall::at(&ibm.walls[w], t);
                    (w, wall.pose, wall.displaced())
                })
                .collect();
            let solid = Solid {
                walls: &ibm.walls,
                placed: &placed,
                lipschitz,
            };
            let whole: [IndexBox; KINDS] = std::array::from_fn(|kind| IndexBox {
                lo: [0; 3],
                hi: dims_of(grid, kind),
            });
            let samples: Vec<Vec<Option<Sample>>> = whole
                .iter()
                .enumerate()
                .map(|(kind, b)| evaluate_box(grid, &solid, kind, *b, subdivisions))
                .collect();
            for (kind, values) in samples.into_iter().enumerate() {
                ibm.store(kind, whole[kind], &values, &fixed);
            }
            for (a, b) in whole.iter().take(3).enumerate() {
                ibm.assign_roles(a, *b);
            }
        }
        let any_moving = ibm.walls.iter().any(|w| !w.motion.is_static());
        if !any_moving && !reaches_into_box(grid, &ibm.solid) {
            return None;
        }
        ibm.static_solid = ibm.solid.clone();
        ibm.static_owner = ibm.owner.clone();
        ibm.static_probe = ibm.probe.clone();
        ibm.static_role = ibm.role.clone();
        ibm.place_moving(t, &OneProcess);
        ibm.update_time = started.elapsed();
        Some(ibm)
    }

    /// Places the walls at time `t` \[s\]: restores the static values where moving walls were,
    /// re-evaluates the control volumes near the moving walls' surfaces with all walls.
    pub fn update(&mut self, t: f64) {
        self.update_with(t, &OneProcess);
    }

    /// [`Self::update`] over ranks: each rank samples its share of every box's planes, the
    /// samples gathered onto every rank (the same bits as one process's).
    pub fn update_with(&mut self, t: f64, ranks: &dyn GasOverRanks) {
        if self.walls.iter().all(|w| w.motion.is_static()) {
            return;
        }
        let started = Instant::now();
        self.place_moving(t, ranks);
        self.update_time += started.elapsed();
    }

    /// Writes the samples of box `b` of `kind` (in index order; None keeps what is there);
    /// `index` maps the evaluated walls to the wall list.
    fn store(&mut self, kind: usize, b: IndexBox, values: &[Option<Sample>], index: &[usize]) {
        let dims = dims_of(&self.grid, kind);
        let mut n = 0;
        b.for_each(|idx| {
            let sample = values[n];
            n += 1;
            let Some(v) = sample else { return };
            let f = flat(dims, idx);
            self.solid[kind][f] = v.alpha;
            if kind < 3 {
                // The nearest wall's velocity wherever a face may be forced by it.
                let near = v.alpha > 0.0 || v.probe.distance < 2.0 * self.grid.spacing;
                self.owner[kind][f] = if near { index[v.owner] as u16 } else { NO_WALL };
                self.wall_velocity[kind][f] = if near { v.velocity[kind] } else { 0.0 };
                self.probe[kind][f] = v.probe;
            }
        });
    }

    /// Writes the samples of the moving walls over the static values: solid fractions add
    /// (clipped at 1: exact where walls touch without overlapping, as a punch in its die), the
    /// deeper wall at a face centre gives its velocity and probe.
    fn store_over_static(&mut self, kind: usize, b: IndexBox, values: &[Option<Sample>], moving: &[usize]) {
        let dims = dims_of(&self.grid, kind);
        let h = self.grid.spacing;
        let mut n = 0;
        b.for_each(|idx| {
            let sample = values[n];
            n += 1;
            let Some(v) = sample else { return };
            let f = flat(dims, idx);
            self.solid[kind][f] = snap(self.static_solid[kind][f] + v.alpha);
            if kind < 3 {
                let fixed = self.static_probe[kind][f];
                if v.probe.phi > fixed.phi {
                    let near = v.alpha > 0.0 || v.probe.distance < 2.0 * h;
                    self.owner[kind][f] = if near { moving[v.owner] as u16 } else { NO_WALL };
                    self.wall_velocity[kind][f] = if near { v.velocity[kind] } else { 0.0 };
                    self.probe[kind][f] = v.probe;
                } else {
                    self.owner[kind][f] = self.static_owner[kind][f];
                    self.wall_velocity[kind][f] = 0.0;
                    self.probe[kind][f] = fixed;
                }
            }
        });
    }

    /// The role of every face of box `b` normal to `a` from the probes.
    fn assign_roles(&mut self, a: usize, b: IndexBox) {
        let dims = self.grid.face_dims(a);
        b.for_each(|idx| {
            let f = flat(dims, idx);
            self.role[a][f] = match self.forcing {
                Forcing::VolumeFraction => {
                    if self.solid[a][f] >= 1.0 {
                        FaceRole::Solid
                    } else {
                        FaceRole::Open
                    }
                }
                Forcing::Interpolated => self.interpolated_role(a, dims, idx),
            };
        });
    }

    fn interpolated_role(&self, a: usize, dims: [usize; 3], idx: [usize; 3]) -> FaceRole {
        let f = flat(dims, idx);
        let p = self.probe[a][f];
        if p.phi >= 0.0 {
            return FaceRole::Solid;
        }
        if p.step == 0 || p.distance >= self.grid.spacing {
            return FaceRole::Open;
        }
        let axis = (p.step.unsigned_abs() - 1) as usize;
        let towards = p.step.signum() as isize;
        let at = |offset: isize| -> Option<usize> {
            let mut x = idx;
            let v = x[axis] as isize + offset;
            if v < 0 || v >= dims[axis] as isize {
                return None;
            }
            x[axis] = v as usize;
            Some(flat(dims, x))
        };
        match (at(towards), at(-towards)) {
            (Some(wall_side), Some(partner))
                if self.probe[a][wall_side].phi >= 0.0 && self.probe[a][partner].phi < 0.0 =>
            {
                let h = self.grid.spacing;
                FaceRole::Forced {
                    partner: partner as u32,
                    wall_weight: h / (p.distance + h),
                }
            }
            _ => FaceRole::Open,
        }
    }

    fn place_moving(&mut self, t: f64, ranks: &dyn GasOverRanks) {
        self.time = t;
        let grid = self.grid.clone();
        for m in 0..self.moving_boxes.len() {
            for (kind, b) in self.moving_boxes[m].into_iter().enumerate() {
                self.restore_static(kind, b);
            }
        }
        self.moving_boxes.clear();
        self.last_update_volumes = 0;
        let mut scratch = std::mem::take(&mut self.scratch);
        let UpdateScratch {
            placed,
            moving,
            samples,
            ..
        } = &mut scratch;
        moving.clear();
        moving.extend((0..self.walls.len()).filter(|&w| !self.walls[w].motion.is_static()));
        if !moving.is_empty() {
            let margin = self.lipschitz * grid.spacing;
            placed.clear();
            for &w in moving.iter() {
                let wall = PlacedWall::at(&self.walls[w], t);
                let bounds = wall.surface_bounds();
                self.moving_boxes
                    .push(std::array::from_fn(|kind| index_box(&grid, kind, &bounds, margin)));
                placed.push((w, wall.pose, wall.displaced()));
            }
            // The moving walls alone; their fractions add to the static ones.
            let solid = Solid {
                walls: &self.walls,
                placed,
                lipschitz: self.lipschitz,
            };
            samples.resize_with(moving.len(), Default::default);
            for (bs, values) in self.moving_boxes.iter().zip(samples.iter_mut()) {
                for (kind, b) in bs.iter().enumerate() {
                    let share = ranks.rank_and_size();
                    evaluate_box_near_into(&grid, &solid, kind, *b, self.subdivisions, share, &mut values[kind]);
                }
            }
            if !ranks.is_one_process() {
                gather_samples(&self.moving_boxes, samples, ranks);
            }
            for m in 0..moving.len() {
                let bs = self.moving_boxes[m];
                for (kind, v) in samples[m].iter().enumerate() {
                    self.last_update_volumes += v.iter().filter(|s| s.is_some()).count();
                    self.store_over_static(kind, bs[kind], v, moving);
                }
            }
            for m in 0..self.moving_boxes.len() {
                for (a, b) in self.moving_boxes[m].into_iter().take(3).enumerate() {
                    self.assign_roles(a, b);
                }
            }
        }
        self.scratch = scratch;
        excluded_cells_into(&grid, &self.role, &mut self.excluded);
    }

    fn restore_static(&mut self, kind: usize, b: IndexBox) {
        let dims = dims_of(&self.grid, kind);
        b.for_each(|idx| {
            let f = flat(dims, idx);
            self.solid[kind][f] = self.static_solid[kind][f];
            if kind < 3 {
                self.owner[kind][f] = self.static_owner[kind][f];
                self.wall_velocity[kind][f] = 0.0;
                self.probe[kind][f] = self.static_probe[kind][f];
                self.role[kind][f] = self.static_role[kind][f];
            }
        });
    }

    /// α of the cells \[-\].
    pub fn cell_solid(&self) -> &[f64] {
        &self.solid[CELLS]
    }

    /// Number of cells left out of the pressure solve.
    pub fn excluded_count(&self) -> usize {
        self.excluded.iter().filter(|&&e| e).count()
    }

    /// Whether face `f` normal to `a` lies in a wall (it carries U_B and no correction).
    #[inline]
    pub fn is_solid_face(&self, a: usize, f: usize) -> bool {
        self.role[a][f] == FaceRole::Solid
    }

    /// The wall's share α_p of face `f` normal to `a` \[-\]: 1 inside a wall, the face's solid
    /// fraction at an open face under volume-fraction forcing, 0 at a gas face. The face's
    /// velocity is u = (1 − α_p) u_gas + α_p U_B.
    #[inline]
    pub fn wall_share(&self, a: usize, f: usize) -> f64 {
        match self.role[a][f] {
            FaceRole::Solid => 1.0,
            FaceRole::Open if self.forcing == Forcing::VolumeFraction => self.solid[a][f],
            _ => 0.0,
        }
    }

    /// The part of the volume flux per unit area through face `f` normal to `a` that ε_f u
    /// leaves out \[m/s\]: α_p (1 − ε_f) U_B, with ε_f \[-\] the face's void fraction. A wall
    /// holds no particles, so its share of the face carries its whole volume, U_B, not the
    /// void fraction of the powder beside it; the flux of the mixture of gas and walls,
    ///
    ///   F = ε_f (u − α_p U_B) + α_p U_B = ε_f u + α_p (1 − ε_f) U_B,
    ///
    /// is what the continuity equation balances (with ε_f u alone, powder resting on a
    /// descending punch made the die draw ~10 % less gas than the punch sweeps).
    #[inline]
    pub fn wall_flux_excess(&self, a: usize, f: usize, face_eps: f64) -> f64 {
        let share = self.wall_share(a, f);
        if share == 0.0 {
            return 0.0;
        }
        share * (1.0 - face_eps) * self.wall_velocity[a][f]
    }

    /// Imposes the walls on the predictor `u` of the faces normal to `a` for which `solved`
    /// holds, and scales the correction coefficients `coefficient` (a = ε/(ερ/Δt + K)) of the
    /// projection by the open part of each face (solid faces get none). `pressure_gradient(f)`
    /// is ∂p⁰/∂x_a at face f \[Pa/m\].
    ///
    /// A forced face takes the linear profile through the wall of its partner's predictor
    /// without the old pressure gradient, ũ = u* + a ∇p⁰, and then its own −a ∇p⁰, as any
    /// gas face has: with the correction −a ∇φ the step ends with the full −a ∇p of the new
    /// pressure. (Forcing u* itself would drop ∇p⁰ at the forced faces every step, and the
    /// incremental pressure would accumulate the correction that puts it back until the
    /// coupled flow runs away.)
    pub fn force(
        &mut self,
        a: usize,
        u: &mut [f64],
        coefficient: &mut [f64],
        solved: impl Fn(usize) -> bool,
        pressure_gradient: impl Fn(usize) -> f64,
    ) {
        let (predictor, open_coefficient) = &mut self.scratch.unforced;
        predictor.clear();
        predictor.extend_from_slice(u);
        open_coefficient.clear();
        open_coefficient.extend_from_slice(coefficient);
        for f in 0..u.len() {
            let u_wall = self.wall_velocity[a][f];
            match self.role[a][f] {
                FaceRole::Solid => {
                    coefficient[f] = 0.0;
                    if solved(f) {
                        u[f] = u_wall;
                    }
                }
                FaceRole::Open => {
                    let alpha = self.solid[a][f];
                    if self.forcing == Forcing::VolumeFraction && alpha > 0.0 {
                        coefficient[f] *= 1.0 - alpha;
                        if solved(f) {
                            u[f] = (1.0 - alpha) * predictor[f] + alpha * u_wall;
                        }
                    }
                }
                FaceRole::Forced { partner, wall_weight } => {
                    if solved(f) {
                        let p = partner as usize;
                        let free = predictor[p] + open_coefficient[p] * pressure_gradient(p);
                        u[f] =
                            u_wall + (1.0 - wall_weight) * (free - u_wall) - open_coefficient[f] * pressure_gradient(f);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
