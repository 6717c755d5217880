//! Force stages: every pair of the Verlet list is evaluated once (in parallel over fixed
//! chunks of first particles) into per-pair buffers; each particle then gathers its own
//! pair forces, adds gravity and its wall contacts, and takes the second half kick. Fixed
//! chunks and a fixed gather order make the result bit-identical for any thread count.

use crate::contact::{
    dashpot_window_weight, dashpot_window_weight_at_start, effective_mass, normal_damping, spring_dashpot_contact,
};
use crate::contact::{spring_dashpot, LawLanes};
use crate::lanes::{lane, pack, Real, V3};
use crate::material::PairTable;
use crate::neighbor::{split_at_bounds, NeighborList, CHUNK, WALL_CHUNK};
use crate::particles::Particles;
use crate::walls::{PlacedWall, WallLoad};
use crate::Vec3;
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

/// Per-pair scratch of the force stages (never saved; rebuilt with the lists).
#[derive(Debug, Clone, Default)]
pub struct PairBuffers {
    /// This step's result of each pair.
    pub results: Vec<PairResult>,
    /// Normal dashpot η = 2ζ sqrt(m* k) of each pair \[N s/m\], set by [`pair_damping`].
    pub damping: Vec<f64>,
}

/// Computes the normal dashpot η of every pair of the lists (after each rebuild): it depends
/// only on the two masses and materials, so the step loop need not take square roots for it.
pub fn pair_damping(particles: &Particles, neighbors: &NeighborList, laws: &PairTable, buffers: &mut PairBuffers) {
    let n = particles.len();
    let (inv_m, mat) = (&particles.inverse_mass, &particles.material);
    buffers.damping.resize(neighbors.pair_count(), 0.0);
    buffers.results.resize(neighbors.pair_count(), PairResult::default());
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

/// Evaluates the linear spring–dashpot law (see [`spring_dashpot_contact`]) for every pair of
/// the list at positions x(t+Δt) \[m\] and predicted velocities v*, ω* \[m/s, rad/s\], and
/// updates the pair histories. A pair that does not overlap has its history erased (end of
/// contact) and gets zero force, except within half a step of touching, where the dashpot acts
/// with its window weight ([`dashpot_window_weight`]). `max_speed` \[m/s\] bounds |v*| of every
/// particle, so pairs farther apart than Δt · `max_speed` skip that test. `at_start`: the
/// evaluation at t = 0, whose window is the first half step only
/// ([`dashpot_window_weight_at_start`]).
#[allow(clippy::too_many_arguments)]
pub fn pair_forces(
    particles: &Particles,
    predicted_velocity: &[Vec3],
    predicted_angular_velocity: &[Vec3],
    neighbors: &mut NeighborList,
    laws: &PairTable,
    time_step: f64,
    max_speed: f64,
    at_start: bool,
    buffers: &mut PairBuffers,
) {
    debug_assert_eq!(buffers.results.len(), neighbors.pair_count());
    let bounds = &neighbors.pair_chunk_bounds;
    let histories = split_at_bounds(&mut neighbors.pair_history, bounds);
    let results = split_at_bounds(&mut buffers.results, bounds);
    let damping = &buffers.damping;
    let chunk = PairChunkInputs {
        particles,
        predicted_velocity,
        predicted_angular_velocity,
        start: &neighbors.pair_start,
        partner: &neighbors.pair_partner,
        laws,
        time_step,
        window: time_step * max_speed,
        at_start,
    };
    histories
        .into_par_iter()
        .zip(results)
        .enumerate()
        .for_each(|(c, (hist, out))| {
            let offset = bounds[c];
            pair_chunk(&chunk, c * CHUNK, &damping[offset..offset + hist.len()], hist, out)
        });
}

/// Read-only inputs of [`pair_chunk`].
struct PairChunkInputs<'a> {
    particles: &'a Particles,
    predicted_velocity: &'a [Vec3],
    predicted_angular_velocity: &'a [Vec3],
    start: &'a [u32],
    partner: &'a [u32],
    laws: &'a PairTable,
    time_step: f64,
    window: f64,
    at_start: bool,
}

