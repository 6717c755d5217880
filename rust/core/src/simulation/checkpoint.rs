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

use crate::dem::pairs::pair_damping;
use crate::error::{DemError, Result};
use crate::gas::poisson::SolveReport;
use crate::lanes::Vec3;
use crate::simulation::domain::LostParticle;
use crate::simulation::Simulation;
use crate::walls::motion::Pose;
use crate::walls::WallLoad;
use nalgebra::{Quaternion, UnitQuaternion};

/// Format of the state; a checkpoint of another version is refused.
pub const STATE_VERSION: u64 = 2;

/// The dynamic state of a run: named arrays of reals and of integers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct State {
    /// Real arrays (vectors flattened x, y, z per item).
    pub reals: Vec<(String, Vec<f64>)>,
    /// Integer arrays.
    pub integers: Vec<(String, Vec<u64>)>,
}

impl State {
    fn put(&mut self, name: &str, v: Vec<f64>) {
        self.reals.push((name.into(), v));
    }

    fn put_int(&mut self, name: &str, v: Vec<u64>) {
        self.integers.push((name.into(), v));
    }

    /// The real array `name`, which must hold `len` values (None: any length).
    pub fn real(&self, name: &str, len: Option<usize>) -> Result<&[f64]> {
        let v = self
            .reals
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
            .ok_or_else(|| missing(name))?;
        check_len(name, v.len(), len)?;
        Ok(v)
    }

    /// The integer array `name`, which must hold `len` values (None: any length).
    pub fn integer(&self, name: &str, len: Option<usize>) -> Result<&[u64]> {
        let v = self
            .integers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
            .ok_or_else(|| missing(name))?;
        check_len(name, v.len(), len)?;
        Ok(v)
    }

    fn scalar(&self, name: &str) -> Result<f64> {
        Ok(self.real(name, Some(1))?[0])
    }

    fn count(&self, name: &str) -> Result<u64> {
        Ok(self.integer(name, Some(1))?[0])
    }

    fn vectors(&self, name: &str, len: Option<usize>) -> Result<Vec<Vec3>> {
        let v = self.real(name, len.map(|n| 3 * n))?;
        if v.len() % 3 != 0 {
            return Err(damaged(name, format!("{} values, not a multiple of 3", v.len())));
        }
        Ok(v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
    }

    fn small(&self, name: &str, len: Option<usize>, limit: u64) -> Result<Vec<u32>> {
        let v = self.integer(name, len)?;
        if let Some(bad) = v.iter().find(|&&x| x > limit) {
            return Err(damaged(name, format!("value {bad} beyond {limit}")));
        }
        Ok(v.iter().map(|&x| x as u32).collect())
    }
}

fn missing(name: &str) -> DemError {
    DemError::invalid(
        "checkpoint",
        format!("no '{name}' array"),
        "a complete demcfd checkpoint",
    )
}

fn damaged(name: &str, problem: String) -> DemError {
    DemError::invalid(
        "checkpoint",
        format!("'{name}': {problem}"),
        "a checkpoint of this scene",
    )
}

fn check_len(name: &str, got: usize, want: Option<usize>) -> Result<()> {
    match want {
        Some(n) if n != got => Err(damaged(name, format!("{got} values where this scene has {n}"))),
        _ => Ok(()),
    }
}

fn flat(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}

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
    /// The dynamic state now (see the module documentation).
    pub fn state(&self) -> State {
        let mut s = State::default();
        let p = &self.particles;
        s.put_int("version", vec![STATE_VERSION]);
        s.put("time", vec![self.time]);
        s.put("time_step", vec![self.time_step]);
        s.put_int("steps", vec![self.steps]);
        s.put_int("particle_id", p.id.iter().map(|&i| i as u64).collect());
        s.put_int("particle_material", p.material.iter().map(|&i| i as u64).collect());
        s.put("particle_position", flat(&p.position));
        s.put("particle_velocity", flat(&p.velocity));
        s.put("particle_angular_velocity", flat(&p.angular_velocity));
        s.put("particle_force", flat(&p.force));
        s.put("particle_torque", flat(&p.torque));
        s.put("particle_radius", p.radius.clone());
        s.put("particle_mass", p.mass.clone());
        s.put("particle_inverse_mass", p.inverse_mass.clone());
        s.put("particle_inverse_inertia", p.inverse_inertia.clone());
        let nl = &self.neighbors;
        s.put("neighbor_skin", vec![nl.skin]);
        s.put_int("neighbor_builds", vec![nl.builds]);
        s.put_int("pair_start", nl.pair_start.iter().map(|&x| x as u64).collect());
        s.put_int("pair_partner", nl.pair_partner.iter().map(|&x| x as u64).collect());
        s.put("pair_history", flat(&nl.pair_history));
        s.put_int("wall_start", nl.wall_start.iter().map(|&x| x as u64).collect());
        s.put_int("wall_index", nl.wall_index.iter().map(|&x| x as u64).collect());
        s.put_int("wall_face", nl.wall_face.iter().map(|&x| x as u64).collect());
        s.put("wall_history", flat(&nl.wall_history));
        s.put("position_at_build", flat(&nl.position_at_build));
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
        s.put_int("lost_id", self.lost.iter().map(|l| l.id as u64).collect());
        s.put_int("lost_step", self.lost.iter().map(|l| l.step).collect());
        s.put(
            "lost_state",
            self.lost
                .iter()
                .flat_map(|l| {
                    let (x, v) = (l.position, l.velocity);
                    [l.time, x.x, x.y, x.z, v.x, v.y, v.z, l.mass]
                })
                .collect(),
        );
        if let Some(g) = &self.gas {
            let solver = &g.solver;
            s.put_int(
                "gas_counters",
                vec![solver.steps, g.interval, g.since, solver.last_solve.iterations as u64],
            );
            s.put(
                "gas_clock",
                vec![
                    solver.time,
                    solver.last_solve.relative_residual,
                    solver.last_solve.seconds,
                ],
            );
            for (a, name) in ["gas_velocity_x", "gas_velocity_y", "gas_velocity_z"]
                .iter()
                .enumerate()
            {
                s.put(name, solver.velocity[a].clone());
            }
            s.put("gas_pressure", solver.pressure.clone());
            s.put("gas_void_fraction", solver.void_fraction.clone());
            s.put("gas_open_void_fraction", solver.open_void_fraction.clone());
            s.put("gas_pressure_correction", solver.correction.clone());
        }
        s
    }

