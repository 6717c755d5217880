//! A simulation that is one rank of several (docs/parallel.md §3; a gas grid is on every rank
//! whole, its work shared, §4). Each rank owns the particles whose centres lie in its box of the
//! decomposition and holds ghosts — copies of its neighbours' particles within reach — in the
//! same cell order, flagged. Every step, after the drift, each rank sends its neighbours the
//! state of the particles they hold as ghosts and all-gathers the step's bounds (so that every
//! rank decides the same rebuild); at a rebuild, particles that left its box migrate with their
//! contact histories and the ghosts are made anew.

use super::*;
use crate::dem::contact_rows::ContactInputs;
use crate::dem::neighbor::{BuildSources, CarriedHistories, NO_OLD_SLOT};
use crate::parallel::comm::{all_max_f64, Communicator, Message};
use crate::parallel::halo::{self, Sends};
use crate::parallel::Decomposition;
use std::collections::HashMap;

/// The imbalance (largest rank's particles over the mean) past which a rebuild rebalances.
pub const DEFAULT_REBALANCE_ABOVE: f64 = 1.1;

/// The transport a rank holds (the run's communicator).
pub type RankComm = Box<dyn Communicator + Send + Sync>;

/// What a rank of a decomposed run holds beyond its simulation.
pub(crate) struct RankLayer {
    pub(crate) comm: RankComm,
    pub(crate) decomposition: Decomposition,
    /// 2 r_max + skin \[m\]: the reach of a pair the lists can hold.
    pub(crate) reach: f64,
    /// Per slot: a ghost.
    pub(crate) ghost: Vec<bool>,
    /// Per slot: the image shift (periods per axis) a ghost was sent with; zero for an owned
    /// particle. With a periodic axis split, a rank may hold a particle and images of it: the
    /// id and the shift together name a slot.
    pub(crate) shift: Vec<[i8; 3]>,
    /// The ranks this one talks to (ascending).
    pub(crate) neighbours: Vec<usize>,
    /// Per neighbour (in `neighbours` order): the owned slots it holds as ghosts, with shifts.
    pub(crate) sends: Vec<Vec<halo::ImageSlot>>,
    /// Per neighbour: the ghost slots its per-step message fills, in its order.
    pub(crate) receives: Vec<Vec<u32>>,
    /// Particles that migrated away from this rank, in all.
    pub(crate) migrations: u64,
    /// Bytes this rank has sent to its neighbours, in all.
    pub(crate) bytes_sent: u64,
    /// Cuts lie on multiples of this from the domain's lower corner \[m\].
    pub(crate) grain: f64,
    /// At a rebuild the cuts move (a rebalance) when the largest rank owns more than this
    /// many times the mean.
    pub(crate) rebalance_above: f64,
    /// Rebalances so far.
    pub(crate) rebalances: u64,
    /// An error this rank found after its step's exchange (in the gather), raised at the next
    /// collective so that every rank stops at the same step: this one with the error, the
    /// others naming this rank.
    pub(crate) pending_error: Option<DemError>,
    /// The scene's particle count (the stable ids are 0 to it).
    pub(crate) scene_particles: usize,
    /// Contact histories restored from a checkpoint, by ids, for the next list build.
    pub(crate) restored: Option<CarriedHistories>,
}

impl std::fmt::Debug for RankLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RankLayer {{ rank: {} of {} }}", self.comm.rank(), self.comm.size())
    }
}

impl RankLayer {
    fn rank(&self) -> usize {
        self.comm.rank()
    }

    fn period(&self) -> [f64; 3] {
        self.decomposition.period()
    }
}

/// The numbers of one particle's per-step state: position, velocity, angular velocity, then its
/// contact rows of predicted velocity, surface spin and kick (4 each; within `step_n` the force
/// is not stored between the gather and the next drift, so the rows are sent as the drift wrote
/// them).
const STEP_STATE: usize = 21;

