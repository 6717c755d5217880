//! The simulation: state, configuration and the one function that lists the stages of a
//! time step ([`Simulation::step`]).

use crate::contact::effective_mass;
use crate::diagnostics::{ordered_sum, ordered_sum3, Diagnostics};
use crate::domain::{Domain, LostParticle};
use crate::error::{require_finite3, require_positive, DemError, Result};
use crate::forces::{
    gather_and_kick, pair_damping, pair_forces, wall_forces, GatherInputs, NextDrift, PairBuffers, WallInputs,
    WallResult,
};
use crate::gas::{GasConfig, GasSolver, Grid, ParticleView};
use crate::integrate::{kick_and_drift, DriftBounds, KickDrift};
use crate::material::{ContactParameters, Material, PairTable};
use crate::motion::Pose;
use crate::neighbor::{NeighborList, Periodicity};
use crate::particles::{ParticleInput, Particles};
use crate::walls::{PlacedWall, Wall, WallLoad};
use crate::Vec3;
use std::time::{Duration, Instant};

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStep {
    /// A given Δt \[s\] (refused above the stability limit).
    Fixed(f64),
    /// Δt = fraction × the shortest contact time t_c of any contact the scene can have.
    FractionOfContactTime(f64),
}

/// Everything but the particles that defines a simulation (SI units).
#[derive(Debug, Clone)]
pub struct SimulationConfig {
    /// Materials of particles and walls; particles and walls refer to them by index.
    pub materials: Vec<Material>,
    /// Explicit contact laws for pairs of materials `(a, b, parameters)`; other pairs mix.
    pub pair_laws: Vec<(usize, usize, ContactParameters)>,
    /// Walls.
    pub walls: Vec<Wall>,
    /// Gravity g \[m/s²\].
    pub gravity: [f64; 3],
    /// Time step choice.
    pub time_step: TimeStep,
    /// Verlet skin \[m\]; `None`: 0.1 × the largest particle diameter.
    pub skin: Option<f64>,
    /// Largest overlap allowed at start, as a fraction of the smaller radius of a contact.
    pub max_initial_overlap: f64,
    /// Worker threads (`None`: rayon's default, one per core).
    pub threads: Option<usize>,
    /// The gas, if the scene has one (docs/method.md §6: no gas, no grid work).
    pub gas: Option<GasConfig>,
    /// Largest gas step \[s\]; the gas steps every whole number of DEM steps, as many as the
    /// gas's CFL and viscous limits allow up to this.
    pub max_gas_step: f64,
    /// The box that bounds the particle centres; a particle leaving it is removed and
    /// recorded (see [`crate::domain`]). `None`: the gas box with a gas, unbounded without.
    pub domain: Option<Domain>,
    /// Axes (x, y, z) along which the domain is periodic: particles leaving it at one face
    /// re-enter at the other and interact across it (see [`crate::neighbor::Periodicity`]).
    /// Needs a domain (or a gas box, periodic along the same axes) at least three neighbour
    /// cells (2 r_max + skin) long.
    pub periodic: [bool; 3],
}

impl Default for SimulationConfig {
    fn default() -> Self {
        SimulationConfig {
            materials: vec![Material::seed()],
            pair_laws: Vec::new(),
            walls: Vec::new(),
            gravity: [0.0, 0.0, -9.81],
            time_step: TimeStep::FractionOfContactTime(0.05),
            skin: None,
            max_initial_overlap: 0.05,
            threads: None,
            gas: None,
            max_gas_step: 1e-4,
            domain: None,
            periodic: [false; 3],
        }
    }
}

/// The stages of a time step, for the per-stage timers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// First half kick and drift (when the previous step has not taken it with its gather).
    KickDrift = 0,
    /// Neighbour-list rebuild with spatial re-sort (only when the skin is used up).
    Neighbors = 1,
    /// Particle–particle contact forces.
    PairForces = 2,
    /// Particle–wall contact forces (only particles near a wall; skipped without walls).
    WallContacts = 3,
    /// Gather of pair and wall forces with gravity, and the second half kick; within
    /// [`Simulation::step_n`] also the next step's first half kick and drift, in the same
    /// sweep, except before a gas step.
    GatherKick = 4,
    /// A gas step (every `gas_interval` DEM steps; scenes with gas only).
    Gas = 5,
}

impl Stage {
    /// All stages in step order.
    pub const ALL: [Stage; 6] = [
        Stage::KickDrift,
        Stage::Neighbors,
        Stage::PairForces,
        Stage::WallContacts,
        Stage::GatherKick,
        Stage::Gas,
    ];

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::KickDrift => "kick_drift",
            Stage::Neighbors => "neighbor_rebuild",
            Stage::PairForces => "pair_forces",
            Stage::WallContacts => "wall_contacts",
            Stage::GatherKick => "gather_kick",
            Stage::Gas => "gas",
        }
    }
}

/// Wall-clock time spent per stage.
#[derive(Debug, Clone, Default)]
pub struct StageTimers {
    /// Accumulated time per [`Stage`] (indexed by `stage as usize`).
    pub elapsed: [Duration; 6],
}

/// Scratch arrays of the step (never saved; reused, so the step loop does not allocate
/// except when a rebuild changes the number of pairs).
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    pub(crate) pairs: PairBuffers,
    /// Gas force (drag and −V∇p) on each particle, held between gas steps \[N\].
    pub(crate) gas_force: Vec<Vec3>,
    /// This step's result of each particle–wall entry.
    pub(crate) wall_results: Vec<WallResult>,
    /// Per-chunk wall loads of the wall stage, `chunks × walls` (summed in chunk order).
    pub(crate) wall_loads: Vec<WallLoad>,
}

