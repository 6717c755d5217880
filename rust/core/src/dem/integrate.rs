//! Time integration: velocity Verlet (kick–drift–kick), second order and symplectic for the
//! conservative part of the forces.
//!
//!   v(t+Δt/2) = v(t) + Δt/2 · F(t)/m          ω(t+Δt/2) = ω(t) + Δt/2 · T(t)/I
//!   x(t+Δt)   = x(t) + Δt · v(t+Δt/2)
//!   F(t+Δt), T(t+Δt) from x(t+Δt) and the predicted v*(t+Δt) = v(t+Δt/2) + Δt/2 · F(t)/m,
//!                ω*(t+Δt) likewise
//!   v(t+Δt)   = v(t+Δt/2) + Δt/2 · F(t+Δt)/m  ω(t+Δt) = ω(t+Δt/2) + Δt/2 · T(t+Δt)/I
//!
//! The dashpots depend on velocity; evaluating them with the second-order prediction v*
//! instead of the half-step velocity keeps the damped contact second order in Δt (a half-step
//! lag would make it first order). The tangential spring is a displacement: it is advanced with
//! the half-step velocities, as the positions are (see [`crate::dem::contact::spring_dashpot_contact`]),
//! so the contact rows carry both (v* and the kick Δt/2 · F/m). Reference: Allen & Tildesley,
//! Computer Simulation of Liquids, 2nd ed., §3.2.

use crate::dem::contact_rows::ContactInputs;
use crate::determinism::CHUNK;
use crate::lanes::Vec3;
use rayon::prelude::*;
use wide::f64x4;

/// The arrays the first half kick and the drift touch.
pub struct KickDrift<'a> {
    /// x \[m\], advanced in place.
    pub position: &'a mut [Vec3],
    /// v \[m/s\], advanced by half a step in place.
    pub velocity: &'a mut [Vec3],
    /// ω \[rad/s\], advanced by half a step in place.
    pub angular_velocity: &'a mut [Vec3],
    /// F(t) \[N\].
    pub force: &'a [Vec3],
    /// T(t) \[N m\].
    pub torque: &'a [Vec3],
    /// 1/m \[1/kg\].
    pub inverse_mass: &'a [f64],
    /// 1/I \[1/(kg m²)\].
    pub inverse_inertia: &'a [f64],
    /// Positions at the last neighbour build \[m\].
    pub position_at_build: &'a [Vec3],
    /// r \[m\].
    pub radius: &'a [f64],
    /// Output: the contact kernel's rows of x(t+Δt), r, the predicted v*(t+Δt) and r ω*(t+Δt)
    /// (see [`ContactInputs`]).
    pub contact_rows: &'a mut ContactInputs,
}

/// Largest values seen by [`kick_and_drift`] (maxima and minima: independent of the thread
/// count).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftBounds {
    /// Largest squared displacement since the last neighbour build \[m²\].
    pub max_displacement_squared: f64,
    /// Largest squared predicted speed |v*|² \[m²/s²\].
    pub max_speed_squared: f64,
    /// First slot whose position or velocity is not finite, if any.
    pub first_non_finite: Option<usize>,
    /// Lower corner of the particle centres' bounding box after the drift \[m\].
    pub lower: Vec3,
    /// Upper corner of the particle centres' bounding box after the drift \[m\].
    pub upper: Vec3,
    /// Another rank of a run over several found a non-finite value (its own error names the
    /// particle; this rank stops too).
    pub remote_non_finite: bool,
}

impl DriftBounds {
    /// The bounds of two sets of particles together.
    pub fn merge(a: Self, b: Self) -> Self {
        DriftBounds {
            max_displacement_squared: a.max_displacement_squared.max(b.max_displacement_squared),
            max_speed_squared: a.max_speed_squared.max(b.max_speed_squared),
            first_non_finite: match (a.first_non_finite, b.first_non_finite) {
                (Some(x), Some(y)) => Some(x.min(y)),
                (x, y) => x.or(y),
            },
            lower: a.lower.inf(&b.lower),
            upper: a.upper.sup(&b.upper),
            remote_non_finite: a.remote_non_finite || b.remote_non_finite,
        }
    }
}