/// The three contact rows of slot `s` after its position row, as 12 numbers (before the first
/// rows are written, at the first build, those of its state with no kick).
fn rows_of_slot(rows: &ContactInputs, p: &Particles, s: usize) -> [f64; 12] {
    let written = if s < rows.velocity.len() {
        [rows.velocity[s], rows.surface_spin[s], rows.kick[s]]
    } else {
        let none = Vec3::zeros();
        let [_, v, w, k] = ContactInputs::rows_of(
            p.position[s],
            p.radius[s],
            p.velocity[s],
            p.angular_velocity[s],
            none,
            none,
        );
        [v, w, k]
    };
    let mut out = [0.0; 12];
    for (k, row) in written.iter().enumerate() {
        out[4 * k..4 * k + 4].copy_from_slice(&row.to_array());
    }
    out
}

/// Sets slot `s`'s contact rows: its position row from the particle, the others from `v`.
fn set_rows_from(rows: &mut ContactInputs, p: &Particles, s: usize, v: &[f64]) {
    rows.set_position(s, p.position[s], p.radius[s]);
    rows.velocity[s] = wide::f64x4::new([v[0], v[1], v[2], v[3]]);
    rows.surface_spin[s] = wide::f64x4::new([v[4], v[5], v[6], v[7]]);
    rows.kick[s] = wide::f64x4::new([v[8], v[9], v[10], v[11]]);
}

/// For each neighbour (in `neighbours` order), the contact rows (after the position row) of the
/// slots sent to it.
fn exchange_rows(
    comm: &dyn Communicator,
    rows: &ContactInputs,
    p: &Particles,
    neighbours: &[usize],
    sends: &[(usize, Vec<halo::ImageSlot>)],
) -> Vec<Vec<f64>> {
    let messages: Vec<(usize, Vec<u8>)> = neighbours
        .iter()
        .map(|&q| {
            let slots = sends.iter().find(|(r, _)| *r == q).map_or(&[][..], |(_, s)| &s[..]);
            let mut values = Vec::with_capacity(12 * slots.len());
            for &(s, _) in slots {
                values.extend_from_slice(&rows_of_slot(rows, p, s as usize));
            }
            (q, Message::from_f64(&values).bytes)
        })
        .collect();
    comm.exchange(&messages, neighbours)
        .into_iter()
        .map(|bytes| {
            let n = bytes.len() / 8;
            Message::new(bytes).f64s(n)
        })
        .collect()
}