    /// Continues from `state`, taken from a simulation of the same scene; refuses a state of
    /// another format, particle count, wall count, grid or time step with a clear error.
    pub fn restore(&mut self, state: &State) -> Result<()> {
        let version = state.count("version")?;
        if version != STATE_VERSION {
            return Err(DemError::invalid(
                "checkpoint",
                format!("format version {version}"),
                format!("version {STATE_VERSION} (written by this demcfd)"),
            ));
        }
        // The scene's particle count; the state may hold fewer (the rest left the domain).
        let n_scene = self.particles.len();
        let n = state.integer("particle_id", None)?.len();
        if n == 0 || n > n_scene {
            return Err(DemError::invalid(
                "checkpoint",
                format!("{n} particles where this scene has {n_scene}"),
                "a checkpoint of this scene (1 to the scene's count of particles)",
            ));
        }
        let dt = state.scalar("time_step")?;
        if dt != self.time_step {
            return Err(DemError::invalid(
                "checkpoint",
                format!("time step {dt:e} s where this scene has {:e} s", self.time_step),
                "a checkpoint of this scene with its settings",
            ));
        }
        let walls = self.walls.len();
        let ids = state.small("particle_id", Some(n), n_scene as u64 - 1)?;
        let mut seen = vec![false; n_scene];
        for &id in &ids {
            if std::mem::replace(&mut seen[id as usize], true) {
                return Err(damaged("particle_id", format!("id {id} twice")));
            }
        }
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
        let materials = state.small("particle_material", Some(n), u16::MAX as u64)?;
        let vec3 = |name: &str| state.vectors(name, Some(n));
        let position = vec3("particle_position")?;
        let velocity = vec3("particle_velocity")?;
        let angular_velocity = vec3("particle_angular_velocity")?;
        let force = vec3("particle_force")?;
        let torque = vec3("particle_torque")?;
        let real_n = |name: &str| state.real(name, Some(n)).map(<[f64]>::to_vec);
        let (radius, mass) = (real_n("particle_radius")?, real_n("particle_mass")?);
        let (inverse_mass, inverse_inertia) = (real_n("particle_inverse_mass")?, real_n("particle_inverse_inertia")?);
        let pair_start = state.small("pair_start", Some(n + 1), u32::MAX as u64)?;
        let pairs = *pair_start.last().expect("n + 1 entries") as usize;
        let pair_partner = state.small("pair_partner", Some(pairs), n as u64 - 1)?;
        let pair_history = state.vectors("pair_history", Some(pairs))?;
        let wall_start = state.small("wall_start", Some(n + 1), u32::MAX as u64)?;
        let entries = *wall_start.last().expect("n + 1 entries") as usize;
        let wall_index = state.small("wall_index", Some(entries), walls.saturating_sub(1) as u64)?;
        let wall_face = state.small(
            "wall_face",
            Some(entries),
            crate::walls::sdf::MAX_CONTACT_FACES as u64 - 1,
        )?;
        for (k, (&w, &f)) in wall_index.iter().zip(&wall_face).enumerate() {
            if f as usize >= self.walls[w as usize].faces().len() {
                return Err(damaged("wall_face", format!("entry {k}: face {f} of wall {w}")));
            }
        }
        let wall_history = state.vectors("wall_history", Some(entries))?;
        let position_at_build = vec3("position_at_build")?;
        let at_build = state.real("wall_pose_at_build", None)?;
        if at_build.len() % 13 != 0 || at_build.len() / 13 > walls {
            return Err(damaged("wall_pose_at_build", format!("{} values", at_build.len())));
        }
        let extent = state.real("wall_extent_at_build", Some(at_build.len() / 13))?;
        let loads = state.real("wall_load", Some(6 * walls))?;
        let gas_force = state.vectors("gas_force", None)?;
        if !(gas_force.is_empty() || gas_force.len() == n) || (self.gas.is_none() && !gas_force.is_empty()) {
            return Err(damaged("gas_force", format!("{} forces", gas_force.len())));
        }
        if let Some(g) = &mut self.gas {
            let counters = state.integer("gas_counters", Some(4))?;
            let clock = state.real("gas_clock", Some(3))?;
            let solver = &mut g.solver;
            let cells = solver.config.grid.cell_count();
            let mut velocity = [Vec::new(), Vec::new(), Vec::new()];
            for (a, name) in ["gas_velocity_x", "gas_velocity_y", "gas_velocity_z"]
                .iter()
                .enumerate()
            {
                velocity[a] = state.real(name, Some(solver.config.grid.face_count(a)))?.to_vec();
            }
            solver.velocity = velocity;
            solver.pressure = state.real("gas_pressure", Some(cells))?.to_vec();
            solver.void_fraction = state.real("gas_void_fraction", Some(cells))?.to_vec();
            solver.open_void_fraction = state.real("gas_open_void_fraction", Some(cells))?.to_vec();
            solver.correction = state.real("gas_pressure_correction", Some(cells))?.to_vec();
            solver.time = clock[0];
            solver.steps = counters[0];
            solver.last_solve = SolveReport {
                iterations: counters[3] as usize,
                relative_residual: clock[1],
                seconds: clock[2],
            };
            if let Some(ibm) = &mut solver.immersed {
                ibm.update(clock[0]);
            }
            g.interval = counters[1];
            g.since = counters[2];
        } else if state.integer("gas_counters", None).is_ok() {
            return Err(DemError::invalid(
                "checkpoint",
                "holds a gas, this scene has none",
                "a checkpoint of this scene",
            ));
        }

        self.lost = lost_ids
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
            .collect();
        let p = &mut self.particles;
        p.id = ids;
        p.material = materials.iter().map(|&m| m as u16).collect();
        (p.position, p.velocity, p.angular_velocity, p.force, p.torque) =
            (position, velocity, angular_velocity, force, torque);
        (p.radius, p.mass, p.inverse_mass, p.inverse_inertia) = (radius, mass, inverse_mass, inverse_inertia);
        self.neighbors.skin = state.scalar("neighbor_skin")?;
        self.neighbors.restore(
            pair_start,
            pair_partner,
            pair_history,
            wall_start,
            wall_index.iter().map(|&w| w as u16).collect(),
            wall_face.iter().map(|&f| f as u16).collect(),
            wall_history,
            position_at_build,
            state.count("neighbor_builds")?,
        );
        self.time = state.scalar("time")?;
        self.steps = state.count("steps")?;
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
        if let Some(gas) = &mut self.gas {
            gas.held_force = gas_force;
        }
        self.workspace.pairs.inputs.fill(&self.particles);
        pair_damping(&self.particles, &self.neighbors, &self.laws, &mut self.workspace.pairs);
        Ok(())
    }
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
