//! The whole run as each rank's caller reads it (docs/parallel.md §5): per-particle arrays by
//! stable id over every rank's own particles, the particle count, the wall loads, the
//! diagnostics and the lost-particle record summed or gathered over the ranks in rank order —
//! the same answer on every rank, and on one rank exactly what the simulation holds. These are
//! collectives in a run over ranks: every rank calls them in the same sequence.

use super::*;
use crate::parallel::comm::{all_max_f64, all_sum_f64, all_sum_u64, Message};

impl Simulation {
    /// Rows of `K` numbers per own particle, in ascending order of stable id over every rank
    /// (ids as they are; the values as `row(slot)` gives them).
    pub(super) fn rows_of_run<const K: usize>(&self, row: impl Fn(usize) -> [f64; K]) -> (Vec<u32>, Vec<[f64; K]>) {
        let p = &self.particles;
        let Some(layer) = &self.ranks else {
            let slots = p.slots_by_id();
            return (
                slots.iter().map(|&s| p.id[s]).collect(),
                slots.iter().map(|&s| row(s)).collect(),
            );
        };
        let own: Vec<usize> = (0..p.len()).filter(|&s| !layer.ghost[s]).collect();
        let mut m = Message::from_u64(&[own.len() as u64]);
        m.put_u64(&own.iter().map(|&s| p.id[s] as u64).collect::<Vec<_>>());
        m.put_f64(&own.iter().flat_map(|&s| row(s)).collect::<Vec<_>>());
        let mut all: Vec<(u32, [f64; K])> = Vec::new();
        for part in layer.comm.all_gather(&m.bytes) {
            let mut part = Message::new(part);
            let n = part.u64s(1)[0] as usize;
            let ids = part.u64s(n);
            let values = part.f64s(K * n);
            for (k, &id) in ids.iter().enumerate() {
                let mut r = [0.0; K];
                r.copy_from_slice(&values[K * k..K * (k + 1)]);
                all.push((id as u32, r));
            }
        }
        all.sort_unstable_by_key(|&(id, _)| id);
        all.into_iter().unzip()
    }

    /// Stable ids of every particle of the run, ascending.
    pub fn ids_of_run(&self) -> Vec<u32> {
        match &self.ranks {
            None => self.particles.ids_ascending(),
            Some(_) => self.rows_of_run(|_| [0.0; 0]).0,
        }
    }

    /// `field` (one vector per slot of this rank) for every particle of the run, in ascending
    /// order of stable id.
    pub fn vectors_of_run(&self, field: &[Vec3]) -> Vec<Vec3> {
        match &self.ranks {
            None => self.particles.by_id(field),
            Some(_) => (self.rows_of_run(|s| field[s].into()).1.into_iter())
                .map(Vec3::from)
                .collect(),
        }
    }

    /// `field` (one number per slot of this rank) for every particle of the run, in ascending
    /// order of stable id.
    pub fn scalars_of_run(&self, field: &[f64]) -> Vec<f64> {
        match &self.ranks {
            None => self.particles.by_id(field),
            Some(_) => self.rows_of_run(|s| [field[s]]).1.into_iter().map(|[v]| v).collect(),
        }
    }

    /// `flag(slot)` for every particle of the run, in ascending order of stable id.
    pub fn flags_of_run(&self, flag: impl Fn(usize) -> bool) -> Vec<bool> {
        let rows = self.rows_of_run(|s| [if flag(s) { 1.0 } else { 0.0 }]).1;
        rows.into_iter().map(|[v]| v != 0.0).collect()
    }

    /// Particles in the run (on every rank together).
    pub fn particle_count_of_run(&self) -> usize {
        match &self.ranks {
            None => self.particles.len(),
            Some(layer) => {
                let own = layer.ghost.iter().filter(|&&g| !g).count() as u64;
                all_sum_u64(layer.comm.as_ref(), &[own])[0] as usize
            }
        }
    }

    /// The particles' load on each wall, summed over the ranks in rank order (each rank holds
    /// its own particles' contacts).
    pub fn wall_loads_of_run(&self) -> Vec<WallLoad> {
        let Some(layer) = &self.ranks else {
            return self.wall_loads.clone();
        };
        let local: Vec<f64> = (self.wall_loads.iter())
            .flat_map(|l| [l.force.x, l.force.y, l.force.z, l.torque.x, l.torque.y, l.torque.z])
            .collect();
        let total = all_sum_f64(layer.comm.as_ref(), &local);
        (total.chunks_exact(6))
            .map(|c| WallLoad {
                force: Vec3::new(c[0], c[1], c[2]),
                torque: Vec3::new(c[3], c[4], c[5]),
            })
            .collect()
    }

