//! Force stages: every pair of the Verlet list is evaluated once, in parallel over fixed
//! blocks of first particles ([`crate::dem::neighbor::block_size`]); a block sums its pairs'
//! forces into its own particles one pair after the other and leaves the results of pairs
//! whose partner lies in a later block in a per-pair buffer. Each particle then gathers those,
//! adds gravity and its wall contacts, and takes the second half kick. Fixed blocks and
//! fixed orders make the result bit-identical for any thread count.
//!
//! (Size: the stage is about 460 lines; the rest of the file is its tests.)

use crate::dem::contact::{
    dashpot_window_weight, dashpot_window_weight_at_start, effective_mass, normal_damping, pair_slip_increment,
    SpringDashpot,
};
use crate::dem::contact_rows::{transpose, ContactInputs, KICK_ROW_SIGNS};
use crate::dem::material::PairTable;
use crate::dem::neighbor::NeighborList;
use crate::dem::particles::Particles;
use crate::determinism::{block_size, split_at_bounds, CHUNK};
use crate::lanes::Vec3;
use crate::lanes::{lane, pack, V3};
use rayon::prelude::*;
use wide::f64x4;
/// The result of one pair, as the gather reads it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairResult {
    /// Force of the pair on its first particle \[N\] (the partner gets the opposite).
    pub force: Vec3,
    /// n × F_t of the pair \[N\]: torque −r (n × F_t) on either particle.
    pub normal_cross_tangential: Vec3,
}

/// Scratch of the force stages (never saved; rebuilt with the lists and every step).
#[derive(Debug, Clone, Default)]
pub struct PairBuffers {
    /// This step's result of each pair whose partner lies in a later block, by its cross
    /// slot ([`NeighborList::cross_slot`]); the others are summed in place, into `sums`.
    pub results: Vec<PairResult>,
    /// Per slot: Σ ±F over the pairs of its own block \[N\] (`force`) and Σ n × F_t
    /// (`normal_cross_tangential`).
    pub sums: Vec<PairResult>,
    /// Normal dashpot η = 2ζ sqrt(m* k) of each pair \[N s/m\], set by [`pair_damping`];
    /// empty when every pair has the same η (`single_damping`).
    pub damping: Vec<f64>,
    /// The one η of every pair \[N s/m\] when all particles share a material and a mass (a
    /// monodisperse powder, set by [`pair_damping`]): the kernel splats it instead of reading
    /// it per contact, and the lists carry no per-pair array for it.
    pub single_damping: Option<f64>,
    /// The one law of every pair when all particles share a material (set by
    /// [`pair_damping`]): the kernel then splats it instead of looking it up per contact.
    pub single_law: Option<crate::dem::material::PairLaw>,
    /// Per-particle inputs of the contact kernel (four 32-byte rows each), written by every
    /// half kick and drift: the one copy of the predicted velocities.
    pub inputs: ContactInputs,
    /// Whether [`pair_forces`] keeps each pair's result in `record` (per-contact output).
    pub recording: bool,
    /// The last evaluation's result of every pair of the lists, in pair order (zero for a
    /// pair out of contact); empty unless `recording`.
    pub record: Vec<PairResult>,
}

/// Computes the normal dashpot η of every pair of the lists (after each rebuild): it depends
/// only on the two masses and materials, so the step loop need not take square roots for it.
pub fn pair_damping(particles: &Particles, neighbors: &NeighborList, laws: &PairTable, buffers: &mut PairBuffers) {
    let n = particles.len();
    let (inv_m, mat) = (&particles.inverse_mass, &particles.material);
    buffers.results.clear();
    buffers
        .results
        .resize(neighbors.cross_pair.len(), PairResult::default());
    let first = mat.first().copied().unwrap_or(0);
    buffers.single_law = mat
        .iter()
        .all(|&m| m == first)
        .then(|| *laws.get(first as usize, first as usize));
    // Every pair's η from the same formula and the same inputs: the same bits as per pair.
    let first_inv_m = inv_m.first().copied().unwrap_or(0.0);
    buffers.single_damping = buffers
        .single_law
        .filter(|_| inv_m.iter().all(|&m| m == first_inv_m))
        .map(|law| normal_damping(&law, effective_mass(first_inv_m, first_inv_m)));
    if buffers.single_damping.is_some() {
        buffers.damping.clear();
        return;
    }
    buffers.damping.resize(neighbors.pair_count(), 0.0);
    let bounds = &neighbors.pair_chunk_bounds;
    split_at_bounds(&mut buffers.damping, bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(c, damping)| {
            let offset = bounds[c];
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                for q in neighbors.pair_start[i] as usize..neighbors.pair_start[i + 1] as usize {
                    let j = neighbors.pair_partner[q] as usize;
                    let law = laws.get(mat[i] as usize, mat[j] as usize);
                    damping[q - offset] = normal_damping(law, effective_mass(inv_m[i], inv_m[j]));
                }
            }
        });
}