impl Simulation {
    /// This simulation as rank `comm.rank()` of a run over `comm.size()` ranks: `input` is the
    /// whole scene (every rank passes the same), of which this rank keeps the particles in its
    /// box of the bisection (cuts on multiples of `grain` \[m\]) of the domain (the given one,
    /// else the gas box); the time step is the whole scene's. A gas grid is on every rank whole,
    /// its work shared (see [`Simulation::step_gas`]). Refused with more ranks than the domain has room for.
    pub fn new_rank(input: &ParticleInput, config: SimulationConfig, comm: RankComm, grain: f64) -> Result<Self> {
        // The whole scene is read and checked on every rank alike: a bad input is refused by
        // every rank with the same error, and a rank may own no particle at the start.
        let whole = Self::read_scene(input, &config)?;
        let skin = config.skin.unwrap_or(0.2 * whole.max_radius());
        let reach = 2.0 * whole.max_radius() + skin;
        let gas_box = config.gas.as_ref().map(|g| Domain {
            lower: g.grid.origin,
            upper: g.grid.upper(),
            periodic: [false; 3],
        });
        let domain = (config.domain.or(gas_box)).ok_or_else(|| {
            DemError::invalid(
                "domain",
                "none",
                "a domain box (or a gas, whose box is the domain) for a run over several ranks",
            )
        })?;
        let bounds = crate::parallel::Region {
            lower: [domain.lower[0], domain.lower[1], domain.lower[2]],
            upper: [domain.upper[0], domain.upper[1], domain.upper[2]],
        };
        let positions: Vec<[f64; 3]> = input.positions.clone();
        let decomposition = Decomposition::bisect(
            bounds,
            config.periodic,
            comm.size(),
            grain,
            reach,
            &mut crate::parallel::decomposition::RankParticles::new(&crate::parallel::SingleProcess, &positions),
        )
        .ok_or_else(|| {
            DemError::invalid(
                "ranks",
                format!(
                    "{} ranks in a domain {:?}..{:?}",
                    comm.size(),
                    bounds.lower,
                    bounds.upper
                ),
                format!("boxes at least 2 r_max + skin = {reach:.3e} m wide"),
            )
        })?;
        let rank = comm.rank();
        let mine: Vec<u32> = (0..input.positions.len() as u32)
            .filter(|&i| decomposition.owner(input.positions[i as usize]) == rank)
            .collect();
        // Periodic axes a cut crosses are the ranks' to wrap; the others stay each rank's own.
        // Along every periodic axis nothing leaves the domain.
        let periodic = config.periodic;
        let mut local_config = config;
        for a in 0..3 {
            if decomposition.splits(a) {
                local_config.periodic[a] = false;
            }
        }
        local_config.skin = Some(skin);
        let mut sim = Simulation::assemble_part(subset(&whole, &mine), Some(&whole), local_config)?;
        if let Some(d) = &mut sim.domain {
            d.periodic = periodic;
        }
        let neighbours = halo::neighbours(&decomposition, rank, reach);
        sim.ranks = Some(Box::new(RankLayer {
            comm,
            decomposition,
            reach,
            ghost: vec![false; sim.particles.len()],
            shift: vec![[0; 3]; sim.particles.len()],
            sends: vec![Vec::new(); neighbours.len()],
            receives: vec![Vec::new(); neighbours.len()],
            neighbours,
            migrations: 0,
            bytes_sent: 0,
            grain,
            rebalance_above: DEFAULT_REBALANCE_ABOVE,
            rebalances: 0,
            pending_error: None,
            scene_particles: input.positions.len(),
            restored: None,
        }));
        let pool = sim.pool.clone();
        pool.install(|| sim.initialise())?;
        Ok(sim)
    }

    /// The rank of this simulation and the number of ranks (0 of 1 without ranks).
    pub fn rank_and_size(&self) -> (usize, usize) {
        self.ranks.as_ref().map_or((0, 1), |r| (r.comm.rank(), r.comm.size()))
    }

    /// Refuses `what` (a field name) in a run over several ranks, which does not offer it yet
    /// (docs/parallel.md §5).
    pub fn refuse_over_ranks(&self, what: &str) -> Result<()> {
        match self.rank_and_size() {
            (_, 1) => Ok(()),
            (_, size) => Err(DemError::invalid(
                what,
                format!("asked of a run over {size} ranks"),
                "a run on one rank (over several ranks it is still to come, docs/parallel.md §5)",
            )),
        }
    }

    /// Rebalances of the decomposition so far (0 without ranks).
    pub fn rebalances(&self) -> u64 {
        self.ranks.as_ref().map_or(0, |r| r.rebalances)
    }

    /// Sets the imbalance — the largest rank's particles over the mean — past which a list
    /// rebuild moves the cuts (default [`DEFAULT_REBALANCE_ABOVE`]; infinity: never). Refused
    /// below 1 or not a number.
    pub fn set_rebalance_above(&mut self, ratio: f64) -> Result<()> {
        if ratio.is_nan() || ratio < 1.0 {
            return Err(DemError::invalid(
                "rebalance_above",
                format!("{ratio}"),
                "a ratio >= 1 (inf: never)",
            ));
        }
        if let Some(layer) = &mut self.ranks {
            layer.rebalance_above = ratio;
        }
        Ok(())
    }

    /// This rank's traffic so far: particles that migrated away, ghosts held now, bytes sent to
    /// its neighbours (zeros without ranks).
    pub fn rank_traffic(&self) -> (u64, usize, u64) {
        self.ranks.as_ref().map_or((0, 0, 0), |r| {
            (r.migrations, r.ghost.iter().filter(|&&g| g).count(), r.bytes_sent)
        })
    }