/// The walls' placement: poses at the force evaluation, and at the last neighbour build.
#[derive(Debug, Clone, Default)]
pub(crate) struct WallPlacement {
    /// Pose of each wall at the current time.
    pub(crate) now: Vec<Pose>,
    /// Pose of each wall at the last neighbour build.
    pub(crate) at_build: Vec<Pose>,
    /// For each wall, the largest distance from its reference point at the build to a point
    /// any particle can reach before the next build \[m\] (bounds the arc of a rotation).
    pub(crate) extent_at_build: Vec<f64>,
    /// Whether any wall ever moves.
    pub(crate) any_moving: bool,
}

/// The gas of a scene and when it steps.
#[derive(Debug)]
pub(crate) struct GasCoupling {
    pub(crate) solver: GasSolver,
    /// DEM steps per gas step now.
    pub(crate) interval: u64,
    /// DEM steps since the last gas step.
    pub(crate) since: u64,
    /// Largest gas step \[s\].
    pub(crate) max_step: f64,
}

/// A DEM simulation.
pub struct Simulation {
    pub(crate) particles: Particles,
    pub(crate) neighbors: NeighborList,
    pub(crate) walls: Vec<Wall>,
    pub(crate) placement: WallPlacement,
    /// Load of the particles on each wall at the last force evaluation.
    pub(crate) wall_loads: Vec<WallLoad>,
    pub(crate) laws: PairTable,
    pub(crate) gravity: Vec3,
    pub(crate) time_step: f64,
    pub(crate) contact_time: f64,
    pub(crate) critical_time_step: f64,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) max_initial_overlap: f64,
    /// Bound on |v*| of this step's force evaluation \[m/s\] (scratch).
    pub(crate) max_speed: f64,
    /// Speed at which a particle crosses half the smallest radius in one step \[m/s\]: beyond
    /// it contacts are no longer resolved, and the run has run away.
    pub(crate) runaway_speed: f64,
    pub(crate) workspace: Workspace,
    /// The gas and its coupling state.
    pub(crate) gas: Option<GasCoupling>,
    pub(crate) timers: StageTimers,
    /// The box bounding the particle centres, if any.
    pub(crate) domain: Option<Domain>,
    /// The particles removed because they left the domain, in removal order.
    pub(crate) lost: Vec<LostParticle>,
    pub(crate) pool: std::sync::Arc<rayon::ThreadPool>,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Simulation {{ particles: {}, walls: {}, dt: {:.3e} s, t: {:.6} s, steps: {} }}",
            self.particles.len(),
            self.walls.len(),
            self.time_step,
            self.time,
            self.steps
        )
    }
}

