//! The wall stage: every particle–wall entry of the near-wall list, through the same contact
//! law as a pair, with the reaction summed per wall in a fixed order.

use crate::dem::contact::{
    dashpot_window_weight, dashpot_window_weight_at_start, normal_damping, spring_dashpot_contact, wall_slip_increment,
};
use crate::dem::contact_rows::ContactInputs;
use crate::dem::material::PairTable;
use crate::dem::neighbor::NeighborList;
use crate::dem::particles::Particles;
use crate::determinism::{split_at_bounds, WALL_CHUNK};
use crate::lanes::Vec3;
use crate::walls::{PlacedWall, WallLoad};
use rayon::prelude::*;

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
    /// Predicted v* and r ω* \[m/s\].
    pub predicted: &'a ContactInputs,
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
/// A wall contact uses the same law as a pair (docs/method.md §4.1) with n = −∇φ/|∇φ|, spring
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
        wall_face,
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
                particles,
                &w,
                (wall_start, wall_index, wall_face),
                slots,
                bounds[c],
                hist,
                out,
                loads,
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
///
/// Length: the hot loop of the wall stage — per entry the wall's SDF at the particle, the
/// contact kinematics, the law and the sums into the particle and the wall's load — in one
/// body, as the pair stage's batch is.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn wall_chunk(
    p: &Particles,
    w: &WallInputs<'_>,
    (wall_start, wall_index, wall_face): (&[u32], &[u16], &[u16]),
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
    // As in the pair stage: no spring increment at the start of a run, whose kick window is
    // the first half step.
    let (spring_dt, friction_window) = if w.at_start {
        (0.0, 0.5 * w.time_step)
    } else {
        (w.time_step, w.time_step)
    };
    let mut evals = [crate::walls::sdf::Evaluation::default(); crate::walls::sdf::MAX_CONTACT_FACES];
    let mut live = [true; crate::walls::sdf::MAX_CONTACT_FACES];
    for (n, &slot) in slots.iter().enumerate() {
        // Near-wall particles lie strided through the cell-ordered arrays: each one is a few
        // cache misses, so ask for the particle a few places ahead while this one computes.
        if let Some(&ahead) = slots.get(n + PREFETCH_AHEAD) {
            let a = ahead as usize;
            prefetch(&p.position[a]);
            prefetch(&w.predicted.velocity[a]);
            prefetch(&w.predicted.surface_spin[a]);
            prefetch(&w.predicted.kick[a]);
            prefetch(&p.radius[a]);
            prefetch(&p.mass[a]);
        }
        let i = slot as usize;
        let (xi, ri) = (p.position[i], p.radius[i]);
        let (first, end) = (wall_start[i] as usize, wall_start[i + 1] as usize);
        // The entries of one wall (its faces within reach) are consecutive: a wall with
        // several faces near the particle decides which of them touch it (see
        // [`PlacedWall::face_contacts`]).
        let mut group = first..first;
        for e in first..end {
            let k = e - offset;
            out[k] = WallResult::default();
            let wi = wall_index[e] as usize;
            let wall = &w.walls[wi];
            if e >= group.end {
                let mut stop = e + 1;
                while stop < end && wall_index[stop] as usize == wi {
                    stop += 1;
                }
                group = e..stop;
                if group.len() > 1 {
                    let n = group.len();
                    wall.face_contacts(&wall_face[group.clone()], &xi, ri, &mut evals[..n], &mut live[..n]);
                }
            }
            let (sdf, touches) = if group.len() > 1 {
                (evals[e - group.start], live[e - group.start])
            } else {
                (wall.evaluate_face(wall_face[e], &xi), true)
            };
            if !touches {
                // A buried part of a face, or the same surface as another face's.
                hist[k] = Vec3::zeros();
                continue;
            }
            let overlap = ri + sdf.value;
            let wall_window = if wall.is_moving() {
                w.time_step * (w.max_speed + wall.velocity_at(&xi).norm() + wall.pose.angular_velocity.norm() * ri)
            } else {
                window
            };
            if overlap <= -wall_window {
                hist[k] = Vec3::zeros();
                continue;
            }
            let grad_len = sdf.gradient.norm();
            let normal = -sdf.gradient / grad_len;
            let contact_point = xi - normal * ri;
            let v_rel = w.predicted.velocity_of(i)
                - wall.velocity_at(&contact_point)
                - w.predicted.surface_spin_of(i).cross(&normal);
            let weight = if w.at_start {
                dashpot_window_weight_at_start(overlap, v_rel.dot(&normal), w.time_step)
            } else {
                dashpot_window_weight(overlap, v_rel.dot(&normal), w.time_step)
            };
            if overlap <= 0.0 && weight == 0.0 {
                hist[k] = Vec3::zeros();
                continue;
            }
            let law = w.laws.wall(p.material[i] as usize, wall.wall.material as usize);
            let (kick, kick_spin) = w.predicted.kick_of(i);
            let slip = wall_slip_increment(v_rel, kick, kick_spin, normal, spring_dt);
            let fc = spring_dashpot_contact(
                law,
                normal,
                overlap * grad_len,
                v_rel,
                slip,
                normal_damping(law, p.mass[i]),
                weight,
                friction_window,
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