/// Contacts gathered before they are evaluated four at a time.
const BATCH: usize = 64;

/// The pairs of particles `first..first + CHUNK`; the slices hold exactly their pairs.
///
/// A first pass tests distances (scalar, cheap) and erases pairs that are out of reach; pairs
/// within reach are collected and evaluated four at a time by the lane kernel
/// ([`spring_dashpot`]), which gives each pair the same bits as a one-at-a-time evaluation.
#[inline(never)]
fn pair_chunk(a: &PairChunkInputs<'_>, first: usize, damping: &[f64], hist: &mut [Vec3], out: &mut [PairResult]) {
    let p = a.particles;
    let (x, r) = (&p.position, &p.radius);
    let n = p.len();
    let offset = a.start[first] as usize;
    let last = (first + CHUNK).min(n);
    let mut batch = [(0u32, 0u32, 0u32); BATCH];
    let mut len = 0;
    let mut q = 0;
    for i in first..last {
        let (xi, ri) = (x[i], r[i]);
        let end = a.start[i + 1] as usize - offset;
        while q < end {
            let j = a.partner[q + offset] as usize;
            let reach = ri + r[j] + a.window;
            if (xi - x[j]).norm_squared() >= reach * reach {
                hist[q] = Vec3::zeros();
                out[q] = PairResult::default();
            } else {
                batch[len] = (i as u32, j as u32, q as u32);
                len += 1;
                if len == BATCH {
                    contact_batch(a, &batch[..len], damping, hist, out);
                    len = 0;
                }
            }
            q += 1;
        }
    }
    contact_batch(a, &batch[..len], damping, hist, out);
}

/// Evaluates the contacts `(i, j, pair)` of `batch` four at a time (the last group padded by
/// repeating its last contact, whose copies are not stored).
///
/// Indices come from the neighbour list, whose build guarantees `i, j < N` and pair indices
/// within this chunk's slices; they are checked in debug builds and read unchecked here (the
/// loads of this loop are a third of its instructions otherwise).
#[inline(always)]
fn contact_batch(
    a: &PairChunkInputs<'_>,
    batch: &[(u32, u32, u32)],
    damping: &[f64],
    hist: &mut [Vec3],
    out: &mut [PairResult],
) {
    let p = a.particles;
    let (x, r, mat) = (&p.position[..], &p.radius[..], &p.material[..]);
    let (pv, pw) = (a.predicted_velocity, a.predicted_angular_velocity);
    let n = x.len();
    debug_assert!(r.len() == n && mat.len() == n && pv.len() == n && pw.len() == n);
    let dt = f64x4::splat(a.time_step);
    let zero = f64x4::splat(0.0);
    for group in batch.chunks(4) {
        let idx: [(usize, usize, usize); 4] = std::array::from_fn(|l| {
            let (i, j, k) = group[l.min(group.len() - 1)];
            debug_assert!((i as usize) < n && (j as usize) < n && (k as usize) < hist.len());
            (i as usize, j as usize, k as usize)
        });
        // SAFETY: every index was checked against the array lengths above (debug) and is
        // guaranteed in range by the neighbour-list build; hist, out and damping share length.
        let (sep, dv, spin, h0, ri, rj, eta0, law) = unsafe {
            let at = |v: &[Vec3], m: usize| *v.get_unchecked(m);
            let sep = pack(idx.map(|(i, j, _)| at(x, i) - at(x, j)));
            let dv = pack(idx.map(|(i, j, _)| at(pv, i) - at(pv, j)));
            let spin = pack(idx.map(|(i, j, _)| at(pw, i) * *r.get_unchecked(i) + at(pw, j) * *r.get_unchecked(j)));
            let h0 = pack(idx.map(|(_, _, k)| at(hist, k)));
            let ri = f64x4::new(idx.map(|(i, _, _)| *r.get_unchecked(i)));
            let rj = f64x4::new(idx.map(|(_, j, _)| *r.get_unchecked(j)));
            let eta0 = f64x4::new(idx.map(|(_, _, k)| *damping.get_unchecked(k)));
            let law = LawLanes::pack(idx.map(|(i, j, _)| {
                a.laws
                    .get(*mat.get_unchecked(i) as usize, *mat.get_unchecked(j) as usize)
            }));
            (sep, dv, spin, h0, ri, rj, eta0, law)
        };
        let dist = sep.norm_squared().sqrt();
        let overlap = ri + rj - dist;
        let normal = sep.scale(f64x4::splat(1.0) / dist);
        let v_rel = dv - spin.cross(normal);
        let weight = if a.at_start {
            dashpot_window_weight_at_start(overlap, v_rel.dot(normal), dt)
        } else {
            dashpot_window_weight(overlap, v_rel.dot(normal), dt)
        };
        // Out of contact (only the dashpot's window share acts): no history.
        let mut h = V3::select(overlap.gt(zero), h0, V3::zero());
        let (force, lever, _) = spring_dashpot(&law, normal, overlap, v_rel, weight * eta0, dt, &mut h);
        for (l, &(_, _, k)) in group.iter().enumerate() {
            let k = k as usize;
            hist[k] = lane(&h, l);
            out[k] = PairResult {
                force: lane(&force, l),
                normal_cross_tangential: lane(&lever, l),
            };
        }
    }
}

