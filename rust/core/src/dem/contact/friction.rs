//! The friction limit of a contact: how large the tangential force may grow, and the force
//! it lets through over the step's kick window.

use crate::dem::material::PairLaw;
use crate::lanes::Real;

/// The friction limit of a contact law.
pub trait FrictionLimit<T: Real>: Copy {
    /// The largest tangential force \[N\] at normal force F_n \[N\] (positive: compressive),
    /// at the step's time t.
    fn limit(&self, normal_force: T) -> T;
    /// The change of the limit across the kick window \[N\] from the elastic normal stiffness
    /// dF_e/ds \[N/m\], the normal velocity v_n \[m/s\] and the window's length \[s\]
    /// (dF_n/dt ≈ −(dF_e/ds) v_n).
    fn limit_change(&self, normal_stiffness: T, normal_velocity: T, window: T) -> T;
    /// The tangential force magnitude \[N\] applied over the window: the trial force's length
    /// and its change across the window \[N\], the normal force continued past the end of a
    /// contact \[N\] and the limit's change \[N\].
    fn applied(&self, trial: T, trial_change: T, continued_normal_force: T, limit_change: T) -> T;
}

/// Coulomb's limit |F_t| ≤ μ max(F_n, 0), averaged over the kick window
/// ([`window_friction`]): a tensile instant transmits no friction, and where the limit or the
/// trial force crosses within the window the applied force is the window's average.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coulomb<T> {
    /// μ \[-\].
    pub friction: T,
}

impl Coulomb<f64> {
    /// The friction of `law`.
    #[inline(always)]
    pub fn of(law: &PairLaw) -> Self {
        Coulomb { friction: law.friction }
    }
}

super::lane_part!(Coulomb { friction });

impl<T: Real> FrictionLimit<T> for Coulomb<T> {
    #[inline(always)]
    fn limit(&self, normal_force: T) -> T {
        self.friction * normal_force.max(T::splat(0.0))
    }

    #[inline(always)]
    fn limit_change(&self, normal_stiffness: T, normal_velocity: T, window: T) -> T {
        -(self.friction * normal_stiffness * normal_velocity * window)
    }

    #[inline(always)]
    fn applied(&self, trial: T, trial_change: T, continued_normal_force: T, limit_change: T) -> T {
        window_friction(
            trial,
            trial_change,
            self.friction * continued_normal_force,
            limit_change,
        )
    }
}

/// The average over the kick window of the friction force magnitude max(0, min(T, L)), with
/// the trial force T and the Coulomb limit L both taken linear in time across the window
/// τ ∈ [−½, ½] (in steps): T(τ) = `trial` + `trial_change` τ, L(τ) = `limit` + `limit_change` τ.
///
/// Exact for the piecewise-linear integrand: the window splits where T and L cross, and each
/// part averages the positive part of its line. Where neither crosses the other nor zero
/// within the window it is min(T, L) at the centre, to the bit. This is what makes the
/// friction second order at the events of a contact: a spring that sticks until the normal
/// force turns tensile loses its force within one step (L crosses 0), and at the end of an
/// impact the limit sweeps through the trial force in a step or two (L crosses T fast); the
/// slow stick–slip transitions, where L and T meet at nearly equal rates, come out the same.
/// (Units: N, all four.)
#[inline(always)]
pub fn window_friction<T: Real>(trial: T, trial_change: T, limit: T, limit_change: T) -> T {
    let (zero, half) = (T::splat(0.0), T::splat(0.5));
    // Neither crossing within the window (the common case): the smaller at the centre.
    let gap = trial - limit;
    let gap_change = trial_change - limit_change;
    let (gap_low, gap_high) = (gap - half * gap_change, gap + half * gap_change);
    let same_side = (gap_low * gap_high).ge(zero);
    // (The trial force's own line may dip below zero where the spring passes through zero in
    // stick: its magnitude is V-shaped there, but its vector is linear and averages to the
    // trial itself, so that is regular too. No trial force, as for a pair within reach but
    // not touching, is regular whatever its limit.)
    let regular = T::or(
        T::and(same_side, (limit - half * limit_change.abs()).ge(zero)),
        zero.ge(trial),
    );
    let at_centre = T::select(trial.gt(limit), limit, trial);
    if T::all(regular) {
        return at_centre;
    }
    let general = window_friction_across(trial, trial_change, limit, limit_change);
    T::select(regular, at_centre, general)
}

/// The general case of [`window_friction`], where a crossing lies within the window: kept out
/// of line, so that the common case carries none of its registers.
#[cold]
#[inline(never)]
fn window_friction_across<T: Real>(trial: T, trial_change: T, limit: T, limit_change: T) -> T {
    let (zero, half, one) = (T::splat(0.0), T::splat(0.5), T::splat(1.0));
    let gap = trial - limit;
    let gap_change = trial_change - limit_change;
    let gap_low = gap - half * gap_change;
    let same_side = (gap_low * (gap + half * gap_change)).ge(zero);
    // Integral over [p, q] of the positive part of y(τ) = c + k τ.
    let positive_integral = |c: T, k: T, p: T, q: T| {
        let (yp, yq) = (c + k * p, c + k * q);
        let len = q - p;
        let both_above = T::and(yp.ge(zero), yq.ge(zero));
        let both_below = T::and(zero.ge(yp), zero.ge(yq));
        let top = yp.max(yq);
        let triangle = top * top * len / (T::splat(2.0) * (yq - yp).abs());
        T::select(
            both_above,
            half * (yp + yq) * len,
            T::select(both_below, zero, triangle),
        )
    };
    // D = T − L at the window's ends and centre; the limit is the smaller where D > 0.
    let crossing = -gap / gap_change;
    let crossing = T::select(
        crossing.ge(half),
        half,
        T::select((-half).ge(crossing), -half, crossing),
    );
    let split = T::select(same_side, half, crossing);
    let limit_first = T::select(
        same_side,
        T::select(gap.gt(zero), one, zero),
        T::select(gap_low.gt(zero), one, zero),
    )
    .gt(half);
    let first_limit = positive_integral(limit, limit_change, -half, split);
    let first_trial = positive_integral(trial, trial_change, -half, split);
    let then_limit = positive_integral(limit, limit_change, split, half);
    let then_trial = positive_integral(trial, trial_change, split, half);
    T::select(limit_first, first_limit + then_trial, first_trial + then_limit)
}
