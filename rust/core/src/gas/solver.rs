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

use crate::error::{require_positive, DemError, Result};
use crate::gas::coupling::{in_packing, stencil, DragLaw, PackedSurface, Stencil};
use crate::gas::grid::{Boundary, Grid};
use crate::gas::ibm::{Forcing, ImmersedBoundary};
use crate::gas::poisson::{CholeskySolver, Level, Multigrid, SolveReport};
use crate::lanes::Vec3;
use crate::state::State;
use crate::walls::Wall;
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Gas properties and numerical settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GasConfig {
    /// The grid and its boundaries.
    pub grid: Grid,
    /// ρ_f \[kg/m³\].
    pub density: f64,
    /// μ_f \[Pa s\].
    pub viscosity: f64,
    /// g \[m/s²\].
    pub gravity: Vec3,
    /// The drag closure.
    pub drag: DragLaw,
    /// Floor ε_min of the void fraction \[-\].
    pub min_void_fraction: f64,
    /// Relative residual of the pressure solve.
    pub pressure_tolerance: f64,
    /// Iteration limit of the pressure solve.
    pub max_pressure_iterations: usize,
    /// Whether the particles' drag acts back on the gas (false: one-way coupling).
    pub two_way: bool,
    /// How the pressure equation is solved.
    pub pressure_solver: PressureSolver,
    /// Whether the scene's walls act on the gas as an immersed boundary (docs/method.md §4.2).
    pub immersed_walls: bool,
    /// Times a control volume cut by a wall is split into 2³ for its solid fraction.
    pub wall_subdivisions: u32,
    /// How the walls impose their velocity on the gas.
    pub wall_forcing: Forcing,
    /// Whether a particle in a packing takes its drag at the packing's void fraction,
    /// converted into pressure gradient with it where the drag lands ([`PackedSurface`],
    /// docs/coupling.md): a packed bed's pressure drop right to its ends on cells of a few
    /// diameters.
    pub packed_surfaces: bool,
}

/// The solver of the pressure equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureSolver {
    /// Conjugate gradients with a geometric-multigrid V-cycle preconditioner, warm-started
    /// (the default: about 10 iterations to 1e-8 at any size, cost linear in the cells).
    MultigridCg,
    /// faer's sparse Cholesky, symbolic analysis once per grid (exact, but 13× slower at
    /// 32³ cells and 160× at 64³ on the development machine; see benchmarks/RESULTS.md).
    Cholesky,
}

impl GasConfig {
    /// Air of the seed case (ρ = 1 kg/m³, μ = 1.8e-5 Pa s) on `grid`, Gidaspow drag, ε_min 0.2,
    /// pressure tolerance 1e-8, gravity −9.81 z.
    pub fn air(grid: Grid) -> Self {
        GasConfig {
            grid,
            density: 1.0,
            viscosity: 1.8e-5,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag: DragLaw::Gidaspow,
            min_void_fraction: 0.2,
            pressure_tolerance: 1e-8,
            max_pressure_iterations: 500,
            two_way: true,
            pressure_solver: PressureSolver::MultigridCg,
            immersed_walls: true,
            wall_subdivisions: 1,
            wall_forcing: Forcing::Interpolated,
            packed_surfaces: true,
        }
    }

