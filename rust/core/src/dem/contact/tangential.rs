//! The tangential part of a contact: the spring that remembers the contact's tangential
//! displacement, and the dashpot on the tangential relative velocity.

use crate::dem::material::PairLaw;
use crate::lanes::{Real, V3};

/// The tangential force of a contact law, before the friction limit truncates it.
pub trait TangentialSpring<T: Real>: Copy {
    /// The tangential dashpot η_t \[N s/m\] from the normal one acting over the window
    /// \[N s/m\] (so that it shares the normal dashpot's window weight).
    fn dashpot(&self, normal_dashpot: T) -> T;
    /// The history δ_t \[m\] advanced to t: the old one turned into the tangent plane at n
    /// keeping its length, plus the tangential part of the slip Δs \[m\] the contact made over
    /// the step (only its in-contact share in the step a contact begins: the overlap s \[m\]
    /// was gained at −v_n \[m/s\] over about s/(−v_n Δt) of the window `window` \[s\]).
    fn advance(
        &self,
        history: V3<T>,
        normal: V3<T>,
        slip: V3<T>,
        normal_velocity: T,
        spring_displacement: T,
        window: T,
    ) -> V3<T>;
    /// The trial force F_t \[N\] of history δ_t \[m\] at tangential velocity v_t \[m/s\] with
    /// tangential dashpot η_t \[N s/m\].
    fn trial(&self, history: V3<T>, tangential_velocity: V3<T>, dashpot: T) -> V3<T>;
    /// The history δ_t \[m\] whose trial force is `force` \[N\] (the inverse of
    /// [`TangentialSpring::trial`]): where the friction limit truncates the force, the spring
    /// is reset to it.
    fn history_for(&self, force: V3<T>, tangential_velocity: V3<T>, dashpot: T) -> V3<T>;
    /// |F_t| d|F_t|/dt \[N²/s\] from the spring alone: F_t·(dF_t/dt) with dF_t/dt = −k_t v_t.
    fn trial_rate(&self, trial: V3<T>, tangential_velocity: V3<T>) -> T;
}

/// Cundall–Strack tangential spring with a viscous dashpot: F_t = −k_t δ_t − η_t v_t,
/// η_t = (η_t/η) η.
///
/// **History rotation** (`advance`): R turns the old history into the current tangent plane
/// keeping its length (projection and rescaling; exact to second order in the normal's turn;
/// LAMMPS `pair gran/hooke/history` does the same). When the normal has turned so little that
/// the length lost by projecting is below round-off ((δ_t·n)² ≤ 1e-16 |δ_t|²), the projection
/// alone is that rotation. The increment is the slip Δs = Δt v_rel(t − Δt/2) at the half step
/// (docs/contact.md "Stepping it at second order").
///
/// References: Cundall & Strack, Géotechnique 29 (1979); Tsuji et al., Powder Technol. 71
/// (1992).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CundallStrack<T> {
    /// k_t \[N/m\].
    pub stiffness: T,
    /// 1/k_t \[m/N\].
    pub compliance: T,
    /// η_t/η \[-\].
    pub damping_ratio: T,
}

impl CundallStrack<f64> {
    /// The tangential spring of `law`.
    #[inline(always)]
    pub fn of(law: &PairLaw) -> Self {
        CundallStrack {
            stiffness: law.tangential_stiffness,
            compliance: 1.0 / law.tangential_stiffness,
            damping_ratio: law.tangential_damping_ratio,
        }
    }
}

super::lane_part!(CundallStrack {
    stiffness,
    compliance,
    damping_ratio
});

impl<T: Real> TangentialSpring<T> for CundallStrack<T> {
    #[inline(always)]
    fn dashpot(&self, normal_dashpot: T) -> T {
        normal_dashpot * self.damping_ratio
    }

    #[inline(always)]
    fn advance(
        &self,
        history: V3<T>,
        normal: V3<T>,
        slip: V3<T>,
        normal_velocity: T,
        spring_displacement: T,
        window: T,
    ) -> V3<T> {
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        let along = history.dot(normal);
        let old_len2 = history.norm_squared();
        let projected = history - normal.scale(along);
        let new_len2 = projected.norm_squared();
        let rescale = T::and((along * along).gt(T::splat(1e-16) * old_len2), new_len2.gt(zero));
        let factor = T::select(rescale, (old_len2 / new_len2).sqrt(), one);
        // A contact that began within this step (no history yet, approaching) slips only over
        // its part of the step.
        let fresh = T::and(old_len2.le(zero), zero.gt(normal_velocity));
        let share = if T::any(fresh) {
            let share = spring_displacement / (-normal_velocity * window);
            T::select(T::and(fresh, one.gt(share)), share, one)
        } else {
            one
        };
        let slip_t = (slip - normal.scale(slip.dot(normal))).scale(share);
        projected.scale(factor) + slip_t
    }

    #[inline(always)]
    fn trial(&self, history: V3<T>, tangential_velocity: V3<T>, dashpot: T) -> V3<T> {
        -history.scale(self.stiffness) - tangential_velocity.scale(dashpot)
    }

    #[inline(always)]
    fn history_for(&self, force: V3<T>, tangential_velocity: V3<T>, dashpot: T) -> V3<T> {
        -(force + tangential_velocity.scale(dashpot)).scale(self.compliance)
    }

    #[inline(always)]
    fn trial_rate(&self, trial: V3<T>, tangential_velocity: V3<T>) -> T {
        -(trial.dot(tangential_velocity) * self.stiffness)
    }
}
