//! One gas step: the locally volume-averaged equations (docs/method.md §3, "model A", −ε∇p)
//!
//!   ∂(ε ρ u)/∂t + ∇·(ε ρ u u) = −ε ∇p + f_d + ∇·(ε μ ∇u) + ε ρ g,     ∂ε/∂t + ∇·(ε u) = 0,
//!
//! advanced by an incremental projection on the MAC grid, with the drag
//! f_d = Σ_p β_p/(1 − ε_p) V_p (v_p − u)/V_cell linear in u and taken implicitly:
//!
//! 1. predictor  (ε¹ρ/Δt + K) u* = ε⁰ρ u⁰/Δt − ρ A(u⁰) + D(u⁰) + ε¹ρ g − ε¹ ∇p⁰ + K v̄,
//! 2. pressure   −∇·(c ∇φ) = −(∇·(ε¹ u*) + (ε¹ − ε⁰)/Δt),   c = ε¹ a,  a = ε¹/(ε¹ρ/Δt + K),
//! 3. correction u = u* − a ∇φ,  p = p⁰ + φ,
//!
//! so the drag is implicit in the momentum and in the pressure equation: a dense bed, where
//! K ≫ ερ/Δt, gives Darcy's law ε u = −(ε²/K) ∇p whatever the gas step (docs/method.md §2, C5).
//! At a face in a moving wall, ε u in the continuity is the flux of the mixture of gas and
//! wall, ε u + α_p (1 − ε) U_B: the wall carries its whole volume
//! ([`ImmersedBoundary::wall_flux_excess`]).
//! A: ∇·(ε u u) in flux form with van Leer–limited upwind reconstruction (second order,
//! bounded); D: the viscous term, central. Both explicit (the step is limited by CFL and the
//! viscous number, [`GasSolver::stable_time_step`]).
//!
//! References: Kim & Moin, J. Comput. Phys. 59 (1985) (projection on a MAC grid);
//! Kawaguchi, Tanaka & Tsuji, Powder Technol. 96 (1998) (DEM-CFD, volume-averaged equations);
//! van Leer, J. Comput. Phys. 14 (1974).
//!
//! The stages live in this folder, in the order a step runs them: the drag spread to the grid
//! and the forces on the particles ([`drag`]), the momentum predictor and its stencils
//! ([`momentum`]), the pressure equation and the correction ([`projection`]); [`config`] holds
//! the settings and [`faces`] the operations on the MAC grid's faces and cells they share.

use crate::error::{require_positive, DemError, Result};
use crate::gas::coupling::{in_packing, stencil, DragLaw, PackedSurface, Stencil};
use crate::gas::grid::{Boundary, Grid};
use crate::gas::ibm::{Forcing, ImmersedBoundary};
use crate::gas::poisson::{CholeskySolver, Level, Multigrid, SolveReport};
use crate::gas::ranks::{GasOverRanks, OneProcess};
use crate::lanes::Vec3;
use crate::state::State;
use crate::walls::Wall;
use rayon::prelude::*;
use std::time::{Duration, Instant};

mod config;
mod drag;
mod faces;
mod momentum;
mod projection;

pub use config::{GasConfig, PressureSolver};
pub use faces::face_cells;
use faces::*;

/// The particles as the gas sees them (slot order of the DEM; SI units).
#[derive(Debug, Clone, Copy)]
pub struct ParticleView<'a> {
    /// Centres \[m\].
    pub positions: &'a [Vec3],
    /// Velocities \[m/s\].
    pub velocities: &'a [Vec3],
    /// Radii \[m\].
    pub radii: &'a [f64],
    /// Particle–particle contacts of each particle (empty: not known, and no particle counts
    /// as part of a packing, [`in_packing`]).
    pub contacts: &'a [u32],
    /// Material index of each particle (empty: every particle of material 0).
    pub material: &'a [u16],
    /// Coarse-grain ratio ℓ of each material \[-\] (empty: every material 1): a particle of
    /// diameter d stands for ℓ³ of diameter d/ℓ, and its drag is β at d/ℓ over its own
    /// volume (docs/coarse_graining.md §3).
    pub coarse_grain: &'a [f64],
}

