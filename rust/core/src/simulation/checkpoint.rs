//! Checkpoint and restart: the complete dynamic state of a [`Simulation`] as named arrays.
//!
//! A restart builds the simulation from the same scene (particles, materials, walls, gas and
//! settings — the static description) and then restores the state: the particles in their
//! current slot order, the neighbour lists with every contact history, the walls' placement
//! at the last build, the held gas forces, the gas fields with the pressure solver's warm
//! start, the clock and every counter, and the particles that have left the domain (the
//! state holds only the remaining ones). What is derived (transposed lists, chunk bounds, pair
//! dashpots, solid fractions of the walls) is derived again the same way, so the continued run
//! gives the same bits as the uninterrupted one. Scratch arrays that every step recomputes
//! before reading (predicted velocities, pair results) are not saved.

use crate::dem::neighbor::NeighborList;
use crate::dem::pairs::pair_damping;
use crate::dem::particles::Particles;
use crate::error::{DemError, Result};
use crate::gas::solver::SavedGas;
use crate::lanes::Vec3;
use crate::simulation::domain::LostParticle;
use crate::simulation::Simulation;
use crate::state::{damaged, flat, State};
use crate::walls::motion::Pose;
use crate::walls::WallLoad;
use nalgebra::{Quaternion, UnitQuaternion};

/// Format of the state; a checkpoint of another version is refused.
pub const STATE_VERSION: u64 = 2;

fn pose_values(p: &Pose) -> [f64; 13] {
    let q = p.rotation.quaternion().coords;
    [
        q[0],
        q[1],
        q[2],
        q[3],
        p.translation.x,
        p.translation.y,
        p.translation.z,
        p.velocity.x,
        p.velocity.y,
        p.velocity.z,
        p.angular_velocity.x,
        p.angular_velocity.y,
        p.angular_velocity.z,
    ]
}

fn pose_from(v: &[f64]) -> Pose {
    Pose {
        rotation: UnitQuaternion::new_unchecked(Quaternion::new(v[3], v[0], v[1], v[2])),
        translation: Vec3::new(v[4], v[5], v[6]),
        velocity: Vec3::new(v[7], v[8], v[9]),
        angular_velocity: Vec3::new(v[10], v[11], v[12]),
    }
}

impl Simulation {
    /// The dynamic state now (see the module documentation): each component writes its own
    /// arrays (particles, neighbour lists, gas), the simulation its clock, the walls'
    /// placement and loads, the held gas forces and the particles that left the domain.
    pub fn state(&self) -> State {
        if self.ranks.is_some() {
            return self.state_of_run();
        }
        let mut s = State::default();
        s.put_int("version", vec![STATE_VERSION]);
        s.put("time", vec![self.time]);
        s.put("time_step", vec![self.time_step]);
        s.put_int("steps", vec![self.steps]);
        self.particles.save(&mut s);
        self.neighbors.save(&mut s);
        let pl = &self.placement;
        s.put("wall_pose_at_build", pl.at_build.iter().flat_map(pose_values).collect());
        s.put("wall_extent_at_build", pl.extent_at_build.clone());
        s.put(
            "wall_load",
            self.wall_loads
                .iter()
                .flat_map(|l| [l.force.x, l.force.y, l.force.z, l.torque.x, l.torque.y, l.torque.z])
                .collect(),
        );
        s.put("gas_force", flat(self.gas_forces()));
        put_lost(&mut s, &self.lost);
        self.put_gas(&mut s);
        s
    }

    /// Continues from `state`, taken from a simulation of the same scene; refuses a state of
    /// another format, particle count, wall count, grid or time step with a clear error.
    /// Every component's arrays are read and checked first; nothing changes unless all are
    /// sound.
    pub fn restore(&mut self, state: &State) -> Result<()> {
        if self.ranks.is_some() {
            return self.restore_over_ranks(state);
        }
        check_version(state)?;
        if let Ok(&[ranks]) = state.integer("run_over_ranks", Some(1)) {
            return Err(DemError::invalid(
                "checkpoint",
                format!("written over {ranks} ranks"),
                "a checkpoint written by one process (one written over ranks continues over ranks, any number)",
            ));
        }
        self.check_time_step(state)?;
        // The scene's particle count; the state may hold fewer (the rest left the domain).
        let n_scene = self.particles.len();
        let particles = Particles::read_state(state, n_scene)?;
        let n = particles.len();
        let walls = self.walls.len();
        let lost = read_lost(state, n, n_scene)?;
        let lists = NeighborList::read_state(state, n, &self.walls)?;
        let at_build = state.real("wall_pose_at_build", None)?;
        if at_build.len() % 13 != 0 || at_build.len() / 13 > walls {
            return Err(damaged("wall_pose_at_build", format!("{} values", at_build.len())));
        }
        let extent = state.real("wall_extent_at_build", Some(at_build.len() / 13))?;
        let loads = state.real("wall_load", Some(6 * walls))?;
        let (gas_force, gas) = self.read_gas(state, n)?;
        let time = state.scalar("time")?;
        let steps = state.count("steps")?;

        // Everything read and checked: put it in place.
        self.particles = particles;
        self.lost = lost;
        self.neighbors.restore(lists);
        if let (Some(g), Some((saved, interval, since))) = (&mut self.gas, gas) {
            g.solver.restore(saved);
            (g.interval, g.since, g.held_force) = (interval, since, gas_force);
        }
        self.time = time;
        self.steps = steps;
        let pl = &mut self.placement;
        pl.now = self.walls.iter().map(|w| w.motion.pose(self.time)).collect();
        pl.at_build = at_build.chunks_exact(13).map(pose_from).collect();
        pl.extent_at_build = extent.to_vec();
        self.wall_loads = loads
            .chunks_exact(6)
            .map(|c| WallLoad {
                force: Vec3::new(c[0], c[1], c[2]),
                torque: Vec3::new(c[3], c[4], c[5]),
            })
            .collect();
        self.workspace.pairs.inputs.fill(&self.particles);
        pair_damping(&self.particles, &self.neighbors, &self.laws, &mut self.workspace.pairs);
        Ok(())
    }
}