impl Default for DriftBounds {
    fn default() -> Self {
        DriftBounds {
            max_displacement_squared: 0.0,
            max_speed_squared: 0.0,
            first_non_finite: None,
            lower: Vec3::repeat(f64::INFINITY),
            upper: Vec3::repeat(f64::NEG_INFINITY),
            remote_non_finite: false,
        }
    }
}

/// First half kick and drift over all particles.
pub fn kick_and_drift(a: KickDrift<'_>, time_step: f64) -> DriftBounds {
    let half = 0.5 * time_step;
    let n = a.position.len();
    let rows = a.contact_rows;
    rows.resize(n);
    a.position
        .par_chunks_mut(CHUNK)
        .zip(a.velocity.par_chunks_mut(CHUNK))
        .zip(a.angular_velocity.par_chunks_mut(CHUNK))
        .zip(rows.position_radius.par_chunks_mut(CHUNK))
        .zip(rows.velocity.par_chunks_mut(CHUNK))
        .zip(rows.surface_spin.par_chunks_mut(CHUNK))
        .zip(rows.kick.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, ((((((x, v), w), xr_row), v_row), s_row), k_row))| {
            let base = c * CHUNK;
            let mut bounds = DriftBounds::default();
            for k in 0..x.len() {
                let i = base + k;
                let dv = a.force[i] * (half * a.inverse_mass[i]);
                let dw = a.torque[i] * (half * a.inverse_inertia[i]);
                let rows = (&mut xr_row[k], &mut v_row[k], &mut s_row[k], &mut k_row[k]);
                let drift = Drift {
                    time_step,
                    radius: a.radius[i],
                    position_at_build: &a.position_at_build[i],
                };
                drift.kick_and_drift_one(i, (&mut x[k], &mut v[k], &mut w[k]), (dv, dw), rows, &mut bounds);
            }
            bounds
        })
        .reduce(DriftBounds::default, DriftBounds::merge)
}

/// What the drift of one particle needs besides its state.
pub(crate) struct Drift<'a> {
    /// Δt \[s\].
    pub time_step: f64,
    /// r \[m\].
    pub radius: f64,
    /// The particle's position at the last neighbour build \[m\].
    pub position_at_build: &'a Vec3,
}

impl Drift<'_> {
    /// The first half kick v += Δv, ω += Δω (Δv = Δt/2 F/m, Δω = Δt/2 T/I, in [m/s],
    /// [rad/s]) and the drift x += Δt v of particle `slot`; writes its contact rows
    /// ([`ContactInputs::rows_of`]) with v* = v + Δv, ω* = ω + Δω and the kick Δv, Δω, and
    /// takes it into `bounds`.
    #[inline(always)]
    pub fn kick_and_drift_one(
        &self,
        slot: usize,
        (x, v, w): (&mut Vec3, &mut Vec3, &mut Vec3),
        (dv, dw): (Vec3, Vec3),
        (xr_row, v_row, s_row, k_row): (&mut f64x4, &mut f64x4, &mut f64x4, &mut f64x4),
        bounds: &mut DriftBounds,
    ) {
        *v += dv;
        *w += dw;
        *x += *v * self.time_step;
        let pv = *v + dv;
        let pw = *w + dw;
        [*xr_row, *v_row, *s_row, *k_row] = ContactInputs::rows_of(*x, self.radius, pv, pw, dv, dw);
        let d2 = (*x - self.position_at_build).norm_squared();
        bounds.max_displacement_squared = bounds.max_displacement_squared.max(d2);
        let speed2 = pv.norm_squared();
        bounds.max_speed_squared = bounds.max_speed_squared.max(speed2);
        if !(d2 + speed2 + pw.norm_squared()).is_finite() && bounds.first_non_finite.is_none() {
            bounds.first_non_finite = Some(slot);
        }
        bounds.lower = bounds.lower.inf(x);
        bounds.upper = bounds.upper.sup(x);
    }
}