    /// Whether slot `slot` is a ghost (a copy of another rank's particle).
    pub fn is_ghost(&self, slot: usize) -> bool {
        self.ranks.as_ref().is_some_and(|r| r.ghost[slot])
    }

    /// Whether every rank answers yes (one rank alone: its answer).
    pub(super) fn all_ranks_agree(&self, yes: bool) -> bool {
        match &self.ranks {
            None => yes,
            Some(layer) => all_max_f64(layer.comm.as_ref(), &[if yes { 0.0 } else { 1.0 }])[0] == 0.0,
        }
    }

    /// The largest `value` over the ranks (one rank alone: its own).
    pub(super) fn largest_over_ranks(&self, value: f64) -> f64 {
        match &self.ranks {
            None => value,
            Some(layer) => all_max_f64(layer.comm.as_ref(), &[value])[0],
        }
    }

    /// An error found on this rank after its step's exchange is kept until the next collective
    /// (see [`RankLayer::pending_error`]); one rank alone returns it at once.
    pub(super) fn hold_for_ranks(&mut self, error: DemError) -> Result<()> {
        match &mut self.ranks {
            None => Err(error),
            Some(layer) => {
                layer.pending_error.get_or_insert(error);
                Ok(())
            }
        }
    }

    /// At the end of a batch of steps over ranks: an error any rank holds stops every rank (this
    /// one with its own error, the others naming the first rank that holds one).
    pub(super) fn raise_held_errors(&mut self) -> Result<()> {
        let Some(layer) = &mut self.ranks else { return Ok(()) };
        let held = layer.pending_error.is_some();
        let parts = layer.comm.all_gather(&[held as u8]);
        if let Some(e) = layer.pending_error.take() {
            return Err(e);
        }
        match parts.iter().position(|p| p[0] != 0) {
            None => Ok(()),
            Some(rank) => Err(remote_error(self.steps, rank)),
        }
    }

    /// The error held after this step's exchange, if this rank holds one.
    pub(super) fn take_held_error(&mut self) -> Option<DemError> {
        self.ranks.as_mut().and_then(|l| l.pending_error.take())
    }

    /// After the drift of a run over ranks: the ghosts take their owners' new state, and the
    /// step's bounds become every rank's (the same rebuild decision and checks on all).
    pub(super) fn exchange_after_drift(&mut self, mut bounds: DriftBounds) -> DriftBounds {
        let Some(layer) = self.ranks.as_mut() else {
            return bounds;
        };
        let p = &mut self.particles;
        let rows = &mut self.workspace.pairs.inputs;
        let period = layer.period();
        let messages: Vec<(usize, Vec<u8>)> = layer
            .neighbours
            .iter()
            .zip(&layer.sends)
            .map(|(&q, slots)| {
                let mut values = Vec::with_capacity(STEP_STATE * slots.len());
                for &(s, shift) in slots {
                    let s = s as usize;
                    for a in 0..3 {
                        values.push(p.position[s][a] + shift[a] as f64 * period[a]);
                    }
                    for field in [&p.velocity, &p.angular_velocity] {
                        values.extend_from_slice(field[s].as_slice());
                    }
                    values.extend_from_slice(&rows_of_slot(rows, p, s));
                }
                (q, Message::from_f64(&values).bytes)
            })
            .collect();
        layer.bytes_sent += messages.iter().map(|(_, m)| m.len() as u64).sum::<u64>();
        let received = layer.comm.exchange(&messages, &layer.neighbours);
        for (bytes, slots) in received.into_iter().zip(&layer.receives) {
            let values = Message::new(bytes).f64s(STEP_STATE * slots.len());
            for (k, &slot) in slots.iter().enumerate() {
                let v = &values[STEP_STATE * k..STEP_STATE * (k + 1)];
                let s = slot as usize;
                let vec = |o: usize| Vec3::new(v[o], v[o + 1], v[o + 2]);
                (p.position[s], p.velocity[s], p.angular_velocity[s]) = (vec(0), vec(3), vec(6));
                set_rows_from(rows, p, s, &v[9..]);
            }
        }
        // Every rank's bounds: the largest displacement and speed, the box, a non-finite value
        // anywhere (its own rank names the particle; the others report the rank).
        let x = &bounds;
        let local = [
            x.max_displacement_squared,
            x.max_speed_squared,
            if x.first_non_finite.is_some() || layer.pending_error.is_some() {
                1.0
            } else {
                0.0
            },
            -x.lower[0],
            -x.lower[1],
            -x.lower[2],
            x.upper[0],
            x.upper[1],
            x.upper[2],
        ];
        let all = all_max_f64(layer.comm.as_ref(), &local);
        bounds.max_displacement_squared = all[0];
        bounds.max_speed_squared = all[1];
        if all[2] > 0.0 && bounds.first_non_finite.is_none() {
            bounds.remote_non_finite = true;
        }
        bounds.lower = Vec3::new(-all[3], -all[4], -all[5]);
        bounds.upper = Vec3::new(all[6], all[7], all[8]);
        bounds
    }