impl ParticleView<'_> {
    /// The diameter β is taken at for particle `p` of diameter `diameter` \[m\]: that of the
    /// original particles it stands for, d/ℓ (d itself, bit for bit, when ℓ = 1).
    #[inline]
    pub fn drag_diameter(&self, p: usize, diameter: f64) -> f64 {
        let material = self.material.get(p).copied().unwrap_or(0) as usize;
        match self.coarse_grain.get(material) {
            Some(&ratio) if ratio != 1.0 => diameter / ratio,
            _ => diameter,
        }
    }
}

/// The range of cell indices the stencils touch (empty without particles): the window outside
/// which a rank's shares are zero.
fn touched_cells(stencils: &[Stencil]) -> std::ops::Range<usize> {
    let (lo, hi) = stencils
        .iter()
        .flat_map(|s| s.cells.iter())
        .fold((u32::MAX, 0u32), |(lo, hi), &c| (lo.min(c), hi.max(c)));
    if lo > hi {
        0..0
    } else {
        lo as usize..hi as usize + 1
    }
}

/// Wall time of the parts of a gas step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GasTimers {
    /// Void fraction and stencils.
    pub void_fraction: Duration,
    /// Drag coefficients spread to the grid, forces gathered to the particles.
    pub coupling: Duration,
    /// Momentum predictor.
    pub momentum: Duration,
    /// Pressure equation (assembly and solve) and correction.
    pub pressure: Duration,
    /// Solid fractions of the moving walls.
    pub immersed_boundary: Duration,
}

/// The gas state and the solver.
#[derive(Debug, Clone)]
pub struct GasSolver {
    /// Configuration.
    pub config: GasConfig,
    /// Face-normal interstitial velocities per axis \[m/s\].
    pub velocity: [Vec<f64>; 3],
    /// Cell pressure \[Pa\].
    pub pressure: Vec<f64>,
    /// Cell void fraction of the last step per cell volume, ε = 1 − V_particles/V_cell: the ε
    /// of the equations, in which the walls count as gas moving with the wall.
    pub void_fraction: Vec<f64>,
    /// Void fraction over each cell's open volume, 1 − V_particles/((1 − α) V_cell): the
    /// physical one, which the drag sees (equal to `void_fraction` away from walls).
    pub open_void_fraction: Vec<f64>,
    /// The walls as the gas sees them, if any reach into the box.
    pub immersed: Option<ImmersedBoundary>,
    /// Simulated time of the gas \[s\].
    pub time: f64,
    /// Gas steps taken.
    pub steps: u64,
    /// The last pressure solve.
    pub last_solve: SolveReport,
    /// Accumulated time per part.
    pub timers: GasTimers,
    /// Last pressure correction, the warm start of the next solve.
    pub(crate) correction: Vec<f64>,
    stencils: Vec<Stencil>,
    void_at_particle: Vec<f64>,
    /// K_p = β V/(1 − ε) \[kg/s\] of a particle outside packings (0 for one in a packing),
    /// spread as the faces' mean.
    drag_coefficient: Vec<f64>,
    /// R_p = K_p q_pk \[kg/s\] of a particle in a packing (converted with ε_f² on each face),
    /// 0 for the others; empty where no particle is in a packing.
    surface_resistance: Vec<f64>,
    /// Cell drag coefficient K = Σ w K_p / V \[kg m⁻³ s⁻¹\] and K v̄ of the last step, of the
    /// particles outside packings.
    k_cell: Vec<f64>,
    kv_cell: Vec<Vec3>,
    /// Σ w R_p / V and Σ w R_p v / V (empty where no particle has an R_p); a face takes ε_f²
    /// times their mean.
    r_cell: Vec<f64>,
    rv_cell: Vec<Vec3>,
    /// The Cholesky solver's symbolic analysis, made at its first use.
    cholesky: Option<std::sync::Arc<CholeskySolver>>,
    /// Buffers passed between the stages of a step (never saved).
    scratch: GasScratch,
}