impl PairBuffers {
    /// The normal dashpot η of pair `q` \[N s/m\] (see [`pair_damping`]).
    pub fn damping_of(&self, q: usize) -> f64 {
        self.single_damping.unwrap_or_else(|| self.damping[q])
    }
}

/// Evaluates the linear spring–dashpot law (see [`spring_dashpot_contact`]) for every pair of
/// the list at positions x(t+Δt) \[m\] and predicted velocities v*, ω* \[m/s, rad/s\] (the
/// rows of `buffers.inputs`), and
/// updates the pair histories. A pair that does not overlap has its history erased (end of
/// contact) and gets zero force, except within half a step of touching, where the dashpot acts
/// with its window weight ([`dashpot_window_weight`]). `max_speed` \[m/s\] bounds |v*| of every
/// particle, so pairs farther apart than Δt · `max_speed` skip that test. `at_start`: the
/// evaluation at t = 0, whose window is the first half step only
/// ([`dashpot_window_weight_at_start`]).
///
/// Length: the block outputs are split and handed to the parallel blocks here, each block
/// monomorphised for its case (periodic images, contact recording).
pub fn pair_forces(
    particles: &Particles,
    neighbors: &mut NeighborList,
    laws: &PairTable,
    time_step: f64,
    max_speed: f64,
    at_start: bool,
    buffers: &mut PairBuffers,
) {
    debug_assert_eq!(buffers.results.len(), neighbors.cross_pair.len());
    debug_assert_eq!(buffers.inputs.position_radius.len(), particles.len());
    let n = particles.len();
    let block = block_size(n);
    buffers.sums.resize(n, PairResult::default());
    let bounds = &neighbors.pair_block_bounds;
    let histories = split_at_bounds(&mut neighbors.pair_history, bounds);
    let results = split_at_bounds(&mut buffers.results, &neighbors.cross_block_bounds);
    if buffers.recording {
        buffers.record.clear();
        buffers
            .record
            .resize(neighbors.pair_partner.len(), PairResult::default());
    } else {
        buffers.record.clear();
    }
    let mut records: Vec<Option<&mut [PairResult]>> = if buffers.recording {
        split_at_bounds(&mut buffers.record, bounds)
            .into_iter()
            .map(Some)
            .collect()
    } else {
        (0..histories.len()).map(|_| None).collect()
    };
    let cross_slot = &neighbors.cross_slot;
    let cross_bounds = &neighbors.cross_block_bounds;
    let damping = &buffers.damping;
    let chunk = PairChunkInputs {
        particles,
        inputs: &buffers.inputs,
        start: &neighbors.pair_start,
        partner: &neighbors.pair_partner,
        images: &neighbors.pair_image,
        shift_rows: neighbors.periodicity.shift_rows().map(f64x4::new),
        laws,
        single_law: buffers.single_law.as_ref().map(SpringDashpot::of),
        single_damping: buffers.single_damping,
        time_step,
        window: time_step * max_speed,
        at_start,
    };
    histories
        .into_par_iter()
        .zip(results)
        .zip(buffers.sums.par_chunks_mut(block))
        .zip(records.par_iter_mut())
        .enumerate()
        .for_each(|(b, (((hist, out), sums), record))| {
            let offset = bounds[b];
            let damping = if damping.is_empty() {
                damping
            } else {
                &damping[offset..offset + hist.len()]
            };
            let block = BlockOutput {
                first: b * block,
                cross_slot: &cross_slot[offset..offset + hist.len()],
                hist,
                cross_offset: cross_bounds[b],
                out,
                sums,
                record: record.as_deref_mut(),
            };
            // Monomorphised per case, so that the usual run (no periodic images, no
            // recording) carries neither test in its inner loop.
            match (chunk.images.is_empty(), block.record.is_some()) {
                (true, false) => pair_block::<false, false>(&chunk, damping, block),
                (false, false) => pair_block::<true, false>(&chunk, damping, block),
                (true, true) => pair_block::<false, true>(&chunk, damping, block),
                (false, true) => pair_block::<true, true>(&chunk, damping, block),
            }
        });
}