    /// The rebuild of a rank: migrations, then new ghosts, then the lists over both.
    /// `kept`: the slots that stay (the others left the domain), ascending.
    pub(super) fn rebuild_on_ranks(&mut self, kept: Option<&[u32]>) {
        let layer = self.ranks.as_mut().expect("a rank layer");
        let rank = layer.rank();
        let p = &mut self.particles;
        // Owned particles wrapped into the split periodic axes' period.
        let owned: Vec<u32> = match kept {
            Some(k) => k.iter().copied().filter(|&s| !layer.ghost[s as usize]).collect(),
            None => (0..p.len() as u32).filter(|&s| !layer.ghost[s as usize]).collect(),
        };
        let mut wrapped = vec![false; p.len()];
        for &s in &owned {
            let x = &mut p.position[s as usize];
            let w = layer.decomposition.wrap([x[0], x[1], x[2]]);
            wrapped[s as usize] = w != [x[0], x[1], x[2]];
            *x = Vec3::new(w[0], w[1], w[2]);
        }
        // A wrap moves a particle by a period, so its images change shift and the slots the
        // histories carry through no longer match: those pairs' histories by ids.
        let mut carried = histories_across_wraps(&self.neighbors, p, &layer.ghost, &wrapped);
        if let Some(restored) = layer.restored.take() {
            carried.pairs.extend(restored.pairs);
            carried.walls.extend(restored.walls);
        }
        // The slot each stable id had at the last build (owned or ghost): histories carry
        // through it.
        let old_slot_of: HashMap<(u32, [i8; 3]), u32> =
            p.id.iter()
                .zip(&layer.shift)
                .enumerate()
                .map(|(s, (&id, &shift))| ((id, shift), s as u32))
                .collect();
        // A rebalance moves the cuts; particles may then go to any rank, not only neighbours.
        let partners = match rebalance(layer, p, &owned) {
            true => (0..layer.comm.size()).filter(|&q| q != rank).collect(),
            false => layer.neighbours.clone(),
        };
        // Migrations.
        let leaving = halo::leaving(&layer.decomposition, rank, &p.position, |s| {
            !layer.ghost[s] && owned.binary_search(&(s as u32)).is_ok()
        });
        let leaving_slots: std::collections::BTreeSet<u32> =
            leaving.iter().flat_map(|(_, s)| s.iter().copied()).collect();
        let sends: Sends = leaving
            .iter()
            .map(|(q, slots)| (*q, slots.iter().map(|&s| (s, [0i8; 3])).collect()))
            .collect();
        let histories = migrant_histories(&self.neighbors, p, &leaving, &partners);
        let rows = &self.workspace.pairs.inputs;
        let arrivals = halo::exchange_particles(layer.comm.as_ref(), p, &partners, &sends, [0.0; 3]);
        let arrival_rows = exchange_rows(layer.comm.as_ref(), rows, p, &partners, &sends);
        let carried_msgs = layer.comm.exchange(&histories, &partners);
        for bytes in carried_msgs {
            read_histories(&mut Message::new(bytes), &mut carried);
        }
        layer.migrations += leaving_slots.len() as u64;
        // The owned particles now: those that stayed, then those that arrived.
        let stay: Vec<u32> = owned.iter().copied().filter(|s| !leaving_slots.contains(s)).collect();
        let mut next = subset(p, &stay);
        let mut old_slot: Vec<u32> = stay.clone();
        let mut next_rows: Vec<[f64; 12]> = stay.iter().map(|&s| rows_of_slot(rows, p, s as usize)).collect();
        let twelve = |c: &[f64]| -> [f64; 12] { c.try_into().expect("12 numbers") };
        for ((a, _), r) in arrivals.iter().zip(&arrival_rows) {
            append(&mut next, a);
            old_slot.extend(
                a.id.iter()
                    .map(|&id| old_slot_of.get(&(id, [0; 3])).copied().unwrap_or(NO_OLD_SLOT)),
            );
            next_rows.extend(r.chunks_exact(12).map(twelve));
        }
        // Ghosts anew.
        let ghost_sends = halo::ghost_sends(&layer.decomposition, rank, &next.position, |_| true, layer.reach);
        let per_neighbour: Sends = layer
            .neighbours
            .iter()
            .map(|&q| {
                let slots = ghost_sends
                    .iter()
                    .find(|(r, _)| *r == q)
                    .map(|(_, s)| s.clone())
                    .unwrap_or_default();
                (q, slots)
            })
            .collect();
        let ghosts = halo::exchange_particles(
            layer.comm.as_ref(),
            &next,
            &layer.neighbours,
            &per_neighbour,
            layer.period(),
        );
        // The owned particles' rows, in `next`'s order, go with their ghosts.
        let mut owned_rows = ContactInputs::default();
        owned_rows.resize(next.len());
        for (s, r) in next_rows.iter().enumerate() {
            owned_rows.velocity[s] = wide::f64x4::new([r[0], r[1], r[2], r[3]]);
            owned_rows.surface_spin[s] = wide::f64x4::new([r[4], r[5], r[6], r[7]]);
            owned_rows.kick[s] = wide::f64x4::new([r[8], r[9], r[10], r[11]]);
        }
        let ghost_rows = exchange_rows(
            layer.comm.as_ref(),
            &owned_rows,
            &next,
            &layer.neighbours,
            &per_neighbour,
        );
        let mut ghost_ranges = Vec::with_capacity(ghosts.len());
        let mut next_shift = vec![[0i8; 3]; next.len()];
        for ((g, shifts), r) in ghosts.iter().zip(&ghost_rows) {
            let start = next.len();
            append(&mut next, g);
            next_shift.extend(shifts);
            old_slot.extend(
                g.id.iter()
                    .zip(shifts)
                    .map(|(&id, &shift)| old_slot_of.get(&(id, shift)).copied().unwrap_or(NO_OLD_SLOT)),
            );
            next_rows.extend(r.chunks_exact(12).map(twelve));
            ghost_ranges.push(start..next.len());
        }
        let mut ghost_flag = vec![false; next.len()];
        for r in &ghost_ranges {
            ghost_flag[r.clone()].iter_mut().for_each(|g| *g = true);
        }
        // One cell order over both, within a cell by stable id and image shift: the order
        // depends on the particles' state only, not on the slots they came from (so a restart
        // from a checkpoint builds the very lists the run built when it wrote it). The rows of
        // every slot from its state.
        let mut by_id: Vec<u32> = (0..next.len() as u32).collect();
        by_id.sort_unstable_by_key(|&k| (next.id[k as usize], next_shift[k as usize]));
        let sorted: Vec<Vec3> = by_id.iter().map(|&k| next.position[k as usize]).collect();
        let order: Vec<u32> = (self.neighbors.spatial_order(&sorted, next.max_radius()).into_iter())
            .map(|k| by_id[k as usize])
            .collect();
        next.permute(&order);
        let mut inverse = vec![0u32; order.len()];
        for (new, &o) in order.iter().enumerate() {
            inverse[o as usize] = new as u32;
        }
        let old_slot: Vec<u32> = order.iter().map(|&o| old_slot[o as usize]).collect();
        let ghost_flag: Vec<bool> = order.iter().map(|&o| ghost_flag[o as usize]).collect();
        layer.shift = order.iter().map(|&o| next_shift[o as usize]).collect();
        *p = next;
        let rows = &mut self.workspace.pairs.inputs;
        rows.resize(p.len());
        for (s, &o) in order.iter().enumerate() {
            set_rows_from(rows, p, s, &next_rows[o as usize]);
        }
        layer.sends = per_neighbour
            .iter()
            .map(|(_, slots)| slots.iter().map(|&(s, shift)| (inverse[s as usize], shift)).collect())
            .collect();
        layer.receives = ghost_ranges
            .iter()
            .map(|r| r.clone().map(|k| inverse[k]).collect())
            .collect();
        layer.ghost = ghost_flag;
        let placed = step::place(&self.walls, &self.placement.now);
        self.neighbors.build_from(
            &self.particles,
            &placed,
            BuildSources {
                old_slot: &old_slot,
                ghost: &self.ranks.as_ref().expect("a rank layer").ghost,
                carried: Some(&carried),
            },
        );
    }
}