/// The gas state as a checkpoint holds it ([`GasSolver::read_state`]).
#[derive(Debug, Clone)]
pub struct SavedGas {
    velocity: [Vec<f64>; 3],
    pressure: Vec<f64>,
    void_fraction: Vec<f64>,
    open_void_fraction: Vec<f64>,
    correction: Vec<f64>,
    time: f64,
    steps: u64,
    last_solve: SolveReport,
}

/// The control-volume fluxes a slab of the predictor carries to the next face: along z, one
/// per face of a plane, and along y, one per row (None: none to carry).
type SlabCarries = (Vec<Option<f64>>, Vec<Option<f64>>);

/// What the stages of a gas step hand to each other, kept between steps so that their buffers
/// are reused (not state: a checkpoint does not save it, and every step overwrites it).
#[derive(Debug, Clone, Default)]
struct GasScratch {
    /// ε⁰: the void fraction at the start of the step \[-\].
    previous_void: Vec<f64>,
    /// u*: the predicted face velocities per axis \[m/s\], after the correction the new ones.
    predicted: [Vec<f64>; 3],
    /// a = ε¹/(ε¹ρ/Δt + K) of every face per axis \[m³ s kg⁻¹\].
    coefficient: [Vec<f64>; 3],
    /// Particle volume per cell \[m³\].
    solid_volume: Vec<f64>,
    /// The cells this process's particles touch ([`touched_cells`]).
    touched: std::ops::Range<usize>,
    /// Rows of the cell fields summed over the ranks (not used by one process).
    rows: Vec<f64>,
    /// Cell-centred gas velocity \[m/s\] and pressure gradient \[Pa/m\].
    cell_velocity: Vec<Vec3>,
    pressure_gradient: Vec<Vec3>,
    /// Per particle: (K_p outside packings \[kg/s\], the ε it sees, R_p \[kg/s\]).
    particle_drag: Vec<(f64, f64, f64)>,
    /// The packed-surface fields (docs/coupling.md), when a particle is in a packing.
    packed_surface: PackedSurface,
    /// The cells' face means of ε_f² u_f and ε_f² per axis, for particles in packings.
    packed_faces: (Vec<Vec3>, Vec<Vec3>),
    /// The carries of the predictor's slabs: per slab the control-volume fluxes along z (one
    /// per face of a plane) and along y (one per row).
    carries: Vec<SlabCarries>,
    /// The right-hand side of the pressure equation per cell.
    rhs: Vec<f64>,
    /// The pressure operator (the Cholesky solver's; the multigrid keeps its own).
    pressure_level: Option<Level>,
    /// The multigrid hierarchy of the pressure operator, re-discretised every step.
    multigrid: Option<Multigrid>,
}

impl GasSolver {
    /// A gas at rest at the outlet pressure (hydrostatic from a pressure outlet when gravity
    /// acts), with no particles yet (ε = 1).
    pub fn new(config: GasConfig) -> Result<Self> {
        config.validate()?;
        let g = &config.grid;
        let n = g.cell_count();
        let mut pressure = vec![0.0; n];
        if let Some((f, p_out)) = g.boundaries.iter().enumerate().find_map(|(f, b)| match b {
            Boundary::PressureOutlet { pressure } => Some((f, *pressure)),
            _ => None,
        }) {
            // p = p_out + ρ g·(x − x_face), hydrostatic from the outlet face.
            let a = f / 2;
            let face = if f % 2 == 0 { g.origin[a] } else { g.upper()[a] };
            for k in 0..g.cells[2] {
                for j in 0..g.cells[1] {
                    for i in 0..g.cells[0] {
                        let x = g.cell_centre(i, j, k);
                        pressure[g.cell(i, j, k)] = p_out + config.density * config.gravity[a] * (x[a] - face);
                    }
                }
            }
        }
        let velocity = [0, 1, 2].map(|a| {
            let mut u = vec![0.0; g.face_count(a)];
            set_boundary_velocities(g, a, &vec![1.0; n], &mut u);
            u
        });
        Ok(GasSolver {
            velocity,
            pressure,
            void_fraction: vec![1.0; n],
            open_void_fraction: vec![1.0; n],
            immersed: None,
            time: 0.0,
            steps: 0,
            last_solve: SolveReport::default(),
            timers: GasTimers::default(),
            correction: vec![0.0; n],
            stencils: Vec::new(),
            void_at_particle: Vec::new(),
            drag_coefficient: Vec::new(),
            surface_resistance: Vec::new(),
            r_cell: Vec::new(),
            rv_cell: Vec::new(),
            k_cell: vec![0.0; n],
            kv_cell: vec![Vec3::zeros(); n],
            cholesky: None,
            scratch: GasScratch::default(),
            config,
        })
    }

