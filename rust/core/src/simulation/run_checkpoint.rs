//! Checkpoints of a run over ranks (docs/parallel.md §5): the whole run as one rank would hold
//! it, whatever the ranks — the particles by stable id, every contact history keyed by the ids
//! of its particles (pairs) or by id, wall and face (wall entries), the lost record, the clock,
//! the walls' loads and the gas (the same on every rank). Every rank writes the same state. A
//! restart on any number of ranks bisects the restored positions anew, gives each rank its
//! particles and builds its lists with those histories (the path migrations take), so it
//! continues correctly on another R. On the same R it keeps the run's cuts, and since a list
//! build over ranks orders the slots by cell, stable id and image shift whatever order they
//! came in, and [`Simulation::checkpoint`] builds the lists before it takes the state, the
//! restart builds the very lists and slots the run had: it continues with the same bits.

use super::checkpoint::{check_version, put_lost, read_lost, STATE_VERSION};
use super::whole_run::entries_of_ids;
use super::*;
use crate::dem::neighbor::CarriedHistories;
use crate::parallel::comm::Message;
use crate::parallel::decomposition::RankParticles;
use crate::parallel::{halo, SingleProcess};
use crate::state::{damaged, flat, State};

/// The marker of a state written over ranks: its value is the number of ranks that wrote it.
const RUN_OVER_RANKS: &str = "run_over_ranks";

impl Simulation {
    /// The state to write to a checkpoint: [`Self::state`]; over ranks the lists are built
    /// first (a list build, which the run may take at any step: its forces are the same to
    /// round-off), so that a restart on the same ranks, which builds them from the state,
    /// continues with the very lists and slots — the same bits as the run that wrote it. A
    /// collective over ranks.
    pub fn checkpoint(&mut self) -> State {
        if self.ranks.is_some() {
            let pool = self.pool.clone();
            pool.install(|| self.rebuild_neighbors());
        }
        self.state()
    }

    /// The whole run's state, the same on every rank (see the module documentation). A
    /// collective.
    pub(super) fn state_of_run(&self) -> State {
        let (_, size) = self.rank_and_size();
        let mut s = State::default();
        s.put_int("version", vec![STATE_VERSION]);
        s.put_int(RUN_OVER_RANKS, vec![size as u64]);
        s.put("time", vec![self.time]);
        s.put("time_step", vec![self.time_step]);
        s.put_int("steps", vec![self.steps]);
        let p = &self.particles;
        let (ids, rows) = self.rows_of_run(|i| {
            let mut r = [0.0; 20];
            r[0] = p.material[i] as f64;
            r[1..4].copy_from_slice(&xyz(&p.position[i]));
            r[4..7].copy_from_slice(&xyz(&p.velocity[i]));
            r[7..10].copy_from_slice(&xyz(&p.angular_velocity[i]));
            r[10..13].copy_from_slice(&xyz(&p.force[i]));
            r[13..16].copy_from_slice(&xyz(&p.torque[i]));
            r[16..20].copy_from_slice(&[p.radius[i], p.mass[i], p.inverse_mass[i], p.inverse_inertia[i]]);
            r
        });
        let column = |k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let columns = |k: usize| {
            rows.iter()
                .flat_map(|r| [r[k], r[k + 1], r[k + 2]])
                .collect::<Vec<f64>>()
        };
        s.put_int("particle_id", ids.iter().map(|&i| i as u64).collect());
        s.put_int("particle_material", rows.iter().map(|r| r[0] as u64).collect());
        s.put("particle_position", columns(1));
        s.put("particle_velocity", columns(4));
        s.put("particle_angular_velocity", columns(7));
        s.put("particle_force", columns(10));
        s.put("particle_torque", columns(13));
        s.put("particle_radius", column(16));
        s.put("particle_mass", column(17));
        s.put("particle_inverse_mass", column(18));
        s.put("particle_inverse_inertia", column(19));
        let (pairs, walls) = self.histories_of_run();
        s.put_int(
            "run_pair_ids",
            pairs.iter().flat_map(|e| [e.0 as u64, e.1 as u64]).collect(),
        );
        s.put("run_pair_history", pairs.iter().flat_map(|e| xyz(&e.2)).collect());
        s.put_int(
            "run_wall_keys",
            walls
                .iter()
                .flat_map(|e| [e.0 as u64, e.1 as u64, e.2 as u64])
                .collect(),
        );
        s.put("run_wall_history", walls.iter().flat_map(|e| xyz(&e.3)).collect());
        let layer = self.ranks.as_ref().expect("a rank layer");
        s.put("run_cuts", layer.decomposition.cuts());
        s.put("neighbor_skin", vec![self.neighbors.skin()]);
        s.put_int("neighbor_builds", vec![self.neighbors.builds]);
        let loads = self.wall_loads_of_run();
        s.put(
            "wall_load",
            loads
                .iter()
                .flat_map(|l| [l.force.x, l.force.y, l.force.z, l.torque.x, l.torque.y, l.torque.z])
                .collect(),
        );
        let held = self.gas_forces();
        s.put(
            "gas_force",
            if held.is_empty() {
                Vec::new()
            } else {
                flat(&self.vectors_of_run(held))
            },
        );
        let lost = self.lost_of_run();
        put_lost(&mut s, &lost);
        self.put_gas(&mut s);
        if let Some(g) = &self.gas {
            let solver = &g.solver;
            // The last solve's wall time, the one number a rank's gas does not share: the
            // slowest rank's.
            let slowest = self.largest_over_ranks(solver.last_solve.seconds);
            if let Some((_, clock)) = s.reals.iter_mut().find(|(name, _)| name == "gas_clock") {
                clock[2] = slowest;
            }
        }
        s
    }