/// Moves the cuts of `layer`'s decomposition when its ranks' owned particles (`owned`: this
/// rank's slots) are out of balance past [`RankLayer::rebalance_above`] (a collective: every
/// rank decides alike); the face neighbours follow the new cuts. Whether it moved them.
fn rebalance(layer: &mut RankLayer, p: &Particles, owned: &[u32]) -> bool {
    let counts = layer.comm.all_gather(&(owned.len() as u64).to_le_bytes());
    let counts: Vec<f64> = (counts.iter())
        .map(|c| u64::from_le_bytes(c[..8].try_into().expect("8 bytes")) as f64)
        .collect();
    let mean = counts.iter().sum::<f64>() / counts.len() as f64;
    let largest = counts.iter().copied().fold(0.0, f64::max);
    if mean == 0.0 || largest <= layer.rebalance_above * mean {
        return false;
    }
    let positions: Vec<[f64; 3]> = (owned.iter())
        .map(|&s| {
            let x = p.position[s as usize];
            [x[0], x[1], x[2]]
        })
        .collect();
    let mut counter = crate::parallel::decomposition::RankParticles::new(layer.comm.as_ref(), &positions);
    let Some(moved) = layer.decomposition.rebalanced(layer.grain, layer.reach, &mut counter) else {
        return false;
    };
    if moved == layer.decomposition {
        return false;
    }
    layer.decomposition = moved;
    layer.neighbours = halo::neighbours(&layer.decomposition, layer.rank(), layer.reach);
    layer.rebalances += 1;
    true
}