impl Simulation {
    /// Validates the input, chooses the time step, builds the neighbour lists and evaluates
    /// the initial forces.
    pub fn new(input: &ParticleInput, config: SimulationConfig) -> Result<Self> {
        if config.materials.is_empty() {
            return Err(DemError::invalid("materials", "empty list", "at least one material"));
        }
        if config.materials.len() > u16::MAX as usize {
            return Err(DemError::invalid("materials", "too many", "< 65536 materials"));
        }
        for (k, m) in config.materials.iter().enumerate() {
            m.validate(&format!("materials[{k}]."))?;
        }
        require_finite3("gravity", config.gravity)?;
        for (k, w) in config.walls.iter().enumerate() {
            if w.material as usize >= config.materials.len() {
                return Err(DemError::invalid(
                    format!("walls[{k}].material"),
                    format!("got {}", w.material),
                    format!("0..{}", config.materials.len()),
                ));
            }
            w.validate(&format!("walls[{k}]"))?;
        }
        if config.walls.len() > u16::MAX as usize {
            return Err(DemError::invalid("walls", "too many", "< 65536 walls"));
        }
        let m = config.max_initial_overlap;
        if !(m.is_finite() && (0.0..=1.0).contains(&m)) {
            return Err(DemError::invalid(
                "max_initial_overlap",
                format!("got {m}"),
                "0 <= fraction <= 1",
            ));
        }
        let gas_cells = config.gas.as_ref().map_or(0, |g| g.grid.cells.iter().product());
        crate::memory::require_fits(input.positions.len(), gas_cells)?;
        let particles = Particles::from_input(input, &config.materials)?;
        let smallest_radius = particles.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        for (k, w) in config.walls.iter().enumerate() {
            if let Some(h) = w.shape.coarsest_sample_spacing() {
                if h > 2.0 * smallest_radius {
                    return Err(DemError::invalid(
                        format!("walls[{k}].spacing"),
                        format!(
                            "sampled SDF spacing {h:.3e} m is coarser than the smallest particle diameter {:.3e} m",
                            2.0 * smallest_radius
                        ),
                        "spacing <= the smallest particle diameter",
                    ));
                }
            }
        }
        let contact: Vec<ContactParameters> = config.materials.iter().map(|m| m.contact).collect();
        let mut laws = PairTable::mixed(&contact);
        for (a, b, p) in &config.pair_laws {
            laws.set(*a, *b, p)?;
        }
        let skin = match config.skin {
            Some(s) => {
                require_positive("skin", s)?;
                s
            }
            None => 0.2 * particles.max_radius(),
        };
        let pool = {
            let mut b = rayon::ThreadPoolBuilder::new();
            if let Some(t) = config.threads {
                let most = crate::memory::max_threads();
                if t == 0 || t > most {
                    return Err(DemError::invalid(
                        "threads",
                        format!("got {t}"),
                        format!("1 to {most} (4 per core, at least 64)"),
                    ));
                }
                b = b.num_threads(t);
            }
            std::sync::Arc::new(
                b.build()
                    .map_err(|e| DemError::invalid("threads", e.to_string(), "a thread count the system allows"))?,
            )
        };

        let (contact_time, critical, detail) = shortest_contact(&particles, &config.walls, &laws);
        let time_step = match config.time_step {
            TimeStep::Fixed(dt) => {
                require_positive("time_step", dt)?;
                dt
            }
            TimeStep::FractionOfContactTime(_) if !contact_time.is_finite() => {
                return Err(DemError::invalid(
                    "time_step",
                    "the scene has no contact to take t_c from (a single particle of its material and no walls)",
                    "a fixed time_step for such a scene",
                ));
            }
            TimeStep::FractionOfContactTime(f) => {
                if !(f.is_finite() && f > 0.0 && f <= 0.2) {
                    return Err(DemError::invalid(
                        "time_step_fraction",
                        format!("got {f}"),
                        "0 < fraction <= 0.2 of t_c",
                    ));
                }
                f * contact_time
            }
        };
        if time_step > critical {
            return Err(DemError::TimeStepTooLarge {
                dt: time_step,
                critical,
                contact_time,
                recommended: contact_time / 20.0,
                detail,
            });
        }

        let gas = match config.gas {
            None => None,
            Some(g) => {
                require_positive("max_gas_step", config.max_gas_step)?;
                let r_max = particles.max_radius();
                if g.grid.spacing < r_max {
                    return Err(DemError::invalid(
                        "gas.cell_size",
                        format!(
                            "{:.3e} m is smaller than the largest particle radius {r_max:.3e} m",
                            g.grid.spacing
                        ),
                        "cell size >= the particle radius (the cloud-in-cell void fraction needs cells at least a radius wide; 2 diameters or more recommended)",
                    ));
                }
                let immersed = g.immersed_walls;
                let mut solver = GasSolver::new(g)?;
                if immersed {
                    solver.set_walls(config.walls.clone());
                }
                Some(GasCoupling {
                    solver,
                    interval: 1,
                    since: 0,
                    max_step: config.max_gas_step,
                })
            }
        };
        let mut domain = config.domain.or_else(|| {
            gas.as_ref().map(|g| Domain {
                lower: g.solver.config.grid.origin,
                upper: g.solver.config.grid.upper(),
                periodic: [false; 3],
            })
        });
        let periodicity = periodicity(
            &config.periodic,
            domain.as_ref(),
            gas.as_ref().map(|g| &g.solver.config.grid),
            2.0 * particles.max_radius() + skin,
        )?;
        if let Some(d) = &mut domain {
            Domain::new(d.lower.into(), d.upper.into())?;
            d.periodic = config.periodic;
            if let Some(slot) = (0..particles.len()).find(|&s| !d.contains(&particles.position[s])) {
                return Err(DemError::invalid(
                    "positions",
                    format!(
                        "particle {} at {:?} lies outside the domain {:?}..{:?}{}",
                        particles.id[slot],
                        particles.position[slot].as_slice(),
                        d.lower.as_slice(),
                        d.upper.as_slice(),
                        if config.domain.is_none() { " (the gas box)" } else { "" }
                    ),
                    "every particle centre inside the domain",
                ));
            }
        }
        let placement = WallPlacement {
            now: config.walls.iter().map(|w| w.motion.pose(0.0)).collect(),
            any_moving: config.walls.iter().any(|w| !w.motion.is_static()),
            ..Default::default()
        };
        let runaway_speed = 0.5 * particles.radius.iter().cloned().fold(f64::INFINITY, f64::min) / time_step;
        let mut neighbors = NeighborList::new(skin);
        neighbors.set_periodicity(periodicity);
        let mut sim = Simulation {
            particles,
            neighbors,
            wall_loads: vec![WallLoad::default(); config.walls.len()],
            walls: config.walls,
            placement,
            laws,
            gravity: Vec3::from(config.gravity),
            time_step,
            contact_time,
            critical_time_step: critical,
            time: 0.0,
            steps: 0,
            max_initial_overlap: config.max_initial_overlap,
            runaway_speed,
            max_speed: 0.0,
            gas,
            workspace: Workspace {
                pairs: PairBuffers::default(),
                wall_results: Vec::new(),
                wall_loads: Vec::new(),
                gas_force: Vec::new(),
            },
            timers: StageTimers::default(),
            domain,
            lost: Vec::new(),
            pool,
        };
        let pool = sim.pool.clone();
        pool.install(|| sim.initialise())?;
        Ok(sim)
    }

    fn initialise(&mut self) -> Result<()> {
        self.rebuild_neighbors();
        let d = self.diagnostics_inner();
        if d.max_relative_overlap > self.max_initial_overlap {
            let (ids, what) = self.worst_overlap();
            return Err(DemError::invalid(
                "positions",
                format!(
                    "{what} overlap by {:.3} of the smaller radius at start (ids {ids})",
                    d.max_relative_overlap
                ),
                format!("overlaps <= max_initial_overlap = {}", self.max_initial_overlap),
            ));
        }
        self.workspace.pairs.inputs.fill(&self.particles);
        if let Some(gas) = &mut self.gas {
            gas.solver.start(&ParticleView {
                positions: &self.particles.position,
                velocities: &self.particles.velocity,
                radii: &self.particles.radius,
                contacts: &[],
            });
            self.step_gas()?;
        }
        // The first evaluation sees the dashpot window of contacts about to begin, over the
        // first half step (the only one its forces kick).
        self.max_speed = self.particles.velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
        self.compute_pair_forces(true);
        self.compute_wall_forces(true);
        self.gather_forces(false, false).map(|_| ())
    }