/// Read-only inputs of [`pair_block`].
struct PairChunkInputs<'a> {
    particles: &'a Particles,
    inputs: &'a ContactInputs,
    start: &'a [u32],
    partner: &'a [u32],
    /// Image code of each pair's partner (periodic domains; see [`NeighborList::pair_image`]).
    images: &'a [u8],
    /// The partner's shift (x, y, z, 0) \[m\] by image code.
    shift_rows: [f64x4; 27],
    laws: &'a PairTable,
    single_law: Option<SpringDashpot<f64>>,
    /// η of every pair when they share one (`damping` is then empty).
    single_damping: Option<f64>,
    time_step: f64,
    window: f64,
    at_start: bool,
}

/// Contacts gathered before they are evaluated four at a time.
const BATCH: usize = 64;

/// The pairs of the block of particles `first..first + sums.len()` of `block`, whose slices
/// hold exactly its pairs. Forces are summed into `sums` pair after pair (partners in the
/// block get theirs there too); a pair whose partner lies beyond the block leaves its result
/// in `out`, at its cross slot.
///
/// A first pass tests distances (scalar, cheap) and erases pairs that are out of reach; pairs
/// within reach are collected and evaluated four at a time by the lane kernel
/// ([`SpringDashpot`]'s [`ContactLaw::evaluate`](crate::dem::contact::ContactLaw::evaluate)), which gives each pair the same bits as a one-at-a-time evaluation.
/// `PERIODIC`: the partners act from their images (x_j + s L, see [`Periodicity`]).
#[inline(never)]
fn pair_block<const PERIODIC: bool, const RECORD: bool>(
    a: &PairChunkInputs<'_>,
    damping: &[f64],
    mut block: BlockOutput<'_>,
) {
    let xr = &a.inputs.position_radius;
    let first = block.first;
    let offset = a.start[first] as usize;
    let last = first + block.sums.len();
    block.sums.fill(PairResult::default());
    // Whether a pair is within reach is a coin toss in a dense bed, so the test sorts pairs
    // into the two batches without a branch (a mispredicted branch costs more than the test).
    let mut batch = [(0u32, 0u32, 0u32); BATCH];
    let mut len = 0;
    let mut far = [(0u32, 0u32); BATCH];
    let mut far_len = 0;
    let mut q = 0;
    for i in first..last {
        let [xi, yi, zi, ri] = xr[i].to_array();
        let end = a.start[i + 1] as usize - offset;
        while q < end {
            let j = a.partner[q + offset] as usize;
            let [xj, yj, zj, rj] = if PERIODIC {
                (xr[j] + a.shift_rows[a.images[q + offset] as usize]).to_array()
            } else {
                xr[j].to_array()
            };
            let reach = ri + rj + a.window;
            let (dx, dy, dz) = (xi - xj, yi - yj, zi - zj);
            let within = dx * dx + dy * dy + dz * dz < reach * reach;
            batch[len] = (i as u32, j as u32, q as u32);
            far[far_len] = (j as u32, q as u32);
            len += usize::from(within);
            far_len += usize::from(!within);
            if len == BATCH {
                contact_batch::<PERIODIC, RECORD>(a, &batch[..len], damping, &mut block);
                len = 0;
            }
            if far_len == BATCH {
                block.out_of_reach(&far[..far_len]);
                far_len = 0;
            }
            q += 1;
        }
    }
    contact_batch::<PERIODIC, RECORD>(a, &batch[..len], damping, &mut block);
    block.out_of_reach(&far[..far_len]);
}

/// Where [`pair_block`] puts its results.
struct BlockOutput<'a> {
    /// The block's first slot.
    first: usize,
    /// The block's pair histories.
    hist: &'a mut [Vec3],
    /// The cross slot of each of the block's pairs ([`NeighborList::cross_slot`]).
    cross_slot: &'a [u32],
    /// The block's first cross slot.
    cross_offset: usize,
    /// The results of the block's cross-block pairs, by cross slot from `cross_offset`.
    out: &'a mut [PairResult],
    /// The block's per-slot sums.
    sums: &'a mut [PairResult],
    /// Where each of the block's pairs' results is kept, when recording.
    record: Option<&'a mut [PairResult]>,
}