/// The force and torque of one particle–wall entry on its particle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WallResult {
    /// Contact force on the particle \[N\].
    pub force: Vec3,
    /// Torque on the particle, −r (n × F_t) \[N m\].
    pub torque: Vec3,
}

/// Inputs of [`wall_forces`] besides the particles and lists.
pub struct WallInputs<'a> {
    /// Predicted v* \[m/s\].
    pub predicted_velocity: &'a [Vec3],
    /// Predicted ω* \[rad/s\].
    pub predicted_angular_velocity: &'a [Vec3],
    /// Walls at their poses of this force evaluation.
    pub walls: &'a [PlacedWall<'a>],
    /// Contact laws.
    pub laws: &'a PairTable,
    /// Δt \[s\].
    pub time_step: f64,
    /// Bound on |v*| of the particles \[m/s\] (see [`pair_forces`]).
    pub max_speed: f64,
    /// The evaluation at t = 0 (see [`pair_forces`]).
    pub at_start: bool,
}

/// Evaluates every particle–wall entry of the near-wall list, visiting only the particles
/// that have one ([`NeighborList::wall_particles`], in fixed chunks of [`WALL_CHUNK`]).
///
/// A wall contact uses the same law as a pair (SPEC §4.1) with n = −∇φ/|∇φ|, spring
/// displacement δ |∇φ| (δ = r + φ(x)), effective mass m* = m, and the relative velocity of the
/// particle's contact point x_c = x − r n against the wall material there, v(x_c) of the
/// wall's motion:
///
///   F = −k δ |∇φ| N − w η v_n + F_t,   v_rel = v* − V_wall(x_c) − r ω* × n.
///
/// The result of each entry goes to `results` (read by [`gather_and_kick`]); the reaction on
/// the wall is summed per wall into `wall_loads` (force, and torque (x_c − d) × F about the
/// wall's reference point d), per chunk in `scratch` and then in chunk order, so the loads do
/// not depend on the thread count. Histories of entries out of contact are erased.
pub fn wall_forces(
    particles: &Particles,
    neighbors: &mut NeighborList,
    w: WallInputs<'_>,
    results: &mut Vec<WallResult>,
    scratch: &mut Vec<WallLoad>,
    wall_loads: &mut [WallLoad],
) {
    let NeighborList {
        wall_start,
        wall_index,
        wall_history,
        wall_particles,
        wall_particle_bounds,
        ..
    } = neighbors;
    results.resize(wall_index.len(), WallResult::default());
    let walls_per_chunk = w.walls.len().max(1);
    let chunks = wall_particle_bounds.len().saturating_sub(1);
    scratch.resize(chunks * walls_per_chunk, WallLoad::default());
    let bounds = &wall_particle_bounds[..];
    split_at_bounds(wall_history, bounds)
        .into_par_iter()
        .zip(split_at_bounds(results, bounds))
        .zip(scratch.par_chunks_mut(walls_per_chunk))
        .enumerate()
        .for_each(|(c, ((hist, out), loads))| {
            let slots = &wall_particles[c * WALL_CHUNK..((c + 1) * WALL_CHUNK).min(wall_particles.len())];
            wall_chunk(
                particles, &w, wall_start, wall_index, slots, bounds[c], hist, out, loads,
            );
        });
    for load in wall_loads.iter_mut() {
        *load = WallLoad::default();
    }
    if !w.walls.is_empty() {
        for chunk in scratch.chunks(walls_per_chunk) {
            for (total, part) in wall_loads.iter_mut().zip(chunk) {
                *total += *part;
            }
        }
    }
}