    /// One gas step over the next `interval` DEM steps, with the particles as they are now
    /// (explicit on the particle side), and the choice of the interval after it.
    fn step_gas(&mut self) -> Result<()> {
        let dt = self.time_step;
        let Some(gas) = &mut self.gas else { return Ok(()) };
        let stable = gas.solver.stable_time_step().min(gas.max_step);
        gas.interval = ((stable / dt).floor() as u64).max(1);
        let contacts = self
            .neighbors
            .contact_counts(&self.particles.position, &self.particles.radius);
        let view = ParticleView {
            positions: &self.particles.position,
            velocities: &self.particles.velocity,
            radii: &self.particles.radius,
            contacts: &contacts,
        };
        let forces = &mut self.workspace.gas_force;
        forces.resize(view.positions.len(), Vec3::zeros());
        let steps = self.steps;
        gas.solver
            .step(&view, gas.interval as f64 * dt, forces)
            .map_err(|e| match e {
                DemError::Unstable { stage, detail, .. } => DemError::Unstable {
                    step: steps + 1,
                    stage,
                    detail,
                },
                other => other,
            })?;
        gas.since = 0;
        Ok(())
    }

    /// Advances one time step Δt. The stages, in order:
    ///
    /// 1. half kick and drift (velocity Verlet), predicting v*(t+Δt); moving walls placed at
    ///    t+Δt;
    /// 2. neighbour rebuild with spatial re-sort, when the skin is used up (by the particles,
    ///    or by a particle and a wall moving towards each other), or without the particles
    ///    that have left the domain (removed and recorded, see [`crate::domain`]);
    /// 3. particle–particle contact forces;
    /// 4. particle–wall contact forces and the loads on the walls (walls only);
    /// 5. gather with gravity, then the second half kick;
    /// 6. a gas step, when one is due (scenes with gas only).
    ///
    /// Within [`Self::step_n`], stage 5 of a step and stage 1 of the next are one sweep over
    /// the particles (the same bits, see [`gather_and_kick`]), except where a gas step comes
    /// between them.
    pub fn step(&mut self) -> Result<()> {
        self.advance(None, false).map(|_| ())
    }

    /// Advances `n` steps on this simulation's thread pool.
    pub fn step_n(&mut self, n: u64) -> Result<()> {
        self.step_n_checked(n, Duration::MAX, || true).map(|_| ())
    }

    /// Advances up to `n` steps as [`Self::step_n`], in batches of about `check_interval` of
    /// wall time; before each batch after the first, on the calling thread, `go_on` says
    /// whether to continue (a caller's Ctrl-C test). The steps stay fused across batches; when
    /// `go_on` answers false, the batch under way ends on a whole step (the state as after
    /// `step_n`) and the run stops. Returns the number of steps taken.
    pub fn step_n_checked(&mut self, n: u64, check_interval: Duration, mut go_on: impl FnMut() -> bool) -> Result<u64> {
        let pool = self.pool.clone();
        let (mut done, mut batch, mut drifted) = (0, 1, None);
        while done < n {
            let this = batch.min(n - done);
            // Asked before the batch: whether its last step may take the next one's drift.
            let more = done + this < n && go_on();
            let start = Instant::now();
            drifted = pool.install(|| {
                let mut d = drifted;
                for k in 0..this {
                    d = self.advance(d, k + 1 < this || more)?;
                }
                Ok::<_, DemError>(d)
            })?;
            done += this;
            if !more {
                break;
            }
            let per_step = start.elapsed().as_secs_f64() / this as f64;
            batch = ((check_interval.as_secs_f64() / per_step.max(1e-9)) as u64).clamp(1, 1 << 20);
        }
        Ok(done)
    }

    /// One step (see [`Self::step`]). `drifted`: the bounds of this step's first half kick
    /// and drift when the previous step has taken them already. `more`: another step follows
    /// at once, so that this step may take that one's first half kick and drift with its
    /// gather (unless a gas step comes between); their bounds are then returned.
    fn advance(&mut self, drifted: Option<DriftBounds>, more: bool) -> Result<Option<DriftBounds>> {
        let bounds = match drifted {
            Some(bounds) => bounds,
            None => self.timed(Stage::KickDrift, Self::kick_and_drift),
        };
        if let Some(slot) = bounds.first_non_finite {
            return Err(self.unstable(slot, "kick and drift"));
        }
        self.max_speed = bounds.max_speed_squared.sqrt();
        if self.max_speed > self.runaway_speed {
            return Err(self.runaway());
        }
        let wall_travel = self.place_walls((self.steps + 1) as f64 * self.time_step);
        let particle_travel = bounds.max_displacement_squared.sqrt();
        if self
            .domain
            .is_some_and(|d| !d.contains_box(&bounds.lower, &bounds.upper))
        {
            self.timed(Stage::Neighbors, Self::remove_particles_outside_domain)?;
        } else if self.neighbors.needs_rebuild(bounds.max_displacement_squared)
            || particle_travel + wall_travel > self.neighbors.skin()
        {
            self.timed(Stage::Neighbors, Self::rebuild_neighbors);
        }
        self.timed(Stage::PairForces, |s| s.compute_pair_forces(false));
        if !self.walls.is_empty() {
            self.timed(Stage::WallContacts, |s| s.compute_wall_forces(false));
        }
        let gas_due = self.gas.as_ref().is_some_and(|g| g.since + 1 >= g.interval);
        let next = self.timed(Stage::GatherKick, |s| s.gather_forces(true, more && !gas_due))?;
        self.steps += 1;
        self.time = self.steps as f64 * self.time_step;
        if let Some(gas) = &mut self.gas {
            gas.since += 1;
            if gas.since >= gas.interval {
                self.timed(Stage::Gas, Self::step_gas)?;
            }
        }
        Ok(next)
    }