impl BlockOutput<'_> {
    /// Stores the result of pair `q` = (i, j): summed into i, and into j when j is in this
    /// block, else left in `out` for j's block.
    #[inline(always)]
    fn store<const RECORD: bool>(&mut self, i: usize, j: usize, q: usize, result: PairResult) {
        if RECORD {
            if let Some(record) = self.record.as_deref_mut() {
                record[q] = result;
            }
        }
        let si = &mut self.sums[i - self.first];
        si.force += result.force;
        si.normal_cross_tangential += result.normal_cross_tangential;
        match self.sums.get_mut(j - self.first) {
            Some(sj) => {
                sj.force -= result.force;
                sj.normal_cross_tangential += result.normal_cross_tangential;
            }
            None => self.out[self.cross_slot[q] as usize - self.cross_offset] = result,
        }
    }

    /// Pairs `(j, q)` out of reach: no force, and their contact (if any) has ended, so the
    /// history is erased.
    #[inline(always)]
    fn out_of_reach(&mut self, pairs: &[(u32, u32)]) {
        let end = self.first + self.sums.len();
        for &(j, q) in pairs {
            self.hist[q as usize] = Vec3::zeros();
            if j as usize >= end {
                self.out[self.cross_slot[q as usize] as usize - self.cross_offset] = PairResult::default();
            }
        }
    }
}

