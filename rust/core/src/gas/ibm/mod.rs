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
use crate::lanes::Vec3;
use crate::walls::motion::Pose;
use crate::walls::sdf::{Aabb, Evaluation};
use crate::walls::{PlacedWall, Wall};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Volume of the unit cube below the plane m·x = α, for m sorted ascending, m ≥ 0, Σ m = 1
/// \[-\] (Scardovelli & Zaleski 2000, eq. 2.6 of the 3-D case), written so that no case
/// divides by a vanishing m₁ (the differences it divides are smaller than m₁).
fn volume_below(m: [f64; 3], alpha: f64) -> f64 {
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= 1.0 {
        return 1.0;
    }
    if alpha > 0.5 {
        return 1.0 - volume_below(m, 1.0 - alpha);
    }
    let [m1, m2, m3] = m;
    let m12 = m1 + m2;
    // α³ − (α − m1)³ = m1 · a3.
    let b = alpha - m1;
    let a3 = alpha * alpha + alpha * b + b * b;
    if alpha < m1 {
        alpha * alpha * alpha / (6.0 * m1 * m2 * m3)
    } else if alpha < m2 {
        (alpha * b + m1 * m1 / 3.0) / (2.0 * m2 * m3)
    } else if alpha < m12.min(m3) {
        let t = alpha - m2;
        (a3 - t * t * t / m1) / (6.0 * m2 * m3)
    } else if m12 <= m3 {
        (alpha - 0.5 * m12) / m3
    } else {
        // m3 ≤ α ≤ 1/2 < m12: the three corners beyond the plane all cut off.
        let (t2, t3) = (alpha - m2, alpha - m3);
        (a3 - (t2 * t2 * t2 + t3 * t3 * t3) / m1) / (6.0 * m2 * m3)
    }
}

/// Solid fraction \[-\] of the cube of side `h` \[m\] centred where φ = `value` \[m\] with
/// gradient `gradient` \[-\], φ taken linear over the cube (exact for planes).
pub fn cube_solid_fraction(value: f64, gradient: Vec3, h: f64) -> f64 {
    let m = gradient.abs();
    let s = m.x + m.y + m.z;
    if s.is_nan() || s <= 1e-300 {
        return if value > 0.0 { 1.0 } else { 0.0 };
    }
    let mut sorted = [m.x / s, m.y / s, m.z / s];
    sorted.sort_by(f64::total_cmp);
    // Solid where m̂·ξ > 1/2 − φ/(h s) in cube coordinates ξ ∈ [0, 1]³ (axes flipped so that
    // m̂ ≥ 0); by the cube's symmetry its volume is V(1/2 + φ/(h s)).
    volume_below(sorted, 0.5 + value / (h * s))
}

/// The walls at one time, as one solid: φ = max over the walls, and which wall that is.
struct Solid<'a> {
    /// All the walls; `placed` names those of the solid.
    walls: &'a [Wall],
    /// (index into `walls`, pose, whether displaced) of each wall of the solid.
    placed: &'a [(usize, Pose, bool)],
    lipschitz: f64,
}

impl<'a> Solid<'a> {
    /// Wall `k` of the solid at its pose.
    #[inline]
    fn wall(&self, k: usize) -> PlacedWall<'a> {
        let (w, pose, displaced) = self.placed[k];
        PlacedWall::from_parts(&self.walls[w], pose, displaced)
    }

    #[inline]
    fn evaluate(&self, x: &Vec3) -> (Evaluation, usize) {
        let mut best = (self.wall(0).evaluate(x), 0);
        for w in 1..self.placed.len() {
            let e = self.wall(w).evaluate(x);
            if e.value > best.0.value {
                best = (e, w);
            }
        }
        best
    }

    /// Solid fraction of the cube of side `h` centred at `c`, where the walls give `e`.
    fn fraction_from(&self, c: &Vec3, h: f64, subdivisions: u32, e: Evaluation) -> f64 {
        let reach = 0.5 * 3f64.sqrt() * h * self.lipschitz;
        if e.value >= reach {
            return 1.0;
        }
        if e.value <= -reach {
            return 0.0;
        }
        if subdivisions == 0 {
            if self.placed.len() == 1 {
                return cube_solid_fraction(e.value, e.gradient, h);
            }
            // Walls that touch without overlapping (a punch in its die) fill the leaf
            // together: their fractions add (overlaps are clipped at 1).
            let total: f64 = (0..self.placed.len())
                .map(|w| {
                    let e = self.wall(w).evaluate(c);
                    if e.value <= -reach {
                        0.0
                    } else {
                        cube_solid_fraction(e.value, e.gradient, h)
                    }
                })
                .sum();
            return total.min(1.0);
        }
        let q = 0.25 * h;
        let mut sum = 0.0;
        for corner in 0..8 {
            let s = |a: usize| if corner >> a & 1 == 1 { q } else { -q };
            let x = c + Vec3::new(s(0), s(1), s(2));
            let (e, _) = self.evaluate(&x);
            sum += self.fraction_from(&x, 0.5 * h, subdivisions - 1, e);
        }
        0.125 * sum
    }
}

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