    /// Every contact history of the run, sorted: pairs as (id, id, history from the first
    /// one's side), each once (a pair across two ranks is held by both: the rank owning the
    /// smaller id gives it), and wall entries as (id, wall, face, history). A collective.
    #[allow(clippy::type_complexity)]
    fn histories_of_run(&self) -> (Vec<(u32, u32, Vec3)>, Vec<(u32, u16, u16, Vec3)>) {
        let p = &self.particles;
        let nl = &self.neighbors;
        let ghost = |s: usize| self.is_ghost(s);
        let (mut pairs, mut walls) = (Vec::new(), Vec::new());
        for a in 0..nl.pair_start.len().saturating_sub(1) {
            for q in nl.pair_start[a] as usize..nl.pair_start[a + 1] as usize {
                let b = nl.pair_partner[q] as usize;
                let h = nl.pair_history[q];
                let (own, other, h) = if ghost(a) { (b, a, -h) } else { (a, b, h) };
                if ghost(other) && p.id[own] > p.id[other] {
                    continue;
                }
                pairs.push((p.id[own], p.id[other], h));
            }
            if !ghost(a) {
                for k in nl.wall_start[a] as usize..nl.wall_start[a + 1] as usize {
                    walls.push((p.id[a], nl.wall_index[k], nl.wall_face[k], nl.wall_history[k]));
                }
            }
        }
        if let Some(layer) = &self.ranks {
            let mut m = Message::from_u64(&[pairs.len() as u64, walls.len() as u64]);
            m.put_u64(&pairs.iter().flat_map(|e| [e.0 as u64, e.1 as u64]).collect::<Vec<_>>());
            m.put_f64(&pairs.iter().flat_map(|e| xyz(&e.2)).collect::<Vec<_>>());
            m.put_u64(
                &walls
                    .iter()
                    .flat_map(|e| [e.0 as u64, e.1 as u64, e.2 as u64])
                    .collect::<Vec<_>>(),
            );
            m.put_f64(&walls.iter().flat_map(|e| xyz(&e.3)).collect::<Vec<_>>());
            (pairs, walls) = (Vec::new(), Vec::new());
            for part in layer.comm.all_gather(&m.bytes) {
                let mut part = Message::new(part);
                let n = part.u64s(2);
                let (np, nw) = (n[0] as usize, n[1] as usize);
                let (ids, hp) = (part.u64s(2 * np), part.f64s(3 * np));
                let (keys, hw) = (part.u64s(3 * nw), part.f64s(3 * nw));
                for k in 0..np {
                    let h = Vec3::new(hp[3 * k], hp[3 * k + 1], hp[3 * k + 2]);
                    pairs.push((ids[2 * k] as u32, ids[2 * k + 1] as u32, h));
                }
                for k in 0..nw {
                    let h = Vec3::new(hw[3 * k], hw[3 * k + 1], hw[3 * k + 2]);
                    walls.push((keys[3 * k] as u32, keys[3 * k + 1] as u16, keys[3 * k + 2] as u16, h));
                }
            }
        }
        pairs.sort_unstable_by_key(|e| (e.0, e.1));
        walls.sort_unstable_by_key(|e| (e.0, e.1, e.2));
        (pairs, walls)
    }