    /// Number of steps from the current time to reach `end_time` \[s\] (rounded to the
    /// nearest step, so that runs to a time land on the same step grid).
    pub fn steps_until(&self, end_time: f64) -> u64 {
        let target = (end_time / self.time_step).round();
        if target <= self.steps as f64 {
            0
        } else {
            target as u64 - self.steps
        }
    }

    fn timed<T>(&mut self, stage: Stage, f: impl FnOnce(&mut Self) -> T) -> T {
        let start = Instant::now();
        let out = f(self);
        self.timers.elapsed[stage as usize] += start.elapsed();
        out
    }

    fn kick_and_drift(&mut self) -> DriftBounds {
        let p = &mut self.particles;
        kick_and_drift(
            KickDrift {
                position: &mut p.position,
                velocity: &mut p.velocity,
                angular_velocity: &mut p.angular_velocity,
                force: &p.force,
                torque: &p.torque,
                inverse_mass: &p.inverse_mass,
                inverse_inertia: &p.inverse_inertia,
                position_at_build: &self.neighbors.position_at_build,
                radius: &p.radius,
                contact_rows: &mut self.workspace.pairs.inputs,
            },
            self.time_step,
        )
    }

    /// Places the moving walls at time `t` \[s\]; returns the largest distance a wall surface
    /// has moved since the last neighbour build \[m\] (0 when no wall moves).
    fn place_walls(&mut self, t: f64) -> f64 {
        if !self.placement.any_moving {
            return 0.0;
        }
        let pl = &mut self.placement;
        let mut travel: f64 = 0.0;
        for (k, w) in self.walls.iter().enumerate() {
            if w.motion.is_static() {
                continue;
            }
            let pose = w.motion.pose(t);
            if let Some(b) = pl.at_build.get(k) {
                let turned = (pose.rotation * b.rotation.inverse()).angle();
                travel = travel.max((pose.translation - b.translation).norm() + turned * pl.extent_at_build[k]);
            }
            pl.now[k] = pose;
        }
        travel
    }

