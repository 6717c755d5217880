//! The gather and kick stage: per particle, in a fixed order, gravity, its block's pair sum,
//! the results of its pairs from earlier blocks and its wall contacts, then the second half
//! kick (and, fused, the next step's first half kick and drift).

use crate::dem::contact_rows::ContactInputs;
use crate::dem::integrate::{Drift, DriftBounds};
use crate::dem::neighbor::NeighborList;
use crate::dem::pairs::PairResult;
use crate::dem::particles::Particles;
use crate::dem::wall_contacts::WallResult;
use crate::determinism::CHUNK;
use crate::lanes::Vec3;
use rayon::prelude::*;

/// Inputs of [`gather_and_kick`] besides the particles.
pub struct GatherInputs<'a> {
    /// This step's result of each cross-block pair ([`PairBuffers::results`]).
    pub results: &'a [PairResult],
    /// Per slot: the sums of its own block's pairs ([`PairBuffers::sums`]).
    pub sums: &'a [PairResult],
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

/// The next step's first half kick and drift, taken in the same pass as this step's gather
/// and second half kick when `take` ([`gather_and_kick`]).
pub struct NextDrift<'a> {
    /// Whether to take it.
    pub take: bool,
    /// Positions at the last neighbour build \[m\].
    pub position_at_build: &'a [Vec3],
    /// The contact kernel's rows, written as [`crate::dem::integrate::kick_and_drift`] writes them.
    pub contact_rows: &'a mut ContactInputs,
}

/// Sums for each particle F = m g + Σ_pairs ± F_pair + Σ_walls F_wall (the pairs of its own
/// block already summed by the pair stage, those of earlier blocks from their results) and
/// T = −r Σ (n × F_t) + Σ_walls T_wall, stores them (unless fused, below), and takes the
/// second half kick v(t+Δt) = v(t+Δt/2) + Δt/2 F/m, ω(t+Δt) = ω(t+Δt/2) + Δt/2 T/I.
///
/// With `drift.take`, the same pass goes on with the next step's first half kick and drift
/// ([`crate::dem::integrate::kick_and_drift`]): one sweep over the particle arrays instead of two,
/// with the same operations in the same order, so the same bits as the two stages apart; F
/// and T are then not stored (but for a particle that is not finite). The caller fuses only
/// where nothing reads the state between the two steps (no gas step, no return to the
/// caller). A non-finite force found in a fused sweep is reported with the particles already
/// drifted into the next step.
///
/// Returns the first slot whose force or velocity is not finite, if any, and the drift's
/// bounds when it was taken.
///
/// Length: one sweep over the particles that fuses the gather, the kick and the next drift
/// (the point of the fusion is one pass over memory), with the finiteness check inside it.
pub fn gather_and_kick(
    particles: &mut Particles,
    neighbors: &NeighborList,
    g: GatherInputs<'_>,
    drift: NextDrift<'_>,
) -> (Option<usize>, Option<DriftBounds>) {
    let fused = drift.take;
    let (position_at_build, rows) = (drift.position_at_build, drift.contact_rows);
    // Zipped below (and written only when fused): sized like the particles, so that no
    // chunk is cut short.
    rows.resize(particles.len());
    let NeighborList {
        cross_start,
        cross_pair,
        wall_start,
        ..
    } = neighbors;
    let Particles {
        position,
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
    let (results, sums) = (g.results, g.sums);
    let (bad, bounds) = velocity
        .par_chunks_mut(CHUNK)
        .zip(angular_velocity.par_chunks_mut(CHUNK))
        .zip(force.par_chunks_mut(CHUNK))
        .zip(torque.par_chunks_mut(CHUNK))
        .zip(position.par_chunks_mut(CHUNK))
        .zip(rows.position_radius.par_chunks_mut(CHUNK))
        .zip(rows.velocity.par_chunks_mut(CHUNK))
        .zip(rows.surface_spin.par_chunks_mut(CHUNK))
        .zip(rows.kick.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, ((((((((v, w), f), t), x), xr_row), v_row), s_row), k_row))| {
            let first = c * CHUNK;
            let mut bad = None;
            let mut bounds = DriftBounds::default();
            for k in 0..v.len() {
                let i = first + k;
                let mut fi = g.gravity * mass[i] + sums[i].force;
                let mut lever = sums[i].normal_cross_tangential;
                for &q in &cross_pair[cross_start[i] as usize..cross_start[i + 1] as usize] {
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
                // The next step's kick needs no stored force when it is taken here (and
                // step_n ends every run of steps with an unfused step, which stores them).
                if !fused {
                    f[k] = fi;
                    t[k] = ti;
                }
                let dv = fi * (half * inverse_mass[i]);
                let dw = ti * (half * inverse_inertia[i]);
                if g.kick {
                    v[k] += dv;
                    w[k] += dw;
                }
                // One test for all twelve components: a sum is finite only if every term is
                // (an overflow of the sum itself would flag a state that is blowing up anyway).
                let finite = (fi.sum() + ti.sum() + v[k].sum() + w[k].sum()).is_finite();
                if !finite && bad.is_none() {
                    bad = Some(i);
                }
                if fused {
                    let next = Drift {
                        time_step: g.time_step,
                        radius: radius[i],
                        position_at_build: &position_at_build[i],
                    };
                    let rows = (&mut xr_row[k], &mut v_row[k], &mut s_row[k], &mut k_row[k]);
                    next.kick_and_drift_one(i, (&mut x[k], &mut v[k], &mut w[k]), (dv, dw), rows, &mut bounds);
                    if !finite || bounds.first_non_finite == Some(i) {
                        // Kept for the error report of this particle.
                        f[k] = fi;
                        t[k] = ti;
                    }
                }
            }
            (bad, bounds)
        })
        .reduce(
            || (None, DriftBounds::default()),
            |(bad_a, bounds_a), (bad_b, bounds_b)| {
                let bad = match (bad_a, bad_b) {
                    (Some(x), Some(y)) => Some(x.min(y)),
                    (x, y) => x.or(y),
                };
                (bad, DriftBounds::merge(bounds_a, bounds_b))
            },
        );
    (bad, fused.then_some(bounds))
}