    /// Continues a run over ranks from a state of [`Self::state_of_run`] (written on any
    /// number of ranks), refusing one written by one process, of another format, particle
    /// count, wall count, grid or time step; everything is read and checked before anything
    /// changes. A collective.
    pub(super) fn restore_over_ranks(&mut self, state: &State) -> Result<()> {
        check_version(state)?;
        if state.integer(RUN_OVER_RANKS, Some(1)).is_err() {
            return Err(DemError::invalid(
                "checkpoint",
                "written by one process",
                "a checkpoint written over ranks (any number), or a run in one process",
            ));
        }
        self.check_time_step(state)?;
        let layer = self.ranks.as_ref().expect("a rank layer");
        let n_scene = layer.scene_particles;
        let whole = Particles::read_state(state, n_scene)?;
        let n = whole.len();
        let lost = read_lost(state, n, n_scene)?;
        let walls = self.walls.len();
        let carried = read_run_histories(state, n_scene, &self.walls)?;
        let skin = state.scalar("neighbor_skin")?;
        if skin != self.neighbors.skin() {
            return Err(DemError::invalid(
                "checkpoint",
                format!("skin {skin:e} m where this scene has {:e} m", self.neighbors.skin()),
                "a checkpoint of this scene with its settings",
            ));
        }
        let builds = state.count("neighbor_builds")?;
        let loads = state.real("wall_load", Some(6 * walls))?;
        let (gas_force, gas) = self.read_gas(state, n)?;
        let time = state.scalar("time")?;
        let steps = state.count("steps")?;
        // The cuts the run had on as many ranks; on others placed anew for the restored
        // particles (every rank alike).
        let layer = self.ranks.as_ref().expect("a rank layer");
        let d = &layer.decomposition;
        let positions: Vec<[f64; 3]> = whole.position.iter().map(|x| d.wrap([x[0], x[1], x[2]])).collect();
        let written = state.count(RUN_OVER_RANKS)? as usize;
        let decomposition = if written == layer.comm.size() {
            d.with_cuts(state.real("run_cuts", None)?)
                .ok_or_else(|| damaged("run_cuts", format!("not the cuts of {written} ranks here")))?
        } else {
            d.rebalanced(
                layer.grain,
                layer.reach,
                &mut RankParticles::new(&SingleProcess, &positions),
            )
            .ok_or_else(|| {
                DemError::invalid(
                    "checkpoint",
                    "particles the ranks cannot be cut between",
                    "a checkpoint of this scene",
                )
            })?
        };

        // Everything read and checked: put it in place.
        let rank = layer.comm.rank();
        let mine: Vec<u32> = (0..n as u32)
            .filter(|&k| decomposition.owner(positions[k as usize]) == rank)
            .collect();
        let mut particles = whole;
        for (x, w) in particles.position.iter_mut().zip(&positions) {
            *x = Vec3::new(w[0], w[1], w[2]);
        }
        particles.permute(&mine);
        let count = particles.len();
        let reach = layer.reach;
        let layer = self.ranks.as_mut().expect("a rank layer");
        layer.neighbours = halo::neighbours(&decomposition, rank, reach);
        layer.decomposition = decomposition;
        layer.ghost = vec![false; count];
        layer.shift = vec![[0; 3]; count];
        layer.sends = vec![Vec::new(); layer.neighbours.len()];
        layer.receives = vec![Vec::new(); layer.neighbours.len()];
        layer.restored = Some(carried);
        // The lost record and the loads are the run's: rank 0 holds them, the others none, so
        // that the run's sums are as saved.
        let first = rank == 0;
        self.lost = if first { lost } else { Vec::new() };
        self.wall_loads = (loads.chunks_exact(6))
            .map(|c| WallLoad {
                force: Vec3::new(c[0], c[1], c[2]) * if first { 1.0 } else { 0.0 },
                torque: Vec3::new(c[3], c[4], c[5]) * if first { 1.0 } else { 0.0 },
            })
            .collect();
        if let (Some(g), Some((saved, interval, since))) = (&mut self.gas, gas) {
            g.solver.restore(saved);
            (g.interval, g.since) = (interval, since);
            g.run_ids = if gas_force.is_empty() {
                Vec::new()
            } else {
                particles_ids_ascending(state)?
            };
            g.run_force = gas_force;
            g.run_entry = entries_of_ids(&g.run_ids);
            g.held_force.clear();
        }
        self.particles = particles;
        self.neighbors
            .forget(&self.particles.position, builds.saturating_sub(1));
        self.time = time;
        self.steps = steps;
        let pl = &mut self.placement;
        pl.now = self.walls.iter().map(|w| w.motion.pose(self.time)).collect();
        self.workspace.pairs.inputs.fill(&self.particles);
        // The lists built anew with the restored histories (the ghosts exchanged, the held gas
        // forces taken by id, the walls' placement at the build).
        let pool = self.pool.clone();
        pool.install(|| self.rebuild_neighbors());
        Ok(())
    }
}

