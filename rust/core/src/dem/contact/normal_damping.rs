//! The dissipative part of the normal force: a dashpot on the normal relative velocity, and
//! its share of the kick window in the steps where a contact begins or ends.

use crate::dem::material::PairLaw;
use crate::lanes::Real;

/// The normal damping of a contact law.
pub trait NormalDamping<T: Real>: Copy {
    /// The dashpot coefficient acting over this step's kick window \[N s/m\], from the
    /// contact's dashpot η \[N s/m\] and its share w \[-\] of the window
    /// ([`dashpot_window_weight`]).
    fn coefficient(&self, damping: T, weight: T) -> T;
    /// The damping force along n \[N\] (positive: repulsive) of coefficient c \[N s/m\] at normal
    /// relative velocity v_n = v_rel·n \[m/s\].
    fn force(&self, coefficient: T, normal_velocity: T) -> T;
}

/// Linear viscous dashpot F_d = −w η v_n, η = 2ζ sqrt(m* k) set by the restitution e
/// ([`normal_damping`]; Tsuji et al., Powder Technol. 71 (1992); docs/contact.md "The law").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViscousDashpot;

impl<T: Real> NormalDamping<T> for ViscousDashpot {
    #[inline(always)]
    fn coefficient(&self, damping: T, weight: T) -> T {
        weight * damping
    }

    #[inline(always)]
    fn force(&self, coefficient: T, normal_velocity: T) -> T {
        -(coefficient * normal_velocity)
    }
}

/// Normal dashpot η = 2ζ sqrt(m* k) \[N s/m\] of `law` at effective mass `effective_mass`
/// \[kg\] (docs/method.md §1: η = −2 ln e sqrt(m* k / (π² + ln² e))).
#[inline(always)]
pub fn normal_damping(law: &PairLaw, effective_mass: f64) -> f64 {
    law.damping_per_sqrt_mass * effective_mass.sqrt()
}

/// The dashpot's share w of the kick window [t − Δt/2, t + Δt/2] of a step at time t.
///
/// Velocity Verlet applies the force evaluated at t over that window. The spring force is
/// continuous at the start and end of a contact, but the dashpot force jumps there (to
/// −η v_n); applied over the whole window it gives an impulse error of first order in Δt that
/// depends on where in the step the contact begins (up to 2e-3 in e at Δt = t_c/50). With the
/// overlap linear in time across the window, δ(t') ≈ δ + (−v_n)(t' − t), the fraction of the
/// window spent in contact is
///
///   w = clamp(½ + δ / (|v_n| Δt), 0, 1),
///
/// and weighting the dashpots by w restores second order whatever the phase.
///
/// `overlap` δ \[m\] (negative: gap), `normal_velocity` v_n = v_rel·n \[m/s\], `time_step` Δt \[s\].
#[inline(always)]
pub fn dashpot_window_weight<T: Real>(overlap: T, normal_velocity: T, time_step: T) -> T {
    let half_sweep = T::splat(0.5) * normal_velocity.abs() * time_step;
    let ramp = T::splat(0.5) + T::splat(0.5) * overlap / half_sweep;
    T::select(
        overlap.ge(half_sweep),
        T::splat(1.0),
        T::select(overlap.le(-half_sweep), T::splat(0.0), ramp),
    )
}

/// The dashpot's share w of the first force evaluation of a run, at t = 0: it kicks only the
/// first half step [0, Δt/2] (velocity Verlet's first half kick), so with the overlap linear
/// in time, δ(t') ≈ δ − v_n t', the share of that half window spent in contact is
///
///   approaching (v_n < 0): w = clamp(1 + 2δ / (|v_n| Δt), 0, 1),
///   separating (v_n ≥ 0): w = clamp(2δ / (|v_n| Δt), 0, 1),
///
/// (a contact met within the first step then gets the dashpot impulse it would get later).
/// Arguments as [`dashpot_window_weight`].
#[inline(always)]
pub fn dashpot_window_weight_at_start<T: Real>(overlap: T, normal_velocity: T, time_step: T) -> T {
    let (zero, one) = (T::splat(0.0), T::splat(1.0));
    let half_sweep = T::splat(0.5) * normal_velocity.abs() * time_step;
    let approaching = zero.gt(normal_velocity);
    let start = T::select(approaching, one, zero);
    // δ / (½ |v_n| Δt), infinite-safe: a contact at rest is in (δ > 0) or out.
    let ratio = T::select(half_sweep.gt(zero), overlap / half_sweep.max(T::splat(1e-300)), zero);
    let ramp = (start + ratio).max(zero);
    let w = T::select(ramp.ge(one), one, ramp);
    T::select(half_sweep.gt(zero), w, T::select(overlap.gt(zero), one, zero))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_weight_is_the_in_contact_fraction() {
        assert_eq!(dashpot_window_weight(1e-6, 0.0, 1e-6), 1.0);
        assert_eq!(dashpot_window_weight(0.0, 0.2, 1e-6), 0.5);
        assert!((dashpot_window_weight(0.05e-6, -0.2, 1e-6) - 0.75).abs() < 1e-12);
        assert!((dashpot_window_weight(-0.05e-6, 0.2, 1e-6) - 0.25).abs() < 1e-12);
        assert_eq!(dashpot_window_weight(-0.2e-6, 0.2, 1e-6), 0.0);
        // At the start the window is [0, Δt/2]: a gap closed at Δt/4 leaves half of it.
        let (v, dt) = (0.2, 1e-6);
        assert!((dashpot_window_weight_at_start(-0.25 * v * dt, -v, dt) - 0.5).abs() < 1e-12);
        assert_eq!(dashpot_window_weight_at_start(-0.6 * v * dt, -v, dt), 0.0);
        assert_eq!(dashpot_window_weight_at_start(1e-9, -v, dt), 1.0);
        assert!((dashpot_window_weight_at_start(0.25 * v * dt, v, dt) - 0.5).abs() < 1e-12);
        assert_eq!(dashpot_window_weight_at_start(1e-9, 0.0, dt), 1.0);
        assert_eq!(dashpot_window_weight_at_start(-1e-9, 0.0, dt), 0.0);
    }
}