/// Writes the record of the particles that left the domain into a state.
pub(super) fn put_lost(s: &mut State, lost: &[LostParticle]) {
    s.put_int("lost_id", lost.iter().map(|l| l.id as u64).collect());
    s.put_int("lost_step", lost.iter().map(|l| l.step).collect());
    s.put(
        "lost_state",
        lost.iter()
            .flat_map(|l| {
                let (x, v) = (l.position, l.velocity);
                [l.time, x.x, x.y, x.z, v.x, v.y, v.z, l.mass]
            })
            .collect(),
    );
}

impl Simulation {
    /// Writes the gas's counters and state into a state (nothing without gas).
    pub(super) fn put_gas(&self, s: &mut State) {
        if let Some(g) = &self.gas {
            let solver = &g.solver;
            s.put_int(
                "gas_counters",
                vec![solver.steps, g.interval, g.since, solver.last_solve.iterations as u64],
            );
            solver.save(s);
        }
    }
}

/// The held gas forces of a state of `n` particles (by slot, or by id over ranks; empty before
/// the first gas step) and the gas's own state with its interval and steps since.
pub(super) type GasPart = (Vec<Vec3>, Option<(SavedGas, u64, u64)>);

/// Refuses a state of another format version.
pub(super) fn check_version(state: &State) -> Result<()> {
    let version = state.count("version")?;
    if version != STATE_VERSION {
        return Err(DemError::invalid(
            "checkpoint",
            format!("format version {version}"),
            format!("version {STATE_VERSION} (written by this demcfd)"),
        ));
    }
    Ok(())
}

impl Simulation {
    /// Refuses a state of another time step.
    pub(super) fn check_time_step(&self, state: &State) -> Result<()> {
        let dt = state.scalar("time_step")?;
        if dt != self.time_step {
            return Err(DemError::invalid(
                "checkpoint",
                format!("time step {dt:e} s where this scene has {:e} s", self.time_step),
                "a checkpoint of this scene with its settings",
            ));
        }
        Ok(())
    }

    /// The gas part of a state of `n` particles, checked against this scene's gas.
    pub(super) fn read_gas(&self, state: &State, n: usize) -> Result<GasPart> {
        let gas_force = state.vectors("gas_force", None)?;
        if !(gas_force.is_empty() || gas_force.len() == n) || (self.gas.is_none() && !gas_force.is_empty()) {
            return Err(damaged("gas_force", format!("{} forces", gas_force.len())));
        }
        let gas = match &self.gas {
            Some(g) => {
                let counters = state.integer("gas_counters", Some(4))?;
                let saved = g.solver.read_state(state, counters[0], counters[3] as usize)?;
                Some((saved, counters[1], counters[2]))
            }
            None if state.integer("gas_counters", None).is_ok() => {
                return Err(DemError::invalid(
                    "checkpoint",
                    "holds a gas, this scene has none",
                    "a checkpoint of this scene",
                ));
            }
            None => None,
        };
        Ok((gas_force, gas))
    }
}

/// The particles that left the domain, as a state holds them: with the `n` remaining, one
/// record for each of the scene's `n_scene` particles.
pub(super) fn read_lost(state: &State, n: usize, n_scene: usize) -> Result<Vec<LostParticle>> {
    let lost_ids = state.small("lost_id", None, n_scene as u64 - 1).unwrap_or_default();
    let lost_steps = match state.integer("lost_step", Some(lost_ids.len())) {
        Ok(v) => v.to_vec(),
        Err(_) if lost_ids.is_empty() => Vec::new(),
        Err(e) => return Err(e),
    };
    let lost_state = match state.real("lost_state", Some(8 * lost_ids.len())) {
        Ok(v) => v.to_vec(),
        Err(_) if lost_ids.is_empty() => Vec::new(),
        Err(e) => return Err(e),
    };
    if lost_ids.len() + n != n_scene {
        return Err(damaged(
            "lost_id",
            format!(
                "{} lost and {n} remaining particles where the scene has {n_scene}",
                lost_ids.len()
            ),
        ));
    }
    Ok(lost_ids
        .iter()
        .zip(&lost_steps)
        .zip(lost_state.chunks_exact(8))
        .map(|((&id, &step), c)| LostParticle {
            id,
            step,
            time: c[0],
            position: Vec3::new(c[1], c[2], c[3]),
            velocity: Vec3::new(c[4], c[5], c[6]),
            mass: c[7],
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_survive_the_round_trip() {
        let p = Pose {
            rotation: UnitQuaternion::from_euler_angles(0.1, -0.7, 2.0),
            translation: Vec3::new(1.0, -2.0, 3.0),
            velocity: Vec3::new(0.1, 0.2, 0.3),
            angular_velocity: Vec3::new(-1.0, 0.5, 4.0),
        };
        let q = pose_from(&pose_values(&p));
        assert_eq!(q.rotation.quaternion().coords, p.rotation.quaternion().coords);
        assert_eq!(
            (q.translation, q.velocity, q.angular_velocity),
            (p.translation, p.velocity, p.angular_velocity)
        );
    }
}