    /// The walls at their current poses.
    pub(crate) fn placed_walls(&self) -> Vec<PlacedWall<'_>> {
        place(&self.walls, &self.placement.now)
    }

    /// Removes the particles whose centre has left the domain (recording each, see
    /// [`crate::domain`]) and rebuilds the lists without them.
    fn remove_particles_outside_domain(&mut self) -> Result<()> {
        let Some(domain) = self.domain else { return Ok(()) };
        let p = &self.particles;
        let (kept, gone): (Vec<u32>, Vec<u32>) =
            (0..p.len() as u32).partition(|&s| domain.contains(&p.position[s as usize]));
        if kept.is_empty() {
            return Err(DemError::Unstable {
                step: self.steps + 1,
                stage: "kick and drift",
                detail: format!(
                    "every particle has left the domain {:?}..{:?}",
                    domain.lower.as_slice(),
                    domain.upper.as_slice()
                ),
            });
        }
        let time = (self.steps + 1) as f64 * self.time_step;
        for s in gone.into_iter().map(|s| s as usize) {
            self.lost.push(LostParticle {
                id: p.id[s],
                step: self.steps + 1,
                time,
                position: p.position[s],
                velocity: self.workspace.pairs.inputs.velocity_of(s),
                mass: p.mass[s],
            });
        }
        self.rebuild_neighbors_keeping(Some(&kept));
        Ok(())
    }

    fn rebuild_neighbors(&mut self) {
        self.rebuild_neighbors_keeping(None);
    }

    /// Re-sorts the particles into cell order and rebuilds the lists; with `kept` (slots in
    /// ascending order), only those particles remain.
    fn rebuild_neighbors_keeping(&mut self, kept: Option<&[u32]>) {
        let periodic = self.neighbors.periodicity;
        if periodic.any() {
            let rows = &mut self.workspace.pairs.inputs;
            let p = &mut self.particles;
            for (i, x) in p.position.iter_mut().enumerate() {
                if periodic.wrap(x) {
                    rows.set_position(i, *x, p.radius[i]);
                }
            }
        }
        let r_max = self.particles.max_radius();
        let order = match kept {
            None => self.neighbors.spatial_order(&self.particles.position, r_max),
            Some(kept) => {
                let x: Vec<Vec3> = kept.iter().map(|&s| self.particles.position[s as usize]).collect();
                let sub = self.neighbors.spatial_order(&x, r_max);
                sub.iter().map(|&k| kept[k as usize]).collect()
            }
        };
        self.particles.permute(&order);
        self.workspace.pairs.inputs.permute(&order);
        if !self.workspace.gas_force.is_empty() {
            permute(&mut self.workspace.gas_force, &order);
        }
        let placed = place(&self.walls, &self.placement.now);
        self.neighbors.build(&self.particles, &placed, &order);
        if self.placement.any_moving {
            let (lo, hi) = self.particles.bounding_box();
            let reach = self.particles.max_radius() + self.neighbors.skin();
            let pl = &mut self.placement;
            pl.at_build = pl.now.clone();
            pl.extent_at_build = pl
                .now
                .iter()
                .map(|pose| {
                    let far = (0..3).map(|a| {
                        (lo[a] - reach - pose.translation[a])
                            .abs()
                            .max((hi[a] + reach - pose.translation[a]).abs())
                    });
                    far.map(|c| c * c).sum::<f64>().sqrt()
                })
                .collect();
        }
        pair_damping(&self.particles, &self.neighbors, &self.laws, &mut self.workspace.pairs);
    }

    /// The pair stage; `at_start`: the evaluation at t = 0 (see [`pair_forces`]).
    pub(crate) fn compute_pair_forces(&mut self, at_start: bool) {
        pair_forces(
            &self.particles,
            &mut self.neighbors,
            &self.laws,
            self.time_step,
            self.max_speed,
            at_start,
            &mut self.workspace.pairs,
        );
    }

    /// The wall stage; `at_start` as for [`Simulation::compute_pair_forces`].
    fn compute_wall_forces(&mut self, at_start: bool) {
        let placed = place(&self.walls, &self.placement.now);
        wall_forces(
            &self.particles,
            &mut self.neighbors,
            WallInputs {
                predicted: &self.workspace.pairs.inputs,
                walls: &placed,
                laws: &self.laws,
                time_step: self.time_step,
                max_speed: self.max_speed,
                at_start,
            },
            &mut self.workspace.wall_results,
            &mut self.workspace.wall_loads,
            &mut self.wall_loads,
        );
    }

    /// The gather and second half kick (when `kick`); with `then_drift`, also the next
    /// step's first half kick and drift, whose bounds are returned.
    fn gather_forces(&mut self, kick: bool, then_drift: bool) -> Result<Option<DriftBounds>> {
        let pairs = &mut self.workspace.pairs;
        let (bad, next) = gather_and_kick(
            &mut self.particles,
            &self.neighbors,
            GatherInputs {
                results: &pairs.results,
                sums: &pairs.sums,
                wall_results: &self.workspace.wall_results,
                external: (!self.workspace.gas_force.is_empty()).then_some(&self.workspace.gas_force[..]),
                gravity: self.gravity,
                time_step: self.time_step,
                kick,
            },
            NextDrift {
                take: then_drift,
                position_at_build: &self.neighbors.position_at_build,
                contact_rows: &mut pairs.inputs,
            },
        );
        match bad {
            None => Ok(next),
            Some(slot) => Err(self.unstable(slot, "contact forces and kick")),
        }
    }

    /// The error of a run whose fastest particle crosses more than half the smallest radius
    /// in a step (energy running away: contacts are no longer resolved).
    fn runaway(&self) -> DemError {
        let rows = &self.workspace.pairs.inputs;
        let speed2 = |i: usize| rows.velocity_of(i).norm_squared();
        let slot = (0..rows.velocity.len())
            .max_by(|&a, &b| speed2(a).total_cmp(&speed2(b)))
            .unwrap_or(0);
        let v = |i: usize| rows.velocity_of(i);
        let p = &self.particles;
        DemError::Unstable {
            step: self.steps + 1,
            stage: "kick and drift",
            detail: format!(
                "particle id {}: runaway speed {:.3e} m/s crosses {:.2} of the smallest radius per step (limit 0.5; kinetic energy running away, or a time step far too large for the speeds); position {:?}",
                p.id[slot],
                v(slot).norm(),
                v(slot).norm() / (2.0 * self.runaway_speed),
                p.position[slot].as_slice(),
            ),
        }
    }

    fn unstable(&self, slot: usize, stage: &'static str) -> DemError {
        let p = &self.particles;
        DemError::Unstable {
            step: self.steps + 1,
            stage,
            detail: format!(
                "particle id {}: non-finite value; position {:?}, velocity {:?}, angular velocity {:?}, force {:?}",
                p.id[slot],
                p.position[slot].as_slice(),
                p.velocity[slot].as_slice(),
                p.angular_velocity[slot].as_slice(),
                p.force[slot].as_slice(),
            ),
        }
    }

    /// Energies, momentum and contact statistics of the current state.
    pub fn diagnostics(&self) -> Diagnostics {
        self.pool.install(|| self.diagnostics_inner())
    }

    fn diagnostics_inner(&self) -> Diagnostics {
        let p = &self.particles;
        let nl = &self.neighbors;
        let n = p.len();
        let mut d = Diagnostics {
            kinetic_energy: ordered_sum(n, |i| 0.5 * p.mass[i] * p.velocity[i].norm_squared()),
            rotational_energy: ordered_sum(n, |i| {
                if p.is_fixed(i) {
                    0.0
                } else {
                    0.5 * p.angular_velocity[i].norm_squared() / p.inverse_inertia[i]
                }
            }),
            gravitational_energy: ordered_sum(n, |i| -p.mass[i] * self.gravity.dot(&p.position[i])),
            momentum: ordered_sum3(n, |i| p.velocity[i] * p.mass[i]),
            ..Default::default()
        };
        let mut elastic = 0.0;
        let mut inside_walls = 0;
        let walls = self.placed_walls();
        for i in 0..n {
            for k in nl.pair_start[i] as usize..nl.pair_start[i + 1] as usize {
                let j = nl.pair_partner[k] as usize;
                let overlap = p.radius[i] + p.radius[j] - nl.separation(&p.position, i, k).norm();
                if overlap > 0.0 {
                    let law = self.laws.get(p.material[i] as usize, p.material[j] as usize);
                    elastic += 0.5 * law.stiffness * overlap * overlap
                        + 0.5 * law.tangential_stiffness * nl.pair_history[k].norm_squared();
                    d.pair_contacts += 1;
                    d.max_overlap = d.max_overlap.max(overlap);
                    d.max_relative_overlap = d.max_relative_overlap.max(overlap / p.radius[i].min(p.radius[j]));
                }
            }
            let mut inside = false;
            for_each_face_contact(nl, &walls, i, &p.position[i], p.radius[i], |k, e| {
                let wall = &walls[nl.wall_index[k] as usize];
                inside |= e.value > 0.0;
                let overlap = p.radius[i] + e.value;
                if overlap > 0.0 {
                    let law = self.laws.get(p.material[i] as usize, wall.wall.material as usize);
                    let spring = overlap * e.gradient.norm();
                    elastic += 0.5 * law.stiffness * spring * spring
                        + 0.5 * law.tangential_stiffness * nl.wall_history[k].norm_squared();
                    d.wall_contacts += 1;
                    d.max_overlap = d.max_overlap.max(overlap);
                    d.max_relative_overlap = d.max_relative_overlap.max(overlap / p.radius[i]);
                }
            });
            inside_walls += inside as usize;
        }
        d.elastic_energy = elastic;
        d.particles_inside_walls = inside_walls;
        d.particles_lost = self.lost.len();
        d.mass_lost = self.lost.iter().map(|l| l.mass).sum();
        d
    }

    /// The ids and kind of the contact with the largest relative overlap.
    fn worst_overlap(&self) -> (String, &'static str) {
        let p = &self.particles;
        let nl = &self.neighbors;
        let mut best = (0.0, String::new(), "particles");
        let walls = self.placed_walls();
        for i in 0..p.len() {
            for k in nl.pair_start[i] as usize..nl.pair_start[i + 1] as usize {
                let j = nl.pair_partner[k] as usize;
                let rel = (p.radius[i] + p.radius[j] - nl.separation(&p.position, i, k).norm())
                    / p.radius[i].min(p.radius[j]);
                if rel > best.0 {
                    best = (
                        rel,
                        format!("{} and {}", p.id[i].min(p.id[j]), p.id[i].max(p.id[j])),
                        "particles",
                    );
                }
            }
            for_each_face_contact(nl, &walls, i, &p.position[i], p.radius[i], |k, e| {
                let w = nl.wall_index[k];
                let rel = (p.radius[i] + e.value) / p.radius[i];
                if rel > best.0 {
                    best = (rel, format!("{} and wall {w}", p.id[i]), "particle and wall");
                }
            });
        }
        (best.1, best.2)
    }

    /// The particles (internal slot order; use [`Particles::by_id`] for id order).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// Load of the particles on each wall at the current time (force and torque about the
    /// wall's reference point d(t)).
    pub fn wall_loads(&self) -> &[WallLoad] {
        &self.wall_loads
    }

    /// The gas, if the scene has one.
    pub fn gas(&self) -> Option<&GasSolver> {
        self.gas.as_ref().map(|g| &g.solver)
    }

    /// DEM steps per gas step now (0 without gas).
    pub fn gas_interval(&self) -> u64 {
        self.gas.as_ref().map_or(0, |g| g.interval)
    }

    /// Gas force (drag and −V∇p) on each particle, by slot \[N\] (empty without gas).
    pub fn gas_forces(&self) -> &[Vec3] {
        &self.workspace.gas_force
    }

    /// Pose of each wall at the current time.
    pub fn wall_poses(&self) -> &[Pose] {
        &self.placement.now
    }

    /// The neighbour lists.
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }

    /// Time step Δt \[s\].
    pub fn time_step(&self) -> f64 {
        self.time_step
    }

    /// Shortest contact time t_c of the scene \[s\].
    pub fn contact_time(&self) -> f64 {
        self.contact_time
    }

    /// Stability limit of Δt \[s\].
    pub fn critical_time_step(&self) -> f64 {
        self.critical_time_step
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Gravity \[m/s²\].
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// Time per stage.
    pub fn timers(&self) -> &StageTimers {
        &self.timers
    }

    /// Threads of this simulation's pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Mutable access to the particle arrays, for tests that inject faults. Changing positions
    /// or radii here bypasses the neighbour-list bookkeeping.
    #[doc(hidden)]
    pub fn particles_mut_unchecked(&mut self) -> &mut Particles {
        &mut self.particles
    }

    /// Overwrites the velocities of every particle, in ascending order of stable id \[m/s\]
    /// (the order of [`Particles::by_id`]).
    pub fn set_velocities_by_id(&mut self, velocities: &[[f64; 3]]) -> Result<()> {
        if velocities.len() != self.particles.len() {
            return Err(DemError::invalid(
                "velocities",
                format!("length {}", velocities.len()),
                format!("length {} (one per particle in the simulation)", self.particles.len()),
            ));
        }
        // All checked before any is set: a refusal leaves the state as it was.
        let slots = self.particles.slots_by_id();
        for (k, &slot) in slots.iter().enumerate() {
            require_finite3(&format!("velocities[{k}]"), velocities[k])?;
            if self.particles.is_fixed(slot) && velocities[k] != [0.0; 3] {
                return Err(DemError::invalid(
                    format!("velocities[{k}]"),
                    format!("{:?} m/s for a fixed particle", velocities[k]),
                    "zero for a fixed particle",
                ));
            }
        }
        for (k, &slot) in slots.iter().enumerate() {
            self.particles.velocity[slot] = Vec3::from(velocities[k]);
        }
        Ok(())
    }

    /// Writes NaN into one value of a field, for tests of the instability checks:
    /// `particle_velocity` (x of the particle in slot `index`), `gas_pressure` (cell `index`)
    /// or `gas_velocity` (face `index` normal to z).
    #[doc(hidden)]
    pub fn inject_nan(&mut self, field: &str, index: usize) -> Result<()> {
        let target = match (field, &mut self.gas) {
            ("particle_velocity", _) => self.particles.velocity.get_mut(index).map(|v| &mut v.x),
            ("gas_pressure", Some(g)) => g.solver.pressure.get_mut(index),
            ("gas_velocity", Some(g)) => g.solver.velocity[2].get_mut(index),
            _ => None,
        };
        match target {
            Some(v) => {
                *v = f64::NAN;
                Ok(())
            }
            None => Err(DemError::invalid(
                "inject_nan",
                format!("{field}[{index}]"),
                "particle_velocity, gas_pressure or gas_velocity (with a gas), an index in range",
            )),
        }
    }

    /// The particles removed because they left the domain, in removal order.
    pub fn lost_particles(&self) -> &[LostParticle] {
        &self.lost
    }

    /// The box bounding the particle centres, if any (see [`crate::domain`]).
    pub fn domain(&self) -> Option<Domain> {
        self.domain
    }
}

