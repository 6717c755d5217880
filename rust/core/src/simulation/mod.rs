//! The simulation: state, configuration and the one function that lists the stages of a
//! time step ([`Simulation::step`]).

mod build;
pub mod checkpoint;
pub mod contact_output;
pub mod diagnostics;
pub mod domain;
pub mod ranks;
mod run_checkpoint;
mod step;
pub mod whole_run;

use crate::dem::contact::effective_mass;
use crate::dem::gather::{gather_and_kick, GatherInputs, NextDrift};
use crate::dem::integrate::{kick_and_drift, DriftBounds, KickDrift};
use crate::dem::material::{ContactParameters, Material, PairTable};
use crate::dem::neighbor::{NeighborList, Periodicity};
use crate::dem::pairs::{pair_damping, pair_forces, PairBuffers};
use crate::dem::particles::{ParticleInput, Particles};
use crate::dem::wall_contacts::{wall_forces, WallInputs, WallResult};
use crate::error::{require_finite3, require_positive, DemError, Result};
use crate::gas::{GasConfig, GasSolver, Grid, ParticleView};
use crate::lanes::Vec3;
use crate::simulation::diagnostics::{ordered_sum, ordered_sum3, Diagnostics};
use crate::simulation::domain::{Domain, LostParticle};
use crate::walls::motion::Pose;
use crate::walls::{PlacedWall, Wall, WallLoad};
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
    /// recorded (see [`crate::simulation::domain`]). `None`: the gas box with a gas, unbounded without.
    pub domain: Option<Domain>,
    /// Axes (x, y, z) along which the domain is periodic: particles leaving it at one face
    /// re-enter at the other and interact across it (see [`crate::dem::neighbor::Periodicity`]).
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
    /// Gas force (drag and −V∇p) on each particle by slot, held between gas steps \[N\]
    /// (state: a checkpoint saves it; empty until the first gas step).
    pub(crate) held_force: Vec<Vec3>,
    /// Over ranks: the stable ids of every particle of the run at the last gas step, ascending,
    /// and the gas force on each \[N\] — the same on every rank, from which each rank's slots
    /// take theirs after a rebuild (empty on one rank).
    pub(crate) run_ids: Vec<u32>,
    pub(crate) run_force: Vec<Vec3>,
    /// Over ranks: the entry of `run_ids` (and `run_force`) of each stable id, `u32::MAX` for
    /// an id not in the run (built with them: a rebuild's lookup is one read per slot).
    pub(crate) run_entry: Vec<u32>,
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
    /// The ghosts, neighbours and transport of a run over several ranks (None: one rank).
    pub(crate) ranks: Option<Box<ranks::RankLayer>>,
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
    /// Energies, momentum and contact statistics of the current state.
    pub fn diagnostics(&self) -> Diagnostics {
        self.pool.install(|| self.diagnostics_inner())
    }

    fn diagnostics_inner(&self) -> Diagnostics {
        let p = &self.particles;
        let nl = &self.neighbors;
        let n = p.len();
        // A rank of several counts its own particles, and a pair with a ghost on the rank of
        // its particle of lower id: over the ranks, each once.
        let ghost = |i: usize| self.is_ghost(i);
        let mut d = Diagnostics {
            kinetic_energy: ordered_sum(n, |i| {
                if ghost(i) {
                    0.0
                } else {
                    0.5 * p.mass[i] * p.velocity[i].norm_squared()
                }
            }),
            rotational_energy: ordered_sum(n, |i| {
                if p.is_fixed(i) || ghost(i) {
                    0.0
                } else {
                    0.5 * p.angular_velocity[i].norm_squared() / p.inverse_inertia[i]
                }
            }),
            gravitational_energy: ordered_sum(n, |i| {
                if ghost(i) {
                    0.0
                } else {
                    -p.mass[i] * self.gravity.dot(&p.position[i])
                }
            }),
            momentum: ordered_sum3(n, |i| {
                if ghost(i) {
                    Vec3::zeros()
                } else {
                    p.velocity[i] * p.mass[i]
                }
            }),
            ..Default::default()
        };
        let mut elastic = 0.0;
        let mut inside_walls = 0;
        let walls = self.placed_walls();
        for i in 0..n {
            for k in nl.pair_start[i] as usize..nl.pair_start[i + 1] as usize {
                let j = nl.pair_partner[k] as usize;
                let counted_here = match (ghost(i), ghost(j)) {
                    (false, false) => true,
                    (true, _) => p.id[j] < p.id[i],
                    (_, true) => p.id[i] < p.id[j],
                };
                let overlap = p.radius[i] + p.radius[j] - nl.separation(&p.position, i, k).norm();
                if overlap > 0.0 && counted_here {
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
                    let law = self.laws.wall(p.material[i] as usize, wall.wall.material as usize);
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
        self.gas.as_ref().map_or(&[], |g| &g.held_force[..])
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

    /// Overwrites the velocities of every particle of the run, in ascending order of stable id
    /// \[m/s\] (the order of [`Particles::by_id`]; over ranks, of [`Simulation::ids_of_run`]:
    /// a collective, every rank passing the same array and keeping its particles' rows, its
    /// ghosts' too).
    pub fn set_velocities_by_id(&mut self, velocities: &[[f64; 3]]) -> Result<()> {
        let ids = self.ids_of_run();
        if velocities.len() != ids.len() {
            return Err(DemError::invalid(
                "velocities",
                format!("length {}", velocities.len()),
                format!("length {} (one per particle in the simulation)", ids.len()),
            ));
        }
        // All checked before any is set: a refusal leaves the state as it was.
        let fixed = self.flags_of_run(|s| self.particles.is_fixed(s));
        for (k, v) in velocities.iter().enumerate() {
            require_finite3(&format!("velocities[{k}]"), *v)?;
            if fixed[k] && *v != [0.0; 3] {
                return Err(DemError::invalid(
                    format!("velocities[{k}]"),
                    format!("{v:?} m/s for a fixed particle"),
                    "zero for a fixed particle",
                ));
            }
        }
        let p = &mut self.particles;
        for slot in 0..p.len() {
            let k = ids.binary_search(&p.id[slot]).expect("every slot's id is in the run");
            p.velocity[slot] = Vec3::from(velocities[k]);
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

    /// The box bounding the particle centres, if any (see [`crate::simulation::domain`]).
    pub fn domain(&self) -> Option<Domain> {
        self.domain
    }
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
    mut f: impl FnMut(usize, crate::walls::sdf::Evaluation),
) {
    let (mut e, end) = (nl.wall_start[i] as usize, nl.wall_start[i + 1] as usize);
    let mut evals = [crate::walls::sdf::Evaluation::default(); crate::walls::sdf::MAX_CONTACT_FACES];
    let mut live = [true; crate::walls::sdf::MAX_CONTACT_FACES];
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