    /// The largest stable explicit step \[s\]: CFL |u| Δt/h ≤ 0.5 on every axis and the viscous
    /// number ν Δt/h² ≤ 1/8 (the implicit drag sets no limit).
    pub fn stable_time_step(&self) -> f64 {
        let h = self.config.grid.spacing;
        let umax = self
            .velocity
            .iter()
            .flat_map(|u| u.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let nu = self.config.viscosity / self.config.density;
        let viscous = h * h / (8.0 * nu);
        let cfl = if umax > 0.0 { 0.5 * h / umax } else { f64::INFINITY };
        viscous.min(cfl)
    }

    /// Lets `walls` act on the gas as an immersed boundary, placed at the gas's time. A
    /// scene whose walls stay outside the box and do not move gets none.
    pub fn set_walls(&mut self, walls: Vec<Wall>) {
        self.immersed = ImmersedBoundary::new(
            &self.config.grid,
            walls,
            self.config.wall_forcing,
            self.config.wall_subdivisions,
            self.time,
        );
    }

    /// Void fraction of every cell from the particles (cloud-in-cell), floored at ε_min: per
    /// cell volume (the equations') and per open volume (the drag's).
    ///
    /// Next to walls each particle's weights are scaled by the open fraction 1 − α of their
    /// cells and renormalised, so its volume lands in open, solved cells only (Σ over cells of
    /// solid volume = Σ of particle volumes still holds); a cut cell's solid volume is clipped at
    /// (1 − ε_min)(1 − α) V_cell, the same clip for both fractions.
    fn compute_void_fraction(&mut self, particles: &ParticleView<'_>, sums: &dyn GasOverRanks) {
        let g = &self.config.grid;
        let n = g.cell_count();
        self.stencils.resize(particles.positions.len(), Stencil::default());
        self.stencils
            .par_iter_mut()
            .zip(particles.positions.par_iter())
            .for_each(|(s, x)| *s = stencil(g, x));
        if let Some(ibm) = &self.immersed {
            let (alpha, excluded) = (ibm.cell_solid(), &ibm.excluded);
            self.stencils
                .par_iter_mut()
                .for_each(|s| open_weights(s, alpha, excluded));
        }
        let solid = &mut self.scratch.solid_volume;
        solid.clear();
        solid.resize(n, 0.0);
        for (s, r) in self.stencils.iter().zip(particles.radii) {
            let v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
            for (c, w) in s.cells.iter().zip(&s.weights) {
                solid[*c as usize] += w * v;
            }
        }
        if !sums.is_one_process() {
            self.scratch.touched = touched_cells(&self.stencils);
            sums.sum_over_ranks(solid, self.scratch.touched.clone());
        }
        let cell_volume = g.cell_volume();
        let floor = self.config.min_void_fraction;
        let (eps, open) = (&mut self.void_fraction, &mut self.open_void_fraction);
        eps.resize(n, 0.0);
        open.resize(n, 0.0);
        let Some(ibm) = &self.immersed else {
            for ((e, o), s) in eps.iter_mut().zip(open.iter_mut()).zip(solid.iter()) {
                *e = (1.0 - s / cell_volume).max(floor);
                *o = *e;
            }
            return;
        };
        for (((e, o), &s), &alpha) in eps
            .iter_mut()
            .zip(open.iter_mut())
            .zip(solid.iter())
            .zip(ibm.cell_solid())
        {
            (*e, *o) = if alpha == 0.0 {
                let e = (1.0 - s / cell_volume).max(floor);
                (e, e)
            } else {
                let open = (1.0 - alpha) * cell_volume;
                if open <= 0.0 {
                    (1.0, 1.0)
                } else {
                    let s = s.min((1.0 - floor) * open);
                    (1.0 - s / cell_volume, 1.0 - s / open)
                }
            };
        }
    }

    /// Takes the void fraction of the particles as the starting state (no ∂ε/∂t source from
    /// the particles appearing in the first step). Call once before the first step.
    pub fn start(&mut self, particles: &ParticleView<'_>) {
        self.start_with(particles, &OneProcess);
    }

    /// [`Self::start`] with this process's particles only, the void fraction summed over the
    /// processes by `sums`.
    pub fn start_with(&mut self, particles: &ParticleView<'_>, sums: &dyn GasOverRanks) {
        self.compute_void_fraction(particles, sums);
    }

    /// Advances the gas by `dt` \[s\] with the particles at their current state, and writes the
    /// gas force on each particle (drag + pressure gradient, \[N\]) into `forces`. The stages
    /// in the order listed here (the module documentation gives the equations): the walls
    /// placed at t + Δt, the void fraction, the drag spread to the cells, 1. the momentum
    /// predictor, 2.–3. the projection, and the forces on the particles; each is timed.
    pub fn step(&mut self, particles: &ParticleView<'_>, dt: f64, forces: &mut [Vec3]) -> Result<()> {
        self.step_with(particles, dt, forces, &OneProcess)
    }

    /// [`Self::step`] with this process's particles only: their shares of the void fraction
    /// and of the drag are summed over the processes by `sums`, the grid is stepped whole (the
    /// same on every process), and `forces` receives the gas force on this process's particles.
    pub fn step_with(
        &mut self,
        particles: &ParticleView<'_>,
        dt: f64,
        forces: &mut [Vec3],
        ranks: &dyn GasOverRanks,
    ) -> Result<()> {
        require_positive("gas time step", dt)?;
        let step = self.steps + 1;
        check_faces(&self.config.grid, &self.velocity, step, "gas state", "velocity")?;
        check_cells(&self.config.grid, &self.pressure, step, "gas state", "pressure")?;
        if let Some(ibm) = &mut self.immersed {
            let t = Instant::now();
            ibm.update_with(self.time + dt, ranks);
            self.timers.immersed_boundary += t.elapsed();
        }
        let t = Instant::now();
        self.update_void_fraction(particles, ranks);
        self.timers.void_fraction += t.elapsed();
        let t = Instant::now();
        let packed = self.spread_drag(particles, ranks);
        self.timers.coupling += t.elapsed();
        let t = Instant::now();
        self.predict_momentum(dt, ranks);
        self.timers.momentum += t.elapsed();
        check_faces(
            &self.config.grid,
            &self.scratch.predicted,
            step,
            "gas momentum",
            "predicted velocity",
        )?;
        let t = Instant::now();
        self.project(dt, step, ranks)?;
        self.timers.pressure += t.elapsed();
        let t = Instant::now();
        self.particle_forces(particles, packed, forces);
        self.timers.coupling += t.elapsed();
        self.time += dt;
        self.steps += 1;
        check_faces(&self.config.grid, &self.velocity, step, "gas projection", "velocity")
    }

    /// The void fraction at the end of the step from the particles ([`Self::compute_void_fraction`]),
    /// the one at its start kept in the scratch (ε⁰ of ∂ε/∂t), and the box faces' velocities
    /// set from it.
    fn update_void_fraction(&mut self, particles: &ParticleView<'_>, sums: &dyn GasOverRanks) {
        std::mem::swap(&mut self.scratch.previous_void, &mut self.void_fraction);
        self.compute_void_fraction(particles, sums);
        for a in 0..3 {
            set_boundary_velocities(&self.config.grid, a, &self.void_fraction, &mut self.velocity[a]);
        }
    }

    /// Writes the gas's state into a checkpoint's: the clock and the last solve, the face
    /// velocities, pressure, both void fractions and the pressure solver's warm start (the
    /// step count goes with the coupling's counters, `simulation::checkpoint`).
    pub fn save(&self, s: &mut State) {
        s.put(
            "gas_clock",
            vec![self.time, self.last_solve.relative_residual, self.last_solve.seconds],
        );
        for (a, name) in ["gas_velocity_x", "gas_velocity_y", "gas_velocity_z"]
            .iter()
            .enumerate()
        {
            s.put(name, self.velocity[a].clone());
        }
        s.put("gas_pressure", self.pressure.clone());
        s.put("gas_void_fraction", self.void_fraction.clone());
        s.put("gas_open_void_fraction", self.open_void_fraction.clone());
        s.put("gas_pressure_correction", self.correction.clone());
    }

    /// The gas state of a checkpoint, checked against this gas's grid, with its step count
    /// and the last solve's iterations, to be put in place by [`Self::restore`].
    pub fn read_state(&self, state: &State, steps: u64, iterations: usize) -> Result<SavedGas> {
        let grid = &self.config.grid;
        let cells = grid.cell_count();
        let clock = state.real("gas_clock", Some(3))?;
        let face = |a: usize, name: &str| state.real(name, Some(grid.face_count(a))).map(<[f64]>::to_vec);
        let cell = |name: &str| state.real(name, Some(cells)).map(<[f64]>::to_vec);
        Ok(SavedGas {
            velocity: [
                face(0, "gas_velocity_x")?,
                face(1, "gas_velocity_y")?,
                face(2, "gas_velocity_z")?,
            ],
            pressure: cell("gas_pressure")?,
            void_fraction: cell("gas_void_fraction")?,
            open_void_fraction: cell("gas_open_void_fraction")?,
            correction: cell("gas_pressure_correction")?,
            time: clock[0],
            steps,
            last_solve: SolveReport {
                iterations,
                relative_residual: clock[1],
                seconds: clock[2],
            },
        })
    }

    /// Puts a gas state read back from a checkpoint ([`Self::read_state`]) in place, the
    /// moving walls placed at its time.
    pub fn restore(&mut self, saved: SavedGas) {
        let SavedGas {
            velocity,
            pressure,
            void_fraction,
            open_void_fraction,
            correction,
            time,
            steps,
            last_solve,
        } = saved;
        (self.velocity, self.pressure, self.correction) = (velocity, pressure, correction);
        (self.void_fraction, self.open_void_fraction) = (void_fraction, open_void_fraction);
        (self.time, self.steps, self.last_solve) = (time, steps, last_solve);
        if let Some(ibm) = &mut self.immersed {
            ibm.update(time);
        }
    }

    /// max over the cells of |∇·(ε u)| \[1/s\] for the current fields (the mixture flux at faces
    /// in moving walls): the continuity residual of the last projection where ε does not change
    /// (tests).
    pub fn max_divergence(&self) -> f64 {
        let g = &self.config.grid;
        let h = g.spacing;
        let eps = &self.void_fraction;
        let mut worst: f64 = 0.0;
        for k in 0..g.cells[2] {
            for j in 0..g.cells[1] {
                for i in 0..g.cells[0] {
                    if self.immersed.as_ref().is_some_and(|ibm| ibm.excluded[g.cell(i, j, k)]) {
                        continue;
                    }
                    let mut div = 0.0;
                    for a in 0..3 {
                        let lo = [i, j, k];
                        let mut hi = lo;
                        hi[a] += 1;
                        let (clo, chi) = (face_cells(g, a, lo), face_cells(g, a, hi));
                        let (flo, fhi) = (g.face(a, lo[0], lo[1], lo[2]), g.face(a, hi[0], hi[1], hi[2]));
                        let ibm = self.immersed.as_ref();
                        div += (face_volume_flux(eps, ibm, a, fhi, chi, self.velocity[a][fhi])
                            - face_volume_flux(eps, ibm, a, flo, clo, self.velocity[a][flo]))
                            / h;
                    }
                    worst = worst.max(div.abs());
                }
            }
        }
        worst
    }

    /// The drag of the last step as the gas receives it, Σ_f V K_f (v̄_f − u_f) over the solved
    /// faces, and as the particles receive it, Σ_p K_p (u_p − v_p) \[N\]; they cancel where no
    /// box face holds a share (periodic boxes). Over processes ([`Self::step_with`]) the second
    /// is this process's particles' share.
    pub fn drag_exchange(&self, particles: &ParticleView<'_>) -> (Vec3, Vec3) {
        let g = &self.config.grid;
        let vol = g.cell_volume();
        let mut gas = Vec3::zeros();
        for a in 0..3 {
            let dims = g.face_dims(a);
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let idx = [i, j, k];
                        let solved = (idx[a] > 0 && idx[a] < g.cells[a]) || (g.periodic(a) && idx[a] == 0);
                        if !solved {
                            continue;
                        }
                        let (lo, hi) = face_cells(g, a, idx);
                        let (lo, hi) = (lo.expect("cell"), hi.expect("cell"));
                        let ef = face_eps_of(&self.void_fraction, Some(lo), Some(hi));
                        let kf = face_drag(&self.k_cell, &self.r_cell, ef, Some(lo), Some(hi));
                        let kv = face_drag_velocity(&self.kv_cell, &self.rv_cell, a, ef, Some(lo), Some(hi));
                        gas[a] += vol * (kv - kf * self.velocity[a][g.face(a, i, j, k)]);
                    }
                }
            }
        }
        let cell_u = cell_velocities(g, &self.velocity);
        let packed_faces = (!self.surface_resistance.is_empty()).then(|| {
            let mut faces = Default::default();
            packed_faces_into(g, &self.void_fraction, &self.velocity, &mut faces);
            faces
        });
        let on_particles = self
            .stencils
            .iter()
            .zip(&self.drag_coefficient)
            .zip(particles.velocities)
            .enumerate()
            .fold(Vec3::zeros(), |acc, (p, ((s, kp), v))| {
                let surface = packed_faces.as_ref().map_or(Vec3::zeros(), |(eu, e2)| {
                    surface_drag(s, eu, e2, v, self.surface_resistance[p])
                });
                acc + (gather_vector(s, &cell_u) - v) * *kp + surface
            });
        (gas, on_particles)
    }

    /// Gas volume flux ε_f u_f h² through each face of the face plane `index` normal to axis
    /// `a` \[m³/s\] (superficial: the interstitial velocity times the face's ε), shape (n_b,
    /// n_c) for the other two axes b < c, b fastest. A face in a moving wall gives the flux the
    /// continuity equation balances there, the wall's share at its whole volume
    /// ([`ImmersedBoundary::wall_flux_excess`]).
    pub fn face_flux(&self, a: usize, index: usize) -> Result<Vec<f64>> {
        let g = &self.config.grid;
        if index > g.cells[a] {
            return Err(DemError::invalid(
                "face plane",
                format!("index {index} along axis {a}"),
                format!("0 to {}", g.cells[a]),
            ));
        }
        let (b, c) = match a {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let h2 = g.spacing * g.spacing;
        let mut out = Vec::with_capacity(g.cells[b] * g.cells[c]);
        for jc in 0..g.cells[c] {
            for jb in 0..g.cells[b] {
                let mut idx = [0; 3];
                idx[a] = index;
                idx[b] = jb;
                idx[c] = jc;
                let f = g.face(a, idx[0], idx[1], idx[2]);
                let cells = face_cells(g, a, idx);
                let flux = face_volume_flux(
                    &self.void_fraction,
                    self.immersed.as_ref(),
                    a,
                    f,
                    cells,
                    self.velocity[a][f],
                );
                out.push(flux * h2);
            }
        }
        Ok(out)
    }

    /// Cell drag coefficient K = Σ_p w β_p V_p/(1 − ε_p) / V_cell of the last step
    /// \[kg m⁻³ s⁻¹\] (with the particles in packings: + ε² Σ_p w R_p / V_cell).
    pub fn drag_coefficients(&self) -> Vec<f64> {
        if self.r_cell.is_empty() {
            return self.k_cell.clone();
        }
        let e = &self.void_fraction;
        (0..self.k_cell.len())
            .map(|c| self.k_cell[c] + e[c] * e[c] * self.r_cell[c])
            .collect()
    }

    /// Cell-centred gas velocity (mean of the two faces per axis) \[m/s\].
    pub fn cell_velocities(&self) -> Vec<Vec3> {
        cell_velocities(&self.config.grid, &self.velocity)
    }
}