/// Each wall at its pose.
/// The periodic axes `axes` of `domain`, checked: a periodic axis needs a domain at least three
/// neighbour cells (`min_cell` = 2 r_max + skin \[m\]) long, and with a gas a grid that is
/// periodic along it and spans the domain there.
fn periodicity(axes: &[bool; 3], domain: Option<&Domain>, grid: Option<&Grid>, min_cell: f64) -> Result<Periodicity> {
    if !axes.iter().any(|&a| a) {
        return Ok(Periodicity::default());
    }
    let Some(d) = domain else {
        return Err(DemError::invalid(
            "periodic",
            format!("{axes:?} without a domain"),
            "periodic axes of a domain (give one, or a gas whose box is the domain)",
        ));
    };
    let name = ["x", "y", "z"];
    for a in (0..3).filter(|&a| axes[a]) {
        let length = d.upper[a] - d.lower[a];
        if length < 3.0 * min_cell {
            return Err(DemError::invalid(
                "periodic",
                format!("the domain is {length} m long along {}", name[a]),
                format!(
                    "at least 3 (2 r_max + skin) = {} m along a periodic axis",
                    3.0 * min_cell
                ),
            ));
        }
        if let Some(g) = grid {
            if !g.periodic(a) || g.origin[a] != d.lower[a] || g.upper()[a] != d.upper[a] {
                return Err(DemError::invalid(
                    "periodic",
                    format!(
                        "particles periodic along {} but the gas is not, or spans another box",
                        name[a]
                    ),
                    "a gas periodic along the particles' periodic axes, over the same extent",
                ));
            }
        }
    }
    Ok(Periodicity {
        axes: *axes,
        lower: d.lower,
        length: d.upper - d.lower,
    })
}