/// The error of a rank stopped by another rank's (which names the particle).
fn remote_error(steps: u64, rank: usize) -> DemError {
    DemError::Unstable {
        step: steps,
        stage: "contact forces and kick",
        detail: format!("rank {rank} found a non-finite value (its error names the particle)"),
    }
}

/// The particles of `p` at `slots`, in that order.
fn subset(p: &Particles, slots: &[u32]) -> Particles {
    let mut out = p.clone();
    out.permute(slots);
    out
}

/// Appends the particles of `more` to `p`.
fn append(p: &mut Particles, more: &Particles) {
    p.id.extend(&more.id);
    p.position.extend(&more.position);
    p.velocity.extend(&more.velocity);
    p.angular_velocity.extend(&more.angular_velocity);
    p.force.extend(&more.force);
    p.torque.extend(&more.torque);
    p.radius.extend(&more.radius);
    p.mass.extend(&more.mass);
    p.inverse_mass.extend(&more.inverse_mass);
    p.inverse_inertia.extend(&more.inverse_inertia);
    p.material.extend(&more.material);
}

/// For each neighbour (in `neighbours` order), a message of the contact histories of the
/// particles leaving for it: every pair of each (partner's id, history from the leaving
/// particle's side) and every wall entry (wall, face, history).
fn migrant_histories(
    lists: &NeighborList,
    p: &Particles,
    leaving: &[(usize, Vec<u32>)],
    neighbours: &[usize],
) -> Vec<(usize, Vec<u8>)> {
    let mut destination: HashMap<u32, usize> = HashMap::new();
    for (q, slots) in leaving {
        for &s in slots {
            destination.insert(s, *q);
        }
    }
    let mut pairs: HashMap<usize, Vec<f64>> = HashMap::new();
    let mut walls: HashMap<usize, Vec<f64>> = HashMap::new();
    let n = lists.pair_start.len().saturating_sub(1);
    for i in 0..n {
        for q in lists.pair_start[i] as usize..lists.pair_start[i + 1] as usize {
            let j = lists.pair_partner[q] as usize;
            let h = lists.pair_history[q];
            for (me, other, sign) in [(i, j, 1.0), (j, i, -1.0)] {
                if let Some(&to) = destination.get(&(me as u32)) {
                    let e = pairs.entry(to).or_default();
                    e.extend_from_slice(&[
                        p.id[me] as f64,
                        p.id[other] as f64,
                        sign * h[0],
                        sign * h[1],
                        sign * h[2],
                    ]);
                }
            }
        }
        if let Some(&to) = destination.get(&(i as u32)) {
            for k in lists.wall_start[i] as usize..lists.wall_start[i + 1] as usize {
                let h = lists.wall_history[k];
                let e = walls.entry(to).or_default();
                e.extend_from_slice(&[
                    p.id[i] as f64,
                    lists.wall_index[k] as f64,
                    lists.wall_face[k] as f64,
                    h[0],
                    h[1],
                    h[2],
                ]);
            }
        }
    }
    neighbours
        .iter()
        .map(|&q| {
            let (pv, wv) = (
                pairs.remove(&q).unwrap_or_default(),
                walls.remove(&q).unwrap_or_default(),
            );
            let mut m = Message::from_u64(&[(pv.len() / 5) as u64, (wv.len() / 6) as u64]);
            m.put_f64(&pv);
            m.put_f64(&wv);
            (q, m.bytes)
        })
        .collect()
}