    /// The diagnostics of the whole run: energies, momentum and counts summed over the ranks in
    /// rank order, the largest overlaps over all (each rank counts its own particles, and each
    /// pair across ranks once, see [`Simulation::diagnostics`]).
    pub fn diagnostics_of_run(&self) -> Diagnostics {
        let d = self.diagnostics();
        let Some(layer) = &self.ranks else {
            return d;
        };
        let comm = layer.comm.as_ref();
        let sums = all_sum_f64(
            comm,
            &[
                d.kinetic_energy,
                d.rotational_energy,
                d.elastic_energy,
                d.gravitational_energy,
                d.momentum.x,
                d.momentum.y,
                d.momentum.z,
                d.mass_lost,
            ],
        );
        let counts = all_sum_u64(
            comm,
            &[
                d.pair_contacts as u64,
                d.wall_contacts as u64,
                d.particles_inside_walls as u64,
                d.particles_lost as u64,
            ],
        );
        let most = all_max_f64(comm, &[d.max_overlap, d.max_relative_overlap]);
        Diagnostics {
            kinetic_energy: sums[0],
            rotational_energy: sums[1],
            elastic_energy: sums[2],
            gravitational_energy: sums[3],
            momentum: Vec3::new(sums[4], sums[5], sums[6]),
            mass_lost: sums[7],
            pair_contacts: counts[0] as usize,
            wall_contacts: counts[1] as usize,
            particles_inside_walls: counts[2] as usize,
            particles_lost: counts[3] as usize,
            max_overlap: most[0],
            max_relative_overlap: most[1],
        }
    }

    /// The particles removed from the run because they left the domain, each once (recorded by
    /// the rank that removed it), by step and then id whatever the ranks (a rank removes the
    /// particles of one step in its slot order, which the ranks do not share).
    pub fn lost_of_run(&self) -> Vec<LostParticle> {
        let Some(layer) = &self.ranks else {
            let mut all = self.lost.clone();
            all.sort_by_key(|l| (l.step, l.id));
            return all;
        };
        let mut m = Message::from_u64(&[self.lost.len() as u64]);
        m.put_u64(&self.lost.iter().flat_map(|l| [l.id as u64, l.step]).collect::<Vec<_>>());
        let rows: Vec<f64> = (self.lost.iter())
            .flat_map(|l| {
                let (x, v) = (l.position, l.velocity);
                [l.time, x.x, x.y, x.z, v.x, v.y, v.z, l.mass]
            })
            .collect();
        m.put_f64(&rows);
        let mut all = Vec::new();
        for part in layer.comm.all_gather(&m.bytes) {
            let mut part = Message::new(part);
            let n = part.u64s(1)[0] as usize;
            let keys = part.u64s(2 * n);
            let values = part.f64s(8 * n);
            for k in 0..n {
                let v = &values[8 * k..8 * (k + 1)];
                all.push(LostParticle {
                    id: keys[2 * k] as u32,
                    step: keys[2 * k + 1],
                    time: v[0],
                    position: Vec3::new(v[1], v[2], v[3]),
                    velocity: Vec3::new(v[4], v[5], v[6]),
                    mass: v[7],
                });
            }
        }
        all.sort_unstable_by_key(|l| (l.step, l.id));
        all
    }
}

/// One rank's share of a run (see [`Simulation::ranks_of_run`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RankShare {
    /// Particles the rank owns.
    pub particles: usize,
    /// Ghosts it holds (copies of its neighbours' particles within reach).
    pub ghosts: usize,
    /// Particles that have migrated away from it so far.
    pub migrations: u64,
    /// Bytes it has sent to its neighbours so far.
    pub bytes_sent: u64,
    /// Wall time of its step stages so far \[s\].
    pub seconds: f64,
    /// Wall time of each step stage so far, in `Stage` order \[s\].
    pub stage_seconds: Vec<f64>,
}

impl Simulation {
    /// Every rank's share of the run, in rank order (one entry on one rank): for the run
    /// summary's load balance. A collective.
    pub fn ranks_of_run(&self) -> Vec<RankShare> {
        let (migrations, ghosts, bytes_sent) = self.rank_traffic();
        let stage_seconds: Vec<f64> = self.timers().elapsed.iter().map(|d| d.as_secs_f64()).collect();
        let mine = RankShare {
            particles: self.particles.len() - ghosts,
            ghosts,
            migrations,
            bytes_sent,
            seconds: stage_seconds.iter().sum(),
            stage_seconds,
        };
        let Some(layer) = &self.ranks else {
            return vec![mine];
        };
        let mut m = Message::from_u64(&[mine.particles as u64, ghosts as u64, migrations, bytes_sent]);
        m.put_f64(&[mine.seconds]);
        m.put_f64(&mine.stage_seconds);
        (layer.comm.all_gather(&m.bytes).into_iter())
            .map(|part| {
                let mut part = Message::new(part);
                let c = part.u64s(4);
                RankShare {
                    particles: c[0] as usize,
                    ghosts: c[1] as usize,
                    migrations: c[2],
                    bytes_sent: c[3],
                    seconds: part.f64s(1)[0],
                    stage_seconds: part.f64s(mine.stage_seconds.len()),
                }
            })
            .collect()
    }
}