fn place<'a>(walls: &'a [Wall], poses: &[Pose]) -> Vec<PlacedWall<'a>> {
    walls.iter().zip(poses).map(|(w, p)| PlacedWall::new(w, *p)).collect()
}

fn permute(values: &mut Vec<Vec3>, order: &[u32]) {
    let permuted: Vec<Vec3> = order.iter().map(|&o| values[o as usize]).collect();
    *values = permuted;
}

/// The shortest contact time and the stability limit over every contact the scene can have:
/// each pair of particle materials at their smallest masses (a material with one particle has
/// no pair with itself), and each particle material against each wall material.
fn shortest_contact(particles: &Particles, walls: &[Wall], laws: &PairTable) -> (f64, f64, String) {
    let mut lightest = vec![f64::INFINITY; laws.len()];
    let mut count = vec![0usize; laws.len()];
    for (m, &mat) in particles.mass.iter().zip(&particles.material) {
        lightest[mat as usize] = lightest[mat as usize].min(*m);
        count[mat as usize] += 1;
    }
    let mut best = (f64::INFINITY, f64::INFINITY, String::new());
    let mut consider = |law: &crate::material::PairLaw, m_eff: f64, what: String| {
        let tc = law.contact_time(m_eff);
        let (crit, mode) = law.critical_time_step(m_eff);
        best.0 = best.0.min(tc);
        if crit < best.1 {
            best.1 = crit;
            best.2 = format!("{mode}, {what}, m* = {m_eff:.4e} kg");
        }
    };
    let used: Vec<usize> = (0..laws.len()).filter(|&a| lightest[a].is_finite()).collect();
    for &a in &used {
        for &b in &used {
            if a == b && count[a] < 2 {
                continue; // a lone particle of a material never touches its own kind
            }
            let m_eff = effective_mass(1.0 / lightest[a], 1.0 / lightest[b]);
            consider(laws.get(a, b), m_eff, format!("particle–particle materials {a}–{b}"));
        }
        for w in walls {
            consider(
                laws.get(a, w.material as usize),
                lightest[a],
                format!("particle–wall materials {a}–{}", w.material),
            );
        }
    }
    best
}

/// Calls `f(entry, φ and ∇φ)` for each wall entry of slot `i` (at `x` \[m\], radius `r`
/// \[m\]) that is a contact face of its wall ([`PlacedWall::face_contacts`]; buried faces are
/// left out), as the wall stage sees them.
fn for_each_face_contact(
    nl: &NeighborList,
    walls: &[PlacedWall<'_>],
    i: usize,
    x: &Vec3,
    r: f64,
    mut f: impl FnMut(usize, crate::sdf::Evaluation),
) {
    let (mut e, end) = (nl.wall_start[i] as usize, nl.wall_start[i + 1] as usize);
    let mut evals = [crate::sdf::Evaluation::default(); crate::sdf::MAX_CONTACT_FACES];
    let mut live = [true; crate::sdf::MAX_CONTACT_FACES];
    while e < end {
        let w = nl.wall_index[e];
        let mut stop = e + 1;
        while stop < end && nl.wall_index[stop] == w {
            stop += 1;
        }
        let n = stop - e;
        walls[w as usize].face_contacts(&nl.wall_face[e..stop], x, r, &mut evals[..n], &mut live[..n]);
        for k in 0..n {
            if live[k] {
                f(e + k, evals[k]);
            }
        }
        e = stop;
    }
}