/// How many near-wall particles ahead [`wall_chunk`] prefetches.
const PREFETCH_AHEAD: usize = 6;

/// Hints the CPU to load the cache line holding `value` (no effect on results).
#[inline(always)]
fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch hint never faults and reads nothing into the program's state.
    unsafe {
        std::arch::x86_64::_mm_prefetch(value as *const T as *const i8, std::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// [`wall_forces`] for the near-wall particles `slots`, whose entries start at `offset`.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn wall_chunk(
    p: &Particles,
    w: &WallInputs<'_>,
    wall_start: &[u32],
    wall_index: &[u16],
    slots: &[u32],
    offset: usize,
    hist: &mut [Vec3],
    out: &mut [WallResult],
    loads: &mut [WallLoad],
) {
    for load in loads.iter_mut() {
        *load = WallLoad::default();
    }
    let window = w.time_step * w.max_speed;
    for (n, &slot) in slots.iter().enumerate() {
        // Near-wall particles lie strided through the cell-ordered arrays: each one is a few
        // cache misses, so ask for the particle a few places ahead while this one computes.
        if let Some(&ahead) = slots.get(n + PREFETCH_AHEAD) {
            let a = ahead as usize;
            prefetch(&p.position[a]);
            prefetch(&w.predicted_velocity[a]);
            prefetch(&w.predicted_angular_velocity[a]);
            prefetch(&p.radius[a]);
            prefetch(&p.mass[a]);
        }
        let i = slot as usize;
        let (xi, ri) = (p.position[i], p.radius[i]);
        for e in wall_start[i] as usize..wall_start[i + 1] as usize {
            let k = e - offset;
            out[k] = WallResult::default();
            let wi = wall_index[e] as usize;
            let wall = &w.walls[wi];
            let sdf = wall.evaluate(&xi);
            let overlap = ri + sdf.value;
            if overlap <= 0.0 {
                hist[k] = Vec3::zeros();
            }
            let wall_window = if wall.is_moving() {
                w.time_step * (w.max_speed + wall.velocity_at(&xi).norm() + wall.pose.angular_velocity.norm() * ri)
            } else {
                window
            };
            if overlap <= -wall_window {
                continue;
            }
            let grad_len = sdf.gradient.norm();
            let normal = -sdf.gradient / grad_len;
            let contact_point = xi - normal * ri;
            let v_rel = w.predicted_velocity[i]
                - wall.velocity_at(&contact_point)
                - (w.predicted_angular_velocity[i] * ri).cross(&normal);
            let weight = if w.at_start {
                dashpot_window_weight_at_start(overlap, v_rel.dot(&normal), w.time_step)
            } else {
                dashpot_window_weight(overlap, v_rel.dot(&normal), w.time_step)
            };
            if overlap <= 0.0 && weight == 0.0 {
                continue;
            }
            let law = w.laws.get(p.material[i] as usize, wall.wall.material as usize);
            let fc = spring_dashpot_contact(
                law,
                normal,
                overlap * grad_len,
                v_rel,
                weight * normal_damping(law, p.mass[i]),
                w.time_step,
                &mut hist[k],
            );
            out[k] = WallResult {
                force: fc.force,
                torque: fc.normal_cross_tangential * -ri,
            };
            loads[wi] += WallLoad {
                force: -fc.force,
                torque: (contact_point - wall.pose.translation).cross(&-fc.force),
            };
        }
    }
}

/// Inputs of [`gather_and_kick`] besides the particles.
pub struct GatherInputs<'a> {
    /// Pair results of this step.
    pub buffers: &'a PairBuffers,
    /// Wall-entry results of this step (in wall-list order).
    pub wall_results: &'a [WallResult],
    /// A further force on each particle, by slot (the gas's drag and −V∇p) \[N\].
    pub external: Option<&'a [Vec3]>,
    /// Gravity g \[m/s²\].
    pub gravity: Vec3,
    /// Δt \[s\].
    pub time_step: f64,
    /// Whether to take the second half kick (false for the initial force evaluation).
    pub kick: bool,
}