fn xyz(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The stable ids of a state's particles, ascending (as a state over ranks holds them).
fn particles_ids_ascending(state: &State) -> Result<Vec<u32>> {
    let ids = state.integer("particle_id", None)?;
    if ids.windows(2).any(|w| w[0] >= w[1]) {
        return Err(damaged("particle_id", "not ascending".to_string()));
    }
    Ok(ids.iter().map(|&i| i as u32).collect())
}

/// The contact histories of a state over ranks, checked: ids of the scene, walls and faces of
/// its walls.
fn read_run_histories(state: &State, n_scene: usize, walls: &[Wall]) -> Result<CarriedHistories> {
    let ids = state.small("run_pair_ids", None, n_scene as u64 - 1)?;
    if ids.len() % 2 != 0 {
        return Err(damaged("run_pair_ids", format!("{} values", ids.len())));
    }
    let pair_history = state.vectors("run_pair_history", Some(ids.len() / 2))?;
    let keys = state.integer("run_wall_keys", None)?;
    if keys.len() % 3 != 0 {
        return Err(damaged("run_wall_keys", format!("{} values", keys.len())));
    }
    let wall_history = state.vectors("run_wall_history", Some(keys.len() / 3))?;
    let mut carried = CarriedHistories::default();
    for (k, h) in pair_history.iter().enumerate() {
        carried.pairs.insert((ids[2 * k], ids[2 * k + 1]), *h);
    }
    for (k, h) in wall_history.iter().enumerate() {
        let (id, w, f) = (keys[3 * k], keys[3 * k + 1], keys[3 * k + 2]);
        let known = (w as usize) < walls.len() && (f as usize) < walls[w as usize].faces().len();
        if id as usize >= n_scene || !known {
            return Err(damaged(
                "run_wall_keys",
                format!("entry {k}: particle {id}, wall {w}, face {f}"),
            ));
        }
        carried.walls.insert((id as u32, w as u16, f as u16), *h);
    }
    Ok(carried)
}