/// Evaluates the contacts `(i, j, pair)` of `batch` four at a time, their rows loaded and
/// transposed into lanes (the last group padded by repeating its last contact, whose copies
/// are not stored).
///
/// Indices come from the neighbour list, whose build guarantees `i, j < N` and pair indices
/// within this chunk's slices; they are checked in debug builds and read unchecked here (the
/// loads of this loop are a third of its instructions otherwise).
///
/// Length: the hot loop of the pair stage (loads, transpose, kinematics, the law, stores),
/// kept in one body so that the four lanes stay in registers from load to store; the law
/// itself is [`ContactLaw::evaluate`](crate::dem::contact::ContactLaw::evaluate).
#[inline(always)]
fn contact_batch<const PERIODIC: bool, const RECORD: bool>(
    a: &PairChunkInputs<'_>,
    batch: &[(u32, u32, u32)],
    damping: &[f64],
    block: &mut BlockOutput<'_>,
) {
    let mat = &a.particles.material[..];
    let ContactInputs {
        position_radius: xr,
        velocity: pv,
        surface_spin: ps,
        kick: pk,
    } = a.inputs;
    let n = xr.len();
    debug_assert!(mat.len() == n && pv.len() == n && ps.len() == n && pk.len() == n);
    let dt = f64x4::splat(a.time_step);
    let zero = f64x4::splat(0.0);
    // The spring's increment over the step (none at the start of a run) and the length of the
    // kick window its friction acts over.
    let (spring_dt, friction_window) = if a.at_start {
        (zero, f64x4::splat(0.5 * a.time_step))
    } else {
        (dt, dt)
    };
    let kick_signs = f64x4::new(KICK_ROW_SIGNS);
    let a_shift = &a.shift_rows;
    let pair_offset = a.start[block.first] as usize;
    // Lane 3 of a separation row: the sum of the radii, the other lanes the difference.
    let radius_lane = f64x4::new([0.0, 0.0, 0.0, 1.0]).simd_gt(zero);
    let single_law = a.single_law.as_ref().map(SpringDashpot::splat);
    for group in batch.chunks(4) {
        let idx: [(usize, usize, usize); 4] = std::array::from_fn(|l| {
            let (i, j, k) = group[l.min(group.len() - 1)];
            debug_assert!((i as usize) < n && (j as usize) < n && (k as usize) < block.hist.len());
            debug_assert!(a.single_damping.is_some() || (k as usize) < damping.len());
            (i as usize, j as usize, k as usize)
        });
        // SAFETY: every index was checked against the array lengths above (debug) and is
        // guaranteed in range by the neighbour-list build; hist, out and damping (unless
        // empty, and then unread) share length.
        let (sep, radius_sum, (dv, kick_dv_x), (spin, kick_spin_x), kick, h0, eta0, law) = unsafe {
            // Rows of the four contacts transposed into (x, y, z, w) lanes.
            let rows = |f: &dyn Fn(usize, usize, usize) -> f64x4| {
                let [x, y, z, w] = transpose(std::array::from_fn(|l| f(l, idx[l].0, idx[l].1)));
                (V3 { x, y, z }, w)
            };
            let images: [usize; 4] = if PERIODIC {
                idx.map(|(_, _, k)| *a.images.get_unchecked(pair_offset + k) as usize)
            } else {
                [0; 4]
            };
            let (sep, radius_sum) = rows(&|l, i, j| {
                let (a, mut b) = (*xr.get_unchecked(i), *xr.get_unchecked(j));
                if PERIODIC {
                    b += *a_shift.get_unchecked(images[l]);
                }
                radius_lane.select(a + b, a - b)
            });
            let dv = rows(&|_, i, j| *pv.get_unchecked(i) - *pv.get_unchecked(j));
            let spin = rows(&|_, i, j| *ps.get_unchecked(i) + *ps.get_unchecked(j));
            let kick = transpose(std::array::from_fn(|l| {
                let (i, j, _) = idx[l];
                *pk.get_unchecked(i) + *pk.get_unchecked(j) * kick_signs
            }));
            let h0 = pack(idx.map(|(_, _, k)| *block.hist.get_unchecked(k)));
            let eta0 = match a.single_damping {
                Some(eta) => f64x4::splat(eta),
                None => f64x4::new(idx.map(|(_, _, k)| *damping.get_unchecked(k))),
            };
            let law = single_law.unwrap_or_else(|| {
                SpringDashpot::pack(idx.map(|(i, j, _)| {
                    a.laws
                        .get(*mat.get_unchecked(i) as usize, *mat.get_unchecked(j) as usize)
                }))
            });
            (sep, radius_sum, dv, spin, kick, h0, eta0, law)
        };
        let dist = sep.norm_squared().sqrt();
        let overlap = radius_sum - dist;
        let inverse_dist = f64x4::splat(1.0) / dist;
        let normal = sep.scale(inverse_dist);
        let v_rel = dv - spin.cross(normal);
        let vn = v_rel.dot(normal);
        let weight = if a.at_start {
            dashpot_window_weight_at_start(overlap, vn, dt)
        } else {
            dashpot_window_weight(overlap, vn, dt)
        };
        let slip = pair_slip_increment(
            normal,
            inverse_dist,
            v_rel,
            vn,
            spin,
            V3 {
                x: kick_dv_x,
                y: kick[0],
                z: kick[1],
            },
            V3 {
                x: kick_spin_x,
                y: kick[2],
                z: kick[3],
            },
            spring_dt,
        );
        // Out of contact, the kernel erases the history after its window share has acted.
        let mut h = h0;
        let (force, lever, _) = law.evaluate(normal, overlap, v_rel, slip, eta0, weight, friction_window, &mut h);
        for (l, &(i, j, k)) in group.iter().enumerate() {
            block.hist[k as usize] = lane(&h, l);
            let result = PairResult {
                force: lane(&force, l),
                normal_cross_tangential: lane(&lever, l),
            };
            block.store::<RECORD>(i as usize, j as usize, k as usize, result);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::spring_dashpot_contact;
    use crate::dem::material::{ContactParameters, Material};
    use crate::{ParticleInput, Simulation, SimulationConfig};

    /// A jostling cloud of 1,728 particles (two blocks) of scattered sizes, half of them of
    /// material `1` when
    /// `two_materials`, stepped a few times so that histories are built up.
    fn jostled_cloud(two_materials: bool) -> Simulation {
        let mut input = ParticleInput::default();
        let mut s = 7u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let d = 250e-6;
        for k in 0..12 {
            for j in 0..12 {
                for i in 0..12 {
                    let c = |m: usize, r: f64| (m as f64) * 0.97 * d + 0.03 * d * r;
                    input.positions.push([c(i, rnd()), c(j, rnd()), c(k, rnd())]);
                    input.velocities.push([0.05 * rnd(), 0.05 * rnd(), 0.05 * rnd()]);
                    input
                        .angular_velocities
                        .push([300.0 * rnd(), 300.0 * rnd(), 300.0 * rnd()]);
                    input.radii.push(d / 2.0 * (1.0 + 0.1 * rnd()));
                    input
                        .material_index
                        .push(u16::from(two_materials && (i + j + k) % 2 == 0));
                }
            }
        }
        let other = Material {
            density: 2500.0,
            contact: ContactParameters {
                stiffness: 80.0,
                restitution: 0.5,
                friction: 0.1,
                ..ContactParameters::seed()
            },
            coarse_grain: 1.0,
        };
        let config = SimulationConfig {
            materials: vec![Material::seed(), other],
            max_initial_overlap: 0.2,
            threads: Some(1),
            ..Default::default()
        };
        let mut sim = Simulation::new(&input, config).unwrap();
        sim.step_n(40).unwrap();
        sim
    }

    /// The lane kernel (rows transposed into lanes, the law splatted or looked up per lane)
    /// gives every pair the bits of the one-contact law evaluated on its own, and each block
    /// sums them in pair order; pairs across blocks leave their results.
    fn pair_stage_matches_the_scalar_law(two_materials: bool) {
        let mut sim = jostled_cloud(two_materials);
        let block = block_size(sim.particles.len());
        assert!(sim.particles.len() > block);
        assert_eq!(sim.workspace.pairs.single_law.is_some(), !two_materials);
        let history_before = sim.neighbors.pair_history.clone();
        sim.compute_pair_forces(false);
        let p = &sim.particles;
        let rows = &sim.workspace.pairs.inputs;
        let (dt, window) = (sim.time_step, sim.time_step * sim.max_speed);
        let nl = &sim.neighbors;
        let (mut contacts, mut with_history, mut across) = (0, 0, 0);
        let mut sums = vec![PairResult::default(); p.len()];
        for i in 0..p.len() {
            for q in nl.pair_start[i] as usize..nl.pair_start[i + 1] as usize {
                let j = nl.pair_partner[q] as usize;
                let sep = p.position[i] - p.position[j];
                let reach = p.radius[i] + p.radius[j] + window;
                let cross = i / block != j / block;
                let slot = nl.cross_slot[q];
                assert_eq!(cross, slot != u32::MAX);
                let stored = sim
                    .workspace
                    .pairs
                    .results
                    .get(slot as usize)
                    .copied()
                    .unwrap_or_default();
                if sep.norm_squared() >= reach * reach {
                    assert_eq!(nl.pair_history[q], Vec3::zeros());
                    if cross {
                        assert_eq!(stored, PairResult::default());
                    }
                    continue;
                }
                let dist = sep.norm();
                let overlap = p.radius[i] + p.radius[j] - dist;
                let inverse_dist = 1.0 / dist;
                let normal = sep * inverse_dist;
                let spin = rows.surface_spin_of(i) + rows.surface_spin_of(j);
                let v_rel = (rows.velocity_of(i) - rows.velocity_of(j)) - spin.cross(&normal);
                let weight = dashpot_window_weight(overlap, v_rel.dot(&normal), dt);
                let mut h = history_before[q];
                with_history += usize::from(h != Vec3::zeros() && overlap > 0.0);
                let law = sim.laws.get(p.material[i] as usize, p.material[j] as usize);
                let (kick_i, kick_spin_i) = rows.kick_of(i);
                let (kick_j, kick_spin_j) = rows.kick_of(j);
                let slip: Vec3 = crate::dem::contact::pair_slip_increment(
                    V3::from(normal),
                    inverse_dist,
                    V3::from(v_rel),
                    v_rel.dot(&normal),
                    V3::from(spin),
                    V3::from(kick_i - kick_j),
                    V3::from(kick_spin_i + kick_spin_j),
                    dt,
                )
                .into();
                let damping = sim.workspace.pairs.damping_of(q);
                let fc = spring_dashpot_contact(law, normal, overlap, v_rel, slip, damping, weight, dt, &mut h);
                let want = PairResult {
                    force: fc.force,
                    normal_cross_tangential: fc.normal_cross_tangential,
                };
                assert_eq!(nl.pair_history[q], h, "pair {q} ({i}, {j})");
                sums[i].force += want.force;
                sums[i].normal_cross_tangential += want.normal_cross_tangential;
                if cross {
                    assert_eq!(stored, want, "pair {q} ({i}, {j})");
                    across += 1;
                } else {
                    sums[j].force -= want.force;
                    sums[j].normal_cross_tangential += want.normal_cross_tangential;
                }
                contacts += usize::from(overlap > 0.0);
            }
        }
        assert_eq!(sums, sim.workspace.pairs.sums);
        assert!(
            contacts > 400 && with_history > 400 && across > 10,
            "{contacts} contacts, {with_history} with history, {across} across blocks"
        );
    }

    #[test]
    fn pair_stage_matches_the_scalar_law_with_one_material() {
        pair_stage_matches_the_scalar_law(false);
    }

    #[test]
    fn pair_stage_matches_the_scalar_law_with_two_materials() {
        pair_stage_matches_the_scalar_law(true);
    }
}