/// Reads a [`migrant_histories`] message into `carried`.
/// The histories of this rank's old pairs that a wrap at this rebuild may leave without a
/// matching slot (one particle wrapped here, or a ghost whose owner may have wrapped it), by
/// stable ids: a pair of particles touches through one image only (a periodic box is at
/// least three neighbour cells long), so the ids name the contact whatever its images.
fn histories_across_wraps(lists: &NeighborList, p: &Particles, ghost: &[bool], wrapped: &[bool]) -> CarriedHistories {
    let mut carried = CarriedHistories::default();
    let moved = |s: usize| ghost[s] || wrapped[s];
    let n = lists.pair_start.len().saturating_sub(1).min(p.len());
    for i in 0..n {
        for q in lists.pair_start[i] as usize..lists.pair_start[i + 1] as usize {
            let j = lists.pair_partner[q] as usize;
            if moved(i) || moved(j) {
                carried.pairs.insert((p.id[i], p.id[j]), lists.pair_history[q]);
            }
        }
    }
    carried
}

/// Adds the histories of one neighbour's message (see [`migrant_histories`]) to `carried`,
/// keeping those this rank already holds for the same pair.
fn read_histories(m: &mut Message, carried: &mut CarriedHistories) {
    let counts = m.u64s(2);
    let pv = m.f64s(5 * counts[0] as usize);
    let wv = m.f64s(6 * counts[1] as usize);
    for e in pv.chunks_exact(5) {
        let (a, b) = (e[0] as u32, e[1] as u32);
        if !carried.pairs.contains_key(&(b, a)) {
            carried.pairs.entry((a, b)).or_insert(Vec3::new(e[2], e[3], e[4]));
        }
    }
    for e in wv.chunks_exact(6) {
        carried
            .walls
            .insert((e[0] as u32, e[1] as u16, e[2] as u16), Vec3::new(e[3], e[4], e[5]));
    }
}