    /// Checks the physical and numerical parameters.
    pub fn validate(&self) -> Result<()> {
        require_positive("gas.density", self.density)?;
        require_positive("gas.viscosity", self.viscosity)?;
        crate::error::require_finite3("gas.gravity", self.gravity.into())?;
        let e = self.min_void_fraction;
        if !(e > 0.0 && e < 1.0) {
            return Err(DemError::invalid(
                "gas.min_void_fraction",
                format!("got {e}"),
                "0 < ε_min < 1",
            ));
        }
        let t = self.pressure_tolerance;
        if !(t > 0.0 && t < 1.0) {
            return Err(DemError::invalid(
                "gas.pressure_tolerance",
                format!("got {t}"),
                "0 < tolerance < 1",
            ));
        }
        if self.wall_subdivisions > 4 {
            return Err(DemError::invalid(
                "gas.wall_subdivisions",
                format!("got {}", self.wall_subdivisions),
                "0 to 4 (each level costs up to 8 times the evaluations of a cut cell)",
            ));
        }
        Ok(())
    }
}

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
    fn compute_void_fraction(&mut self, particles: &ParticleView<'_>) {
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
        self.compute_void_fraction(particles);
    }

    /// Advances the gas by `dt` \[s\] with the particles at their current state, and writes the
    /// gas force on each particle (drag + pressure gradient, \[N\]) into `forces`. The stages
    /// in the order listed here (the module documentation gives the equations): the walls
    /// placed at t + Δt, the void fraction, the drag spread to the cells, 1. the momentum
    /// predictor, 2.–3. the projection, and the forces on the particles; each is timed.
    pub fn step(&mut self, particles: &ParticleView<'_>, dt: f64, forces: &mut [Vec3]) -> Result<()> {
        require_positive("gas time step", dt)?;
        let step = self.steps + 1;
        check_faces(&self.config.grid, &self.velocity, step, "gas state", "velocity")?;
        check_cells(&self.config.grid, &self.pressure, step, "gas state", "pressure")?;
        if let Some(ibm) = &mut self.immersed {
            let t = Instant::now();
            ibm.update(self.time + dt);
            self.timers.immersed_boundary += t.elapsed();
        }
        let t = Instant::now();
        self.update_void_fraction(particles);
        self.timers.void_fraction += t.elapsed();
        let t = Instant::now();
        let packed = self.spread_drag(particles);
        self.timers.coupling += t.elapsed();
        let t = Instant::now();
        self.predict_momentum(dt);
        self.timers.momentum += t.elapsed();
        check_faces(
            &self.config.grid,
            &self.scratch.predicted,
            step,
            "gas momentum",
            "predicted velocity",
        )?;
        let t = Instant::now();
        self.project(dt, step)?;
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
    fn update_void_fraction(&mut self, particles: &ParticleView<'_>) {
        std::mem::swap(&mut self.scratch.previous_void, &mut self.void_fraction);
        self.compute_void_fraction(particles);
        for a in 0..3 {
            set_boundary_velocities(&self.config.grid, a, &self.void_fraction, &mut self.velocity[a]);
        }
    }

    /// Drag coefficient of each particle, K_p = β V_p/(1 − ε_p) \[kg/s\], from the slip at the
    /// start of the step; spread to cells as K \[kg m⁻³ s⁻¹\] and K v̄. A particle in a packing
    /// (docs/coupling.md) takes β at its packing's ε_pk and the slip in it, ε |u − v|/ε_pk,
    /// and is spread as R_p = K_p q_pk (q_pk the mean ε_f^−2 of the faces inside its
    /// packing), which a face converts with its own ε_f²: its share of the face's pressure
    /// drop, K U/ε_f², is then what it would be inside the packing, K_p q_pk U, however
    /// smeared the faces it lands on. Returns whether any particle has such a share.
    fn spread_drag(&mut self, particles: &ParticleView<'_>) -> bool {
        let g = &self.config.grid;
        let n = g.cell_count();
        let rho = self.config.density;
        let mu = self.config.viscosity;
        let eps = &self.open_void_fraction;
        let cell_u = &mut self.scratch.cell_velocity;
        cell_velocities_into(g, &self.velocity, cell_u);
        let cell_u = &*cell_u;
        let drag = self.config.drag;
        let min_void = self.config.min_void_fraction;
        let surface = (self.config.packed_surfaces && particles.contacts.iter().any(|&z| in_packing(z))).then(|| {
            self.scratch.packed_surface.refresh(g, eps, &self.void_fraction);
            &self.scratch.packed_surface
        });
        let immersed = self.immersed.as_ref();
        let sample_weights = |st: &mut Stencil| {
            if let Some(ibm) = immersed {
                open_weights(st, ibm.cell_solid(), &ibm.excluded);
            }
        };
        let kp = &mut self.scratch.particle_drag;
        self.stencils
            .par_iter()
            .zip(particles.velocities.par_iter().zip(particles.radii.par_iter()))
            .enumerate()
            .map(|(p, (s, (v, r)))| {
                let e = gather_scalar(s, eps).clamp(min_void, 1.0 - 1e-12);
                let u = gather_vector(s, cell_u);
                let d = 2.0 * r;
                let vol = std::f64::consts::PI / 6.0 * d * d * d;
                let packed = particles.contacts.get(p).is_some_and(|&z| in_packing(z));
                let Some(surface) = surface.filter(|_| packed) else {
                    let beta = drag.beta(e, (u - v).norm(), d, rho, mu);
                    return (beta * vol / (1.0 - e), e, 0.0);
                };
                let (e_pk, q_pk, share) = surface.packing_void(g, s, &particles.positions[p], d, e, sample_weights);
                if share == 0.0 {
                    let beta = drag.beta(e, (u - v).norm(), d, rho, mu);
                    return (beta * vol / (1.0 - e), e, 0.0);
                }
                let e_pk = e_pk.clamp(min_void, 1.0 - 1e-12);
                let k = drag.beta(e_pk, (u - v).norm() * e / e_pk, d, rho, mu) * vol / (1.0 - e_pk);
                ((1.0 - share) * k, e_pk, share * k * q_pk)
            })
            .collect_into_vec(kp);
        self.drag_coefficient.clear();
        self.drag_coefficient.extend(kp.iter().map(|p| p.0));
        self.void_at_particle.clear();
        self.void_at_particle.extend(kp.iter().map(|p| p.1));
        let any_surface = kp.iter().any(|p| p.2 > 0.0);
        self.surface_resistance.clear();
        if any_surface {
            self.surface_resistance.extend(kp.iter().map(|p| p.2));
        }
        let (k_cell, kv_cell) = (&mut self.k_cell, &mut self.kv_cell);
        k_cell.clear();
        k_cell.resize(n, 0.0);
        kv_cell.clear();
        kv_cell.resize(n, Vec3::zeros());
        let (r_cell, rv_cell) = (&mut self.r_cell, &mut self.rv_cell);
        r_cell.clear();
        rv_cell.clear();
        if any_surface {
            r_cell.resize(n, 0.0);
            rv_cell.resize(n, Vec3::zeros());
        }
        if self.config.two_way {
            let inv_v = 1.0 / g.cell_volume();
            for (p, ((s, &kpi), v)) in self
                .stencils
                .iter()
                .zip(&self.drag_coefficient)
                .zip(particles.velocities)
                .enumerate()
            {
                let rp = self.surface_resistance.get(p).copied().unwrap_or(0.0);
                for (c, w) in s.cells.iter().zip(&s.weights) {
                    k_cell[*c as usize] += w * kpi * inv_v;
                    kv_cell[*c as usize] += v * (w * kpi * inv_v);
                    if rp > 0.0 {
                        r_cell[*c as usize] += w * rp * inv_v;
                        rv_cell[*c as usize] += v * (w * rp * inv_v);
                    }
                }
            }
        }
        any_surface
    }

    /// Stage 1, the momentum predictor: u* and a = ε¹/(ε¹ρ/Δt + K) of every face (into the
    /// scratch), with the drag implicit, then the immersed boundary's forcing and the box
    /// faces.
    fn predict_momentum(&mut self, dt: f64) {
        let g = &self.config.grid;
        let (rho, mu, h) = (self.config.density, self.config.viscosity, g.spacing);
        let (k_cell, kv_cell, r_cell, rv_cell) = (&self.k_cell, &self.kv_cell, &self.r_cell, &self.rv_cell);
        let GasScratch {
            previous_void,
            predicted,
            coefficient,
            carries,
            ..
        } = &mut self.scratch;
        for a in 0..3 {
            let dims = g.face_dims(a);
            let us = &mut predicted[a];
            us.clone_from(&self.velocity[a]);
            let aa = &mut coefficient[a];
            aa.clear();
            aa.resize(us.len(), 0.0);
            let field = Fields {
                grid: g,
                u: &self.velocity,
                eps_old: previous_void,
                eps: &self.void_fraction,
            };
            let ibm = self.immersed.as_ref();
            // Slabs of planes in parallel; within a slab each control-volume flux is evaluated
            // once and carried to the next face along x, y and z (the slab size changes no bit).
            let plane = dims[0] * dims[1];
            // Never shrunk: the axis with the most slabs keeps its buffers for the next step.
            let slabs = dims[2].div_ceil(PREDICTOR_SLAB);
            if carries.len() < slabs {
                carries.resize_with(slabs, Default::default);
            }
            us.par_chunks_mut(PREDICTOR_SLAB * plane)
                .zip(aa.par_chunks_mut(PREDICTOR_SLAB * plane))
                .zip(carries[..slabs].par_iter_mut())
                .enumerate()
                .for_each(|(slab, ((us, aa), (carry_z, carry_y)))| {
                    let k0 = slab * PREDICTOR_SLAB;
                    carry_z.clear();
                    carry_z.resize(plane, None);
                    carry_y.clear();
                    carry_y.resize(dims[0], None);
                    for k in k0..(k0 + PREDICTOR_SLAB).min(dims[2]) {
                        let base = (k - k0) * plane;
                        carry_y.fill(None);
                        for j in 0..dims[1] {
                            let mut carry_x = None;
                            for i in 0..dims[0] {
                                let idx = [i, j, k];
                                let (lo, hi) = field.face_cells(a, idx);
                                let ef1 = field.face_eps(field.eps, lo, hi);
                                let kf = face_drag(k_cell, r_cell, ef1, lo, hi);
                                let diag = ef1 * rho / dt + kf;
                                let at = i + dims[0] * j;
                                aa[base + at] = ef1 / diag;
                                let solved = field.solved(a, idx);
                                // Faces inside walls take the wall's velocity afterwards.
                                if !solved || ibm.is_some_and(|b| b.is_solid_face(a, g.face(a, i, j, k))) {
                                    if solved {
                                        us[base + at] = 0.0;
                                    }
                                    (carry_x, carry_y[i], carry_z[at]) = (None, None, None);
                                    continue;
                                }
                                let (advection, highs) =
                                    field.advection_carrying(a, idx, [carry_x, carry_y[i], carry_z[at]]);
                                (carry_x, carry_y[i], carry_z[at]) = (Some(highs[0]), Some(highs[1]), Some(highs[2]));
                                let ef0 = field.face_eps(field.eps_old, lo, hi);
                                let kv = face_drag_velocity(kv_cell, rv_cell, a, ef1, lo, hi);
                                let dpdx = (self.pressure[hi.expect("solved face")]
                                    - self.pressure[lo.expect("solved face")])
                                    / h;
                                let u0 = field.u[a][g.face(a, i, j, k)];
                                let rhs = ef0 * rho * u0 / dt - rho * advection
                                    + mu * field.diffusion(a, idx)
                                    + ef1 * rho * self.config.gravity[a]
                                    - ef1 * dpdx
                                    + kv;
                                us[base + at] = rhs / diag;
                            }
                        }
                    }
                });
            if let Some(ibm) = &mut self.immersed {
                let (dims, n_a) = (g.face_dims(a), g.cells[a]);
                let stride = [1, dims[0], dims[0] * dims[1]][a];
                let periodic = g.periodic(a);
                let along = |f: usize| (f / stride) % dims[a];
                let pressure = &self.pressure;
                ibm.force(
                    a,
                    us,
                    aa,
                    |f| (along(f) > 0 && along(f) < n_a) || (periodic && along(f) == 0),
                    |f| {
                        let mut idx = [f % dims[0], (f / dims[0]) % dims[1], f / (dims[0] * dims[1])];
                        idx[a] = along(f);
                        match face_cells(g, a, idx) {
                            (Some(lo), Some(hi)) => (pressure[hi] - pressure[lo]) / h,
                            _ => 0.0,
                        }
                    },
                );
            }
            outlet_and_periodic_faces(g, a, us, aa);
        }
    }

    /// Stages 2 and 3: the pressure equation −∇·(ε a ∇φ) = −(∇·(ε u*) + (ε¹ − ε⁰)/Δt), assembled and
    /// solved (warm-started from the last correction), then the correction u = u* − a ∇φ,
    /// p += φ, after which u* (in the scratch) is the new velocity.
    fn project(&mut self, dt: f64, step: u64) -> Result<()> {
        let g = &self.config.grid;
        let h = g.spacing;
        let n = g.cell_count();
        let eps = &self.void_fraction;
        let GasScratch {
            previous_void: eps_old,
            predicted: u_star,
            coefficient: a_coef,
            rhs,
            pressure_level,
            multigrid,
            ..
        } = &mut self.scratch;
        let dirichlet = g
            .boundaries
            .iter()
            .any(|b| matches!(b, Boundary::PressureOutlet { .. }));
        let face_coefficients = |k_faces: &mut [Vec<f64>; 3]| {
            for a in 0..3 {
                for_each_face(g, a, &mut k_faces[a], |k_f, f, idx, (lo, hi)| {
                    let c = face_eps_of(eps, lo, hi) * a_coef[a][f] / (h * h);
                    *k_f = match g.box_face(a, idx) {
                        None | Some(Boundary::Periodic) => c,
                        Some(Boundary::PressureOutlet { .. }) => 2.0 * c,
                        Some(_) => 0.0,
                    };
                });
            }
        };
        rhs.resize(n, 0.0);
        let [nx, ny, _] = g.cells;
        let ibm = self.immersed.as_ref();
        rhs.par_chunks_mut(nx * ny).enumerate().for_each(|(k, plane)| {
            for j in 0..ny {
                for i in 0..nx {
                    let c = g.cell(i, j, k);
                    let mut div = 0.0;
                    for a in 0..3 {
                        let lo = [i, j, k];
                        let mut hi = [i, j, k];
                        hi[a] += 1;
                        let (flo, fhi) = (g.face(a, lo[0], lo[1], lo[2]), g.face(a, hi[0], hi[1], hi[2]));
                        let (clo, chi) = (face_cells(g, a, lo), face_cells(g, a, hi));
                        div += (face_volume_flux(eps, ibm, a, fhi, chi, u_star[a][fhi])
                            - face_volume_flux(eps, ibm, a, flo, clo, u_star[a][flo]))
                            / h;
                    }
                    plane[i + nx * j] = -(div + (eps[c] - eps_old[c]) / dt);
                }
            }
        });
        if let Some(ibm) = &self.immersed {
            for (r, &out) in rhs.iter_mut().zip(&ibm.excluded) {
                if out {
                    *r = 0.0;
                }
            }
        }
        let periodic = [g.periodic(0), g.periodic(1), g.periodic(2)];
        let phi = &mut self.correction;
        let solved = match self.config.pressure_solver {
            PressureSolver::MultigridCg => {
                let mg = multigrid.get_or_insert_with(|| Multigrid::new(Level::zeros(g.cells, periodic), !dirichlet));
                mg.update_coefficients(face_coefficients);
                mg.solve(
                    rhs,
                    phi,
                    self.config.pressure_tolerance,
                    self.config.max_pressure_iterations,
                )
            }
            PressureSolver::Cholesky => {
                let level = pressure_level.get_or_insert_with(|| Level::zeros(g.cells, periodic));
                face_coefficients(&mut level.k);
                level.refresh_diagonal();
                if self.cholesky.is_none() {
                    self.cholesky = Some(std::sync::Arc::new(CholeskySolver::new(level)?));
                }
                let chol = self.cholesky.as_ref().expect("made above");
                chol.solve(level, !dirichlet, rhs, phi)
            }
        };
        self.last_solve = solved.map_err(|e| match e {
            DemError::Unstable { stage, detail, .. } => DemError::Unstable {
                step,
                stage,
                detail: format!("gas step {step}: {detail}"),
            },
            other => other,
        })?;
        check_cells(g, phi, step, "gas pressure", "pressure correction")?;
        // 3. Correction.
        for a in 0..3 {
            let coef = &a_coef[a];
            for_each_face(g, a, &mut u_star[a], |u, f, idx, (lo, hi)| {
                let grad = match g.box_face(a, idx) {
                    None | Some(Boundary::Periodic) => (phi[hi.expect("cell")] - phi[lo.expect("cell")]) / h,
                    Some(Boundary::PressureOutlet { .. }) => match (lo, hi) {
                        (Some(c), None) => (0.0 - phi[c]) / (0.5 * h),
                        (None, Some(c)) => (phi[c] - 0.0) / (0.5 * h),
                        _ => 0.0,
                    },
                    Some(_) => return,
                };
                *u -= coef[f] * grad;
            });
        }
        for (p, d) in self.pressure.iter_mut().zip(phi.iter()) {
            *p += d;
        }
        if let Some(ibm) = &self.immersed {
            extend_pressure_into_walls(g, &ibm.excluded, &mut self.pressure);
        }
        std::mem::swap(&mut self.velocity, u_star);
        Ok(())
    }

    /// Forces on the particles: drag with the new gas velocity, and −V ∇p. A particle in a
    /// packing (`packed`: some particle is) receives exactly what the faces took from the gas,
    /// R_p Σ_f ω_f ε_f² (u_f − v): the gather of the cells' face means of ε_f² u_f and ε_f²
    /// (`packed_faces`).
    fn particle_forces(&mut self, particles: &ParticleView<'_>, packed: bool, forces: &mut [Vec3]) {
        let g = &self.config.grid;
        let scratch = &mut self.scratch;
        cell_velocities_into(g, &self.velocity, &mut scratch.cell_velocity);
        pressure_gradient_into(
            g,
            &self.pressure,
            self.immersed.as_ref(),
            &mut scratch.pressure_gradient,
        );
        if packed {
            packed_faces_into(g, &self.void_fraction, &self.velocity, &mut scratch.packed_faces);
        }
        let (cell_u, grad_p) = (&scratch.cell_velocity, &scratch.pressure_gradient);
        let packed_faces = packed.then_some(&scratch.packed_faces);
        let resistance = &self.surface_resistance;
        forces
            .par_iter_mut()
            .enumerate()
            .zip(self.stencils.par_iter())
            .zip(
                self.drag_coefficient
                    .par_iter()
                    .zip(particles.velocities.par_iter().zip(particles.radii.par_iter())),
            )
            .for_each(|(((p, f), s), (kp, (v, r)))| {
                let u = gather_vector(s, cell_u);
                let gp = gather_vector(s, grad_p);
                let vol = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
                *f = (u - v) * *kp - gp * vol;
                if let Some((eu, e2)) = packed_faces {
                    *f += surface_drag(s, eu, e2, v, resistance[p]);
                }
            });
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
    /// box face holds a share (periodic boxes).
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

/// (i, j, k) of linear index `index` on a lattice of `dims` nodes (x fastest).
fn unflatten(index: usize, dims: [usize; 3]) -> [usize; 3] {
    [
        index % dims[0],
        (index / dims[0]) % dims[1],
        index / (dims[0] * dims[1]),
    ]
}

/// The instability error of gas step `step` at `stage` if a face value of `u` (`what`) is
/// not finite, naming the first such face: (i, j, k) of the face normal to the axis, which
/// lies on the lower side of cell (i, j, k).
fn check_faces(g: &Grid, u: &[Vec<f64>; 3], step: u64, stage: &'static str, what: &str) -> Result<()> {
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
fn check_cells(g: &Grid, values: &[f64], step: u64, stage: &'static str, what: &str) -> Result<()> {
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
fn face_volume_flux(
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
fn face_drag(k: &[f64], r: &[f64], face_void: f64, lo: Option<usize>, hi: Option<usize>) -> f64 {
    let mean = |f: &[f64]| 0.5 * (lo.map_or(0.0, |c| f[c]) + hi.map_or(0.0, |c| f[c]));
    let kf = mean(k);
    if r.is_empty() {
        return kf;
    }
    kf + face_void * face_void * mean(r)
}

/// K v̄ of a face along `a` \[kg m⁻² s⁻²\], as [`face_drag`].
#[inline]
fn face_drag_velocity(kv: &[Vec3], rv: &[Vec3], a: usize, face_void: f64, lo: Option<usize>, hi: Option<usize>) -> f64 {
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
fn surface_drag(s: &Stencil, eu: &[Vec3], e2: &[Vec3], v: &Vec3, resistance: f64) -> Vec3 {
    if resistance == 0.0 {
        return Vec3::zeros();
    }
    (gather_vector(s, eu) - v.component_mul(&gather_vector(s, e2))) * resistance
}

/// Per cell and axis, the means over the cell's two faces normal to the axis of ε_f² u_f
/// \[m/s\] and of ε_f² \[-\] (ε_f the faces' void fraction from `eps`): what a particle in a
/// packing gathers for its drag, so that it receives exactly what the faces' ε_f² R took.
fn packed_faces_into(g: &Grid, eps: &[f64], u: &[Vec<f64>; 3], out: &mut (Vec<Vec3>, Vec<Vec3>)) {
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
fn for_each_face(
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

fn face_eps_of(eps: &[f64], lo: Option<usize>, hi: Option<usize>) -> f64 {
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
fn set_boundary_velocities(g: &Grid, a: usize, eps: &[f64], u: &mut [f64]) {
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
fn outlet_and_periodic_faces(g: &Grid, a: usize, us: &mut [f64], aa: &mut [f64]) {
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

fn cell_velocities(g: &Grid, u: &[Vec<f64>; 3]) -> Vec<Vec3> {
    let mut out = Vec::new();
    cell_velocities_into(g, u, &mut out);
    out
}

/// [`cell_velocities`] into `out`, reusing its buffer.
fn cell_velocities_into(g: &Grid, u: &[Vec<f64>; 3], out: &mut Vec<Vec3>) {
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
fn pressure_gradient_into(g: &Grid, p: &[f64], solid: Option<&ImmersedBoundary>, out: &mut Vec<Vec3>) {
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
fn open_weights(s: &mut Stencil, cell_solid: &[f64], excluded: &[bool]) {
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
fn extend_pressure_into_walls(g: &Grid, excluded: &[bool], p: &mut [f64]) {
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

fn gather_scalar(s: &Stencil, field: &[f64]) -> f64 {
    s.cells
        .iter()
        .zip(&s.weights)
        .map(|(&c, &w)| w * field[c as usize])
        .sum()
}

fn gather_vector(s: &Stencil, field: &[Vec3]) -> Vec3 {
    s.cells
        .iter()
        .zip(&s.weights)
        .fold(Vec3::zeros(), |acc, (&c, &w)| acc + field[c as usize] * w)
}

/// Planes of faces per parallel work item of the momentum predictor (fluxes are carried
/// from plane to plane within one; the results do not depend on it).
const PREDICTOR_SLAB: usize = 4;

/// Read access to the fields of a predictor, with the ghost values of the boundaries.
struct Fields<'a> {
    grid: &'a Grid,
    u: &'a [Vec<f64>; 3],
    eps_old: &'a [f64],
    eps: &'a [f64],
}

impl Fields<'_> {
    fn face_cells(&self, a: usize, idx: [usize; 3]) -> (Option<usize>, Option<usize>) {
        face_cells(self.grid, a, idx)
    }

    fn face_eps(&self, eps: &[f64], lo: Option<usize>, hi: Option<usize>) -> f64 {
        face_eps_of(eps, lo, hi)
    }

    /// Whether face `idx` normal to `a` is solved by the predictor (interior faces, and the
    /// first face of a periodic axis).
    fn solved(&self, a: usize, idx: [usize; 3]) -> bool {
        let i = idx[a];
        let n = self.grid.cells[a];
        if i > 0 && i < n {
            return true;
        }
        self.grid.periodic(a) && i == 0
    }

    /// u_a at face index `idx` (may lie outside along any axis): ghosts by the boundaries.
    #[inline(always)]
    fn u_at(&self, a: usize, idx: [isize; 3]) -> f64 {
        let g = self.grid;
        let mut id = idx;
        let mut scale = 1.0;
        let mut offset = 0.0;
        for b in 0..3 {
            let n = g.cells[b] as isize;
            if b == a {
                // Normal direction: faces 0..=n.
                if id[b] < 0 || id[b] > n {
                    if g.periodic(b) {
                        id[b] = id[b].rem_euclid(n);
                    } else {
                        let (boundary, wall_face) = if id[b] < 0 {
                            (g.boundaries[2 * b], 0)
                        } else {
                            (g.boundaries[2 * b + 1], n)
                        };
                        let mirror = 2 * wall_face - id[b];
                        match boundary {
                            Boundary::PressureOutlet { .. } => id[b] = wall_face,
                            _ => {
                                // Antisymmetric about the boundary value u(wall_face).
                                let mut at_wall = id;
                                at_wall[b] = wall_face;
                                let mut m = id;
                                m[b] = mirror.clamp(0, n);
                                return offset + scale * (2.0 * self.u_at(a, at_wall) - self.u_at(a, m));
                            }
                        }
                    }
                }
            } else if id[b] < 0 || id[b] >= n {
                if g.periodic(b) {
                    id[b] = id[b].rem_euclid(n);
                } else {
                    let (boundary, below) = if id[b] < 0 {
                        (g.boundaries[2 * b], true)
                    } else {
                        (g.boundaries[2 * b + 1], false)
                    };
                    let mirror = if below { -1 - id[b] } else { 2 * n - 1 - id[b] };
                    id[b] = mirror.clamp(0, n - 1);
                    match boundary {
                        Boundary::Wall { velocity } | Boundary::VelocityInlet { velocity } => {
                            offset = 2.0 * velocity[a] - offset;
                            scale = -scale;
                        }
                        Boundary::FreeSlip => {}
                        Boundary::PressureOutlet { .. } => {}
                        Boundary::Periodic => unreachable!(),
                    }
                }
            }
        }
        offset + scale * self.u[a][g.face(a, id[0] as usize, id[1] as usize, id[2] as usize)]
    }

    /// ε of cell `idx` (clamped into the box; periodic axes wrap).
    #[inline(always)]
    fn eps_cell(&self, idx: [isize; 3]) -> f64 {
        let g = self.grid;
        let mut id = [0usize; 3];
        for b in 0..3 {
            let n = g.cells[b] as isize;
            id[b] = if g.periodic(b) {
                idx[b].rem_euclid(n)
            } else {
                idx[b].clamp(0, n - 1)
            } as usize;
        }
        self.eps[g.cell(id[0], id[1], id[2])]
    }

    /// Whether the whole stencil of face `idx` normal to `a` (two faces or cells either way)
    /// lies inside the box, so that no ghost value is needed.
    #[inline(always)]
    fn deep_inside(&self, a: usize, idx: [usize; 3]) -> bool {
        (0..3).all(|b| {
            let n = self.grid.cells[b];
            if b == a {
                idx[b] >= 2 && idx[b] + 2 <= n
            } else {
                idx[b] >= 2 && idx[b] + 3 <= n
            }
        })
    }

    /// u_c at face index `x` read directly (the index must lie inside the box).
    #[inline(always)]
    fn u_direct(&self, c: usize, x: [isize; 3]) -> f64 {
        self.u[c][self.grid.face(c, x[0] as usize, x[1] as usize, x[2] as usize)]
    }

    /// ε of cell `x` read directly (the index must lie inside the box).
    #[inline(always)]
    fn eps_direct(&self, x: [isize; 3]) -> f64 {
        self.eps[self.grid.cell(x[0] as usize, x[1] as usize, x[2] as usize)]
    }

    /// ∇·(ε u u_a) at face `idx` normal to `a`, face by face (the predictor carries the
    /// fluxes instead, [`Fields::advection_carrying`]; this is its reference in the tests).
    #[cfg(test)]
    fn advection(&self, a: usize, idx: [usize; 3]) -> f64 {
        if self.deep_inside(a, idx) {
            return self.advection_with(a, idx, |c, x| self.u_direct(c, x), |x| self.eps_direct(x));
        }
        self.advection_with(a, idx, |c, x| self.u_at(c, x), |x| self.eps_cell(x))
    }

    /// ∇·(ε ∇u_a) at face `idx` normal to `a` (times μ by the caller).
    fn diffusion(&self, a: usize, idx: [usize; 3]) -> f64 {
        if self.deep_inside(a, idx) {
            return self.diffusion_with(a, idx, |c, x| self.u_direct(c, x), |x| self.eps_direct(x));
        }
        self.diffusion_with(a, idx, |c, x| self.u_at(c, x), |x| self.eps_cell(x))
    }

    /// The advection term, reading u and ε through the given accessors (ghost-aware, or
    /// direct for faces whose whole stencil lies inside).
    ///
    /// ρ⁻¹-free advection term ∇·(ε u u_a) at face `idx` normal to `a` (flux form, van Leer):
    /// Σ_b (F_b⁺ − F_b⁻)/h over the control volume's faces ([`Fields::cv_flux_with`]).
    #[cfg(test)]
    fn advection_with(
        &self,
        a: usize,
        idx: [usize; 3],
        u_at: impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let h = self.grid.spacing;
        let mut total = 0.0;
        for b in 0..3 {
            let high = self.cv_flux_with(a, b, idx, 1, &u_at, &eps_cell);
            let low = self.cv_flux_with(a, b, idx, 0, &u_at, &eps_cell);
            total += (high - low) / h;
        }
        total
    }

    /// [`Fields::advection`] with the low control-volume fluxes already known (`lows[b]`, the
    /// high flux of the previous face along b: the same face of the same control-volume
    /// edge, so the same bits), returning also this face's high fluxes. The predictor carries
    /// them along each axis, evaluating every flux once instead of twice.
    fn advection_carrying(&self, a: usize, idx: [usize; 3], lows: [Option<f64>; 3]) -> (f64, [f64; 3]) {
        let h = self.grid.spacing;
        let deep = self.deep_inside(a, idx);
        let flux = |b: usize, side: isize| {
            if deep {
                self.cv_flux_with(a, b, idx, side, &|c, x| self.u_direct(c, x), &|x| self.eps_direct(x))
            } else {
                self.cv_flux_with(a, b, idx, side, &|c, x| self.u_at(c, x), &|x| self.eps_cell(x))
            }
        };
        let mut total = 0.0;
        let mut highs = [0.0; 3];
        for b in 0..3 {
            highs[b] = flux(b, 1);
            let low = lows[b].unwrap_or_else(|| flux(b, 0));
            total += (highs[b] - low) / h;
        }
        (total, highs)
    }

    /// The advective flux F = m û_a through one face of the control volume of face `idx`
    /// normal to `a`: the face normal to `b` on the high (`side` 1) or low (`side` 0) side,
    /// with m = ε u_b the mass flux there \[m/s\] and û_a the van Leer reconstruction of u_a
    /// \[m/s\] from upwind (van Leer, J. Comput. Phys. 14, 1974).
    fn cv_flux_with(
        &self,
        a: usize,
        b: usize,
        idx: [usize; 3],
        side: isize,
        u_at: &impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: &impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let f = idx.map(|v| v as isize);
        let e = |d: isize| {
            let mut x = f;
            x[b] += d;
            x
        };
        // Mass flux ε u_b through the control-volume face.
        let mass = if b == a {
            // CV face at the centre of the cell between faces (f, f+1) for side = 1 and
            // (f−1, f) for side = 0: that cell has the lower face's index.
            let (p, q) = if side == 1 { (e(0), e(1)) } else { (e(-1), e(0)) };
            let eps = eps_cell(p);
            eps * 0.5 * (u_at(a, p) + u_at(a, q))
        } else {
            // CV edge between cells a−1 and a, at b-face index f_b + side.
            let mut lo = f;
            lo[a] -= 1;
            lo[b] += side;
            let mut hi = f;
            hi[b] += side;
            let mut cl = lo;
            cl[b] -= 1;
            let mut ch = hi;
            ch[b] -= 1;
            let el = 0.5 * (eps_cell(lo) + eps_cell(cl));
            let eh = 0.5 * (eps_cell(hi) + eps_cell(ch));
            0.5 * (el * u_at(b, lo) + eh * u_at(b, hi))
        };
        // Reconstruct u_a at the CV face between e(side − 1) and e(side).
        let (w, p, q) = if mass >= 0.0 {
            (e(side - 2), e(side - 1), e(side))
        } else {
            (e(side + 1), e(side), e(side - 1))
        };
        let (uw, up, uq) = (u_at(a, w), u_at(a, p), u_at(a, q));
        let denom = uq - up;
        let ratio = if denom.abs() > 1e-300 { (up - uw) / denom } else { 0.0 };
        let limiter = (ratio + ratio.abs()) / (1.0 + ratio.abs());
        mass * (up + 0.5 * limiter * (uq - up))
    }

    /// ∇·(ε ∇u_a) at face `idx` normal to `a` (times μ by the caller).
    fn diffusion_with(
        &self,
        a: usize,
        idx: [usize; 3],
        u_at: impl Fn(usize, [isize; 3]) -> f64,
        eps_cell: impl Fn([isize; 3]) -> f64,
    ) -> f64 {
        let h = self.grid.spacing;
        let f = idx.map(|v| v as isize);
        let u0 = u_at(a, f);
        let mut total = 0.0;
        for b in 0..3 {
            for side in [-1isize, 1] {
                let mut nb = f;
                nb[b] += side;
                let eps = if b == a {
                    let mut cell = f;
                    if side < 0 {
                        cell[a] -= 1;
                    }
                    eps_cell(cell)
                } else {
                    let mut c1 = f;
                    c1[a] -= 1;
                    let c2 = f;
                    let mut c3 = c1;
                    let mut c4 = c2;
                    c3[b] += side;
                    c4[b] += side;
                    0.25 * (eps_cell(c1) + eps_cell(c2) + eps_cell(c3) + eps_cell(c4))
                };
                total += eps * (u_at(a, nb) - u0) / (h * h);
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Face velocities in [−0.5, 0.5) and void fractions in [0.45, 0.75) from a seeded
    /// generator, and the generator to draw more.
    fn random_fields(g: &Grid, seed: u64) -> ([Vec<f64>; 3], Vec<f64>, impl FnMut() -> f64) {
        let mut s = seed;
        let mut rnd = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let u = [0, 1, 2].map(|a| (0..g.face_count(a)).map(|_| rnd()).collect::<Vec<f64>>());
        let eps: Vec<f64> = (0..g.cell_count()).map(|_| 0.6 + 0.3 * rnd()).collect();
        (u, eps, rnd)
    }

    /// The direct accessors of deep faces give the same bits as the ghost-aware ones.
    #[test]
    fn fast_and_ghost_aware_stencils_agree_bitwise() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        b[1] = Boundary::Periodic;
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        let g = Grid::new([7, 6, 8], 1e-3, [0.0; 3], b).unwrap();
        let (u, eps, _) = random_fields(&g, 7);
        let f = Fields {
            grid: &g,
            u: &u,
            eps_old: &eps,
            eps: &eps,
        };
        let mut deep = 0;
        for a in 0..3 {
            let d = g.face_dims(a);
            for k in 0..d[2] {
                for j in 0..d[1] {
                    for i in 0..d[0] {
                        let idx = [i, j, k];
                        if !f.deep_inside(a, idx) {
                            continue;
                        }
                        deep += 1;
                        let slow_adv = f.advection_with(a, idx, |c, x| f.u_at(c, x), |x| f.eps_cell(x));
                        let slow_dif = f.diffusion_with(a, idx, |c, x| f.u_at(c, x), |x| f.eps_cell(x));
                        assert_eq!(f.advection(a, idx).to_bits(), slow_adv.to_bits());
                        assert_eq!(f.diffusion(a, idx).to_bits(), slow_dif.to_bits());
                    }
                }
            }
        }
        assert!(deep > 20);
    }

    /// Carrying each control-volume flux to the next face along x, y and z, as the predictor
    /// does (with faces skipped as walls would), gives every face the bits of the
    /// face-by-face advection term, near every kind of boundary.
    #[test]
    fn carried_fluxes_give_the_bits_of_face_by_face_advection() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        b[1] = Boundary::Periodic;
        b[2] = Boundary::FreeSlip;
        b[4] = Boundary::VelocityInlet {
            velocity: Vec3::new(0.0, 0.0, 0.3),
        };
        b[5] = Boundary::PressureOutlet { pressure: 0.0 };
        let g = Grid::new([7, 6, 9], 1e-3, [0.0; 3], b).unwrap();
        let (u, eps, mut rnd) = random_fields(&g, 11);
        let f = Fields {
            grid: &g,
            u: &u,
            eps_old: &eps,
            eps: &eps,
        };
        let mut checked = 0;
        for a in 0..3 {
            let d = g.face_dims(a);
            for k0 in (0..d[2]).step_by(PREDICTOR_SLAB) {
                let mut carry_z = vec![None; d[0] * d[1]];
                for k in k0..(k0 + PREDICTOR_SLAB).min(d[2]) {
                    let mut carry_y = vec![None; d[0]];
                    for j in 0..d[1] {
                        let mut carry_x = None;
                        for i in 0..d[0] {
                            let (idx, at) = ([i, j, k], i + d[0] * j);
                            if !f.solved(a, idx) || rnd() > 0.4 {
                                (carry_x, carry_y[i], carry_z[at]) = (None, None, None);
                                continue;
                            }
                            let (total, highs) = f.advection_carrying(a, idx, [carry_x, carry_y[i], carry_z[at]]);
                            (carry_x, carry_y[i], carry_z[at]) = (Some(highs[0]), Some(highs[1]), Some(highs[2]));
                            assert_eq!(total.to_bits(), f.advection(a, idx).to_bits(), "face {a} {idx:?}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 300, "{checked}");
    }
}