/// Sums for each particle F = m g + Σ_pairs ± F_pair + Σ_walls F_wall and
/// T = −r Σ (n × F_t) + Σ_walls T_wall, stores them, and takes the second half kick
/// v(t+Δt) = v(t+Δt/2) + Δt/2 F/m, ω(t+Δt) = ω(t+Δt/2) + Δt/2 T/I.
///
/// Returns the first slot whose force or velocity is not finite, if any.
pub fn gather_and_kick(particles: &mut Particles, neighbors: &NeighborList, g: GatherInputs<'_>) -> Option<usize> {
    let NeighborList {
        pair_start,
        incoming_start,
        incoming_pair,
        wall_start,
        ..
    } = neighbors;
    let Particles {
        velocity,
        angular_velocity,
        force,
        torque,
        radius,
        mass,
        inverse_mass,
        inverse_inertia,
        ..
    } = particles;
    let half = 0.5 * g.time_step;
    let results = &g.buffers.results;
    velocity
        .par_chunks_mut(CHUNK)
        .zip(angular_velocity.par_chunks_mut(CHUNK))
        .zip(force.par_chunks_mut(CHUNK))
        .zip(torque.par_chunks_mut(CHUNK))
        .enumerate()
        .filter_map(|(c, (((v, w), f), t))| {
            let first = c * CHUNK;
            let mut bad = None;
            for k in 0..v.len() {
                let i = first + k;
                let mut fi = g.gravity * mass[i];
                let mut lever = Vec3::zeros();
                for res in &results[pair_start[i] as usize..pair_start[i + 1] as usize] {
                    fi += res.force;
                    lever += res.normal_cross_tangential;
                }
                for &q in &incoming_pair[incoming_start[i] as usize..incoming_start[i + 1] as usize] {
                    let res = &results[q as usize];
                    fi -= res.force;
                    lever += res.normal_cross_tangential;
                }
                let mut ti = lever * -radius[i];
                for res in &g.wall_results[wall_start[i] as usize..wall_start[i + 1] as usize] {
                    fi += res.force;
                    ti += res.torque;
                }
                if let Some(ext) = g.external {
                    fi += ext[i];
                }
                f[k] = fi;
                t[k] = ti;
                if g.kick {
                    v[k] += fi * (half * inverse_mass[i]);
                    w[k] += ti * (half * inverse_inertia[i]);
                }
                // One test for all twelve components: a sum is finite only if every term is
                // (an overflow of the sum itself would flag a state that is blowing up anyway).
                let finite = (fi.sum() + ti.sum() + v[k].sum() + w[k].sum()).is_finite();
                if !finite && bad.is_none() {
                    bad = Some(i);
                }
            }
            bad
        })
        .min()
}