/// A box of indices, `lo` inclusive, `hi` exclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct IndexBox {
    lo: [usize; 3],
    hi: [usize; 3],
}

impl IndexBox {
    fn count(&self) -> usize {
        (0..3).map(|a| self.hi[a].saturating_sub(self.lo[a])).product()
    }

    fn for_each(&self, mut f: impl FnMut([usize; 3])) {
        for k in self.lo[2]..self.hi[2] {
            for j in self.lo[1]..self.hi[1] {
                for i in self.lo[0]..self.hi[0] {
                    f([i, j, k]);
                }
            }
        }
    }
}

fn dims_of(grid: &Grid, kind: usize) -> [usize; 3] {
    if kind == CELLS {
        grid.cells
    } else {
        grid.face_dims(kind)
    }
}

/// Centre of control volume `idx` of `kind` \[m\].
fn centre_of(grid: &Grid, kind: usize, idx: [usize; 3]) -> Vec3 {
    let h = grid.spacing;
    Vec3::new(
        grid.origin.x + h * (idx[0] as f64 + if kind == 0 { 0.0 } else { 0.5 }),
        grid.origin.y + h * (idx[1] as f64 + if kind == 1 { 0.0 } else { 0.5 }),
        grid.origin.z + h * (idx[2] as f64 + if kind == 2 { 0.0 } else { 0.5 }),
    )
}

fn flat(dims: [usize; 3], idx: [usize; 3]) -> usize {
    idx[0] + dims[0] * (idx[1] + dims[1] * idx[2])
}