/// This rank's own particles as the gas reads them, the ghosts left out (in slot order): the
/// particle side of the gas over ranks, whose shares of the cell fields are summed over the
/// ranks before every rank steps the grid whole and alike (docs/parallel.md §4).
pub(crate) struct OwnParticles {
    /// The slot of each.
    pub(crate) slots: Vec<usize>,
    positions: Vec<Vec3>,
    velocities: Vec<Vec3>,
    radii: Vec<f64>,
    contacts: Vec<u32>,
    material: Vec<u16>,
}

impl OwnParticles {
    /// The gas's view of these particles, with the materials' coarse-grain ratios.
    pub(crate) fn view<'a>(&'a self, coarse_grain: &'a [f64]) -> ParticleView<'a> {
        ParticleView {
            positions: &self.positions,
            velocities: &self.velocities,
            radii: &self.radii,
            contacts: &self.contacts,
            material: &self.material,
            coarse_grain,
        }
    }
}

impl Simulation {
    /// This rank's own particles with their particle–particle contacts (`contacts` per slot;
    /// `None`: not known, and the view has none).
    pub(crate) fn own_particles_for_gas(&self, contacts: Option<&[u32]>) -> OwnParticles {
        let p = &self.particles;
        let ghost = self.ranks.as_ref().map(|layer| &layer.ghost);
        let slots: Vec<usize> = (0..p.len()).filter(|&s| !ghost.is_some_and(|g| g[s])).collect();
        OwnParticles {
            positions: slots.iter().map(|&s| p.position[s]).collect(),
            velocities: slots.iter().map(|&s| p.velocity[s]).collect(),
            radii: slots.iter().map(|&s| p.radius[s]).collect(),
            contacts: contacts.map_or(Vec::new(), |c| slots.iter().map(|&s| c[s]).collect()),
            material: slots.iter().map(|&s| p.material[s]).collect(),
            slots,
        }
    }

    /// Over ranks, after a gas step that wrote this rank's own particles' gas forces into
    /// their slots: every particle's by stable id (the run's, which every rebuild takes its
    /// slots' from as particles move between ranks), and each slot's from it. A collective.
    pub(crate) fn gas_forces_of_run(&mut self) {
        let Some(gas) = &self.gas else { return };
        let (ids, rows) = self.rows_of_run(|s| gas.held_force[s].into());
        if let Some(layer) = &mut self.ranks {
            let own = layer.ghost.iter().filter(|&&g| !g).count() as u64;
            layer.bytes_sent += own * (layer.comm.size() as u64 - 1) * (8 + 3 * 8);
        }
        let gas = self.gas.as_mut().expect("a gas");
        gas.run_entry = entries_of_ids(&ids);
        gas.run_ids = ids;
        gas.run_force = rows.into_iter().map(Vec3::from).collect();
        self.held_force_from_run();
    }

    /// Over ranks: each slot's held gas force from the run's, by stable id (after a gas step
    /// and after every rebuild, which moves particles between ranks and slots).
    pub(crate) fn held_force_from_run(&mut self) {
        let Some(gas) = self.gas.as_mut().filter(|g| !g.run_ids.is_empty()) else {
            return;
        };
        let (entry, force) = (&gas.run_entry, &gas.run_force);
        gas.held_force.clear();
        gas.held_force.extend((self.particles.id.iter()).map(|&id| {
            entry
                .get(id as usize)
                .filter(|&&k| k != u32::MAX)
                .map_or(Vec3::zeros(), |&k| force[k as usize])
        }));
    }
}

/// The entry of each stable id in `ids` (ascending, distinct), `u32::MAX` for the ids between
/// them that are not there: the index a lookup by id reads.
pub(crate) fn entries_of_ids(ids: &[u32]) -> Vec<u32> {
    let mut entry = vec![u32::MAX; ids.last().map_or(0, |&id| id as usize + 1)];
    for (k, &id) in ids.iter().enumerate() {
        entry[id as usize] = k as u32;
    }
    entry
}