impl ImmersedBoundary {
    /// The walls on `grid` at time `t` \[s\]. `None` when no wall reaches into the box and none
    /// moves (the scene needs no immersed boundary).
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
        ibm.place_moving(t);
        ibm.update_time = started.elapsed();
        Some(ibm)
    }

    /// Places the walls at time `t` \[s\]: restores the static values where moving walls were,
    /// re-evaluates the control volumes near the moving walls' surfaces with all walls.
    pub fn update(&mut self, t: f64) {
        if self.walls.iter().all(|w| w.motion.is_static()) {
            return;
        }
        let started = Instant::now();
        self.place_moving(t);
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

    fn place_moving(&mut self, t: f64) {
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
                    evaluate_box_near_into(&grid, &solid, kind, *b, self.subdivisions, &mut values[kind]);
                }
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

/// Whether any cell, or any face off the box's own faces (whose velocities the box's
/// boundary conditions fix), is partly solid.
fn reaches_into_box(grid: &Grid, solid: &[Vec<f64>; KINDS]) -> bool {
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
fn excluded_cells_into(grid: &Grid, role: &[Vec<FaceRole>; 3], out: &mut Vec<bool>) {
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
fn index_box(grid: &Grid, kind: usize, bounds: &Aabb, margin: f64) -> IndexBox {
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
/// inside, one evaluation; only the control volumes the surface cuts are subdivided.
fn evaluate_box_near_into(
    grid: &Grid,
    solid: &Solid<'_>,
    kind: usize,
    b: IndexBox,
    subdivisions: u32,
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
    out.par_chunks_mut(plane).enumerate().for_each(|(kk, values)| {
        let k = b.lo[2] + kk;
        let mut n = 0;
        for j in b.lo[1]..b.hi[1] {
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
fn snap(alpha: f64) -> f64 {
    if alpha > 1.0 - 1e-9 {
        1.0
    } else {
        alpha
    }
}

fn probe_of(e: &Evaluation) -> Probe {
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
fn sample_at(solid: &Solid<'_>, c: &Vec3, h: f64, subdivisions: u32) -> Sample {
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
fn evaluate_box(grid: &Grid, solid: &Solid<'_>, kind: usize, b: IndexBox, subdivisions: u32) -> Vec<Option<Sample>> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gas::grid::Boundary;
    use crate::walls::motion::Motion;
    use crate::walls::sdf::Shape;
    use std::f64::consts::PI;

    /// Brute-force volume of {φ_c + g·(x − c) > 0} over the unit cube by a fine midpoint rule.
    fn brute(value: f64, g: Vec3, n: usize) -> f64 {
        let mut inside = 0usize;
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let x = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) / n as f64 - Vec3::repeat(0.5);
                    if value + g.dot(&x) > 0.0 {
                        inside += 1;
                    }
                }
            }
        }
        inside as f64 / (n * n * n) as f64
    }

    /// The plane–cube volume agrees with brute force for general, axis-aligned and
    /// nearly degenerate normals at many offsets (error of the n = 200 midpoint rule ≈ 1e-3).
    #[test]
    fn plane_cube_volume_matches_brute_force() {
        let normals = [
            Vec3::new(0.3, -0.5, 0.81),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.7, 0.7),
            Vec3::new(1e-9, 0.4, -0.9),
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(0.2, 0.9, 0.9),
        ];
        let mut worst: f64 = 0.0;
        for g in normals {
            let g = g.normalize();
            for s in -10..=10 {
                let value = s as f64 * 0.09;
                let exact = cube_solid_fraction(value, g, 1.0);
                worst = worst.max((exact - brute(value, g, 200)).abs());
                // Complement symmetry.
                let other = cube_solid_fraction(-value, -g, 1.0);
                assert!((exact + other - 1.0).abs() < 1e-12);
            }
        }
        assert!(worst < 4e-3, "{worst}");
        // Continuity across the case boundaries of a skewed normal.
        let g = Vec3::new(0.1, 0.3, 0.6);
        let mut last = 0.0;
        for s in 0..=2000 {
            let v = -0.5 + s as f64 * 0.0005;
            let f = cube_solid_fraction(v, g, 1.0);
            assert!(f >= last - 1e-15 && f - last < 2e-3, "jump at {v}: {last} -> {f}");
            last = f;
        }
    }

    fn grid(n: usize, h: f64, origin: [f64; 3]) -> Grid {
        Grid::new([n; 3], h, origin, [Boundary::wall(); 6]).unwrap()
    }

    /// Σ α V of the cells against the exact volume of a sphere and of a rotated box at
    /// sub-cell offsets, for 0, 1 and 2 subdivisions.
    #[test]
    fn solid_volume_of_sphere_and_box_converges() {
        let h = 1.0 / 16.0;
        let g = grid(24, h, [-0.75; 3]);
        let radius: f64 = 0.37;
        let sphere_volume = 4.0 / 3.0 * PI * radius.powi(3);
        let half = Vec3::new(0.31, 0.22, 0.17);
        let box_volume = 8.0 * half.x * half.y * half.z;
        let rotation =
            nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(Vec3::new(1.0, 2.0, 3.0)), 0.6);
        let mut report = Vec::new();
        for subdivisions in 0..3 {
            let mut worst_sphere: f64 = 0.0;
            let mut worst_box: f64 = 0.0;
            for offset in [0.0, 0.25, 0.5, 0.13] {
                let d = Vec3::repeat(offset * h);
                let sphere = Wall::new(Shape::Sphere { radius }.transformed(Default::default(), d), 0);
                let cube = Wall::new(Shape::Box { half_extents: half }.transformed(rotation, d), 0);
                for (wall, exact, worst) in [
                    (sphere, sphere_volume, &mut worst_sphere),
                    (cube, box_volume, &mut worst_box),
                ] {
                    let ibm =
                        ImmersedBoundary::new(&g, vec![wall], Forcing::VolumeFraction, subdivisions, 0.0).unwrap();
                    let v: f64 = ibm.cell_solid().iter().sum::<f64>() * h * h * h;
                    *worst = worst.max((v / exact - 1.0).abs());
                }
            }
            report.push((subdivisions, worst_sphere, worst_box));
        }
        println!("solid volume relative errors (subdivisions, sphere, rotated box): {report:?}");
        // Measured: sphere (R = 5.9 h) 0.74 %, 0.18 %, 0.045 %; rotated box 1.9 %, 0.43 %,
        // 0.11 %: second order in the leaf size (each subdivision divides the error by 4).
        assert!(
            report[0].1 < 1e-2 && report[1].1 < 2.5e-3 && report[2].1 < 7e-4,
            "{report:?}"
        );
        assert!(
            report[0].2 < 2.5e-2 && report[1].2 < 6e-3 && report[2].2 < 1.6e-3,
            "{report:?}"
        );
        for w in report.windows(2) {
            assert!(
                w[0].1 / w[1].1 > 3.5 && w[0].2 / w[1].2 > 3.5,
                "order below 2: {report:?}"
            );
        }
    }

    /// A moving wall's α follows it, and the static values come back where it has left.
    #[test]
    fn moving_wall_updates_and_restores() {
        let h = 0.1;
        let g = grid(10, h, [0.0; 3]);
        let floor = Wall::plane([0.0, 0.0, 0.2], [0.0, 0.0, 1.0], 0).unwrap();
        let ball = Wall::new(
            Shape::Sphere { radius: 0.15 }.transformed(Default::default(), Vec3::new(0.3, 0.55, 0.65)),
            0,
        )
        .moving(Motion::Linear {
            velocity: Vec3::new(1.0, 0.0, 0.0),
            start: 0.0,
            stop: f64::INFINITY,
        });
        let mut ibm = ImmersedBoundary::new(&g, vec![floor.clone(), ball], Forcing::Interpolated, 2, 0.0).unwrap();
        let volume = |ibm: &ImmersedBoundary| ibm.cell_solid().iter().sum::<f64>() * h * h * h;
        let floor_only = ImmersedBoundary::new(&g, vec![floor], Forcing::Interpolated, 2, 0.0).unwrap();
        let sphere = 4.0 / 3.0 * PI * 0.15f64.powi(3);
        for t in [0.0, 0.2, 0.4] {
            ibm.update(t);
            let v = volume(&ibm) - volume(&floor_only);
            // R = 1.5 h: two subdivisions give the volume within 1 %.
            assert!((v / sphere - 1.0).abs() < 1e-2, "t = {t}: {v} vs {sphere}");
            // Face velocity of the ball where it is solid, zero in the floor.
            let c = g.face(0, 3 + (t / h).round() as usize, 5, 6);
            assert_eq!(ibm.solid[0][c], 1.0);
            assert_eq!(ibm.wall_velocity[0][c], 1.0);
            assert_eq!(ibm.owner[0][c], 1);
        }
        // Where the ball was at t = 0, only the floor remains; once it has left the box, the
        // static values are back everywhere.
        assert_eq!(ibm.cell_solid()[g.cell(3, 5, 6)], 0.0);
        ibm.update(2.0);
        assert_eq!(ibm.solid, floor_only.solid);
        assert!(ibm.wall_velocity.iter().all(|u| u.iter().all(|&v| v == 0.0)));
    }

    /// Cells wholly inside a wall are excluded; a scene whose walls stay outside the box
    /// needs no immersed boundary.
    #[test]
    fn excluded_cells_and_no_ibm_when_walls_are_outside() {
        let g = grid(8, 0.1, [0.0; 3]);
        let floor = Wall::plane([0.0, 0.0, 0.32], [0.0, 0.0, 1.0], 0).unwrap();
        let ibm = ImmersedBoundary::new(&g, vec![floor.clone()], Forcing::VolumeFraction, 1, 0.0).unwrap();
        // Cells k = 0, 1, 2 are solid; the face at z = 0.3 is 70 % solid (its control volume
        // straddles the plane), so with volume fractions k = 0, 1 are excluded...
        assert_eq!(ibm.excluded_count(), 2 * 64);
        assert!((ibm.solid[2][g.face(2, 4, 4, 3)] - 0.7).abs() < 1e-12);
        // ...and with interpolation, which takes a face whose centre is in the wall as solid,
        // k = 2 as well; the faces at z = 0.35 are the forced first gas faces, 0.03 from the
        // wall: weight h/(d + h).
        let ibm = ImmersedBoundary::new(&g, vec![floor], Forcing::Interpolated, 1, 0.0).unwrap();
        assert_eq!(ibm.excluded_count(), 3 * 64);
        let FaceRole::Forced { partner, wall_weight } = ibm.role[0][g.face(0, 4, 4, 3)] else {
            panic!("{:?}", ibm.role[0][g.face(0, 4, 4, 3)]);
        };
        assert_eq!(partner as usize, g.face(0, 4, 4, 4));
        assert!((wall_weight - 0.1 / 0.13).abs() < 1e-12);
        let outside = Wall::plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0).unwrap();
        assert!(ImmersedBoundary::new(&g, vec![outside], Forcing::Interpolated, 1, 0.0).is_none());
    }
}
