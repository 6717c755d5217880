//! The contact law: pure functions of plain numbers, shared by particle–particle and
//! particle–wall contacts (docs/method.md §1, §4.1; docs/contact.md).
//!
//! A law is composed of four parts, each in its own file and each generic over `f64` and the
//! four lanes `f64x4`: the elastic normal force ([`normal_elastic`]), the normal damping
//! ([`normal_damping`]), the tangential spring ([`tangential`]) and the friction limit
//! ([`friction`]). [`ContactLaw::evaluate`] runs them in order; [`SpringDashpot`] is the law
//! demcfd uses. The kinematics every law reads (relative velocity, the slip over a step) are
//! here.
//!
//! # Conventions
//! - `normal` n is the unit vector from the other body towards particle i: the direction in
//!   which a repulsive force pushes i.
//! - `relative_velocity` is the velocity of i's contact point relative to the other body's
//!   contact point: v_rel = v_i − v_j − (r_i ω_i + r_j ω_j) × n for a pair,
//!   v_rel = v_i − V_wall − r_i ω_i × n for a wall.
//! - The tangential history δ_t is i's accumulated tangential displacement relative to the
//!   other body; the other body's history of the same contact is −δ_t.
//! - **End of contact**: a contact exists while the overlap δ_n > 0. The normal force is the
//!   full linear spring–dashpot k δ_n + η v_n, which may turn slightly tensile near the end of
//!   a contact (the dashpot then outweighs the spring); it is not clipped at zero, so a
//!   binary impact rebounds with exactly the restitution e it was built from (clipping raises
//!   e, 0.9 → 0.902, 0.3 → 0.397). The contact ends when the overlap returns to zero; its
//!   tangential history is then erased. The Coulomb limit uses the compressive part only,
//!   μ max(F_n, 0), so a tensile instant transmits no friction.

pub mod friction;
pub mod normal_damping;
pub mod normal_elastic;
pub mod tangential;

pub use friction::{window_friction, Coulomb, FrictionLimit};
pub use normal_damping::{
    dashpot_window_weight, dashpot_window_weight_at_start, normal_damping, NormalDamping, ViscousDashpot,
};
pub use normal_elastic::{LinearSpring, NormalElastic};
pub use tangential::{CundallStrack, TangentialSpring};

use crate::dem::material::PairLaw;
use crate::lanes::Vec3;
use crate::lanes::{Real, V3};
use wide::f64x4;

/// Force of one contact on particle i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Total contact force on i, F_n + F_t \[N\].
    pub force: Vec3,
    /// n × F_t \[N\]: the torque on i is −r_i (n × F_t), on the other particle −r_j (n × F_t).
    pub normal_cross_tangential: Vec3,
    /// Signed normal force F_n = k s + η (−v_rel·n) \[N\], positive when repulsive.
    pub normal_force: f64,
}

/// Linear spring–dashpot contact with a Cundall–Strack tangential spring and Coulomb slider.
///
/// Normal:      F_n = (k s − w η (v*·n)) n,   η = 2ζ sqrt(m* k) ([`normal_damping`])
/// Tangential:  δ_t ← R(δ_t) + Δs_t,   F_t = −k_t δ_t − w η_t v*_t,   |F_t| ≤ μ max(F_n, 0)
///
/// - **The spring is advanced like a position.** Δs is the relative displacement of the two
///   contact points over the step, Δt times the relative velocity at the half step
///   t + Δt/2 ([`pair_slip_increment`], [`wall_slip_increment`]): the velocity the drift moves
///   the centres with. The tangential spring is then integrated by the same leapfrog as the
///   positions, second order in Δt and without numerical dissipation. (Advancing it with the
///   predicted end-of-step velocity v* instead adds Δt²/2 · a_t per step, a spurious
///   tangential dashpot of about k_t Δt/2: first order, the rebound spin of a sticking impact
///   wrong by a factor of three at t_c/20.) Δs_t is its part in the tangent plane.
/// - **History rotation**: R turns the old history into the current tangent plane keeping
///   its length (projection and rescaling; exact to second order in the normal's turn).
/// - **Dashpots** act on the predicted v* (v_t* its tangential part), as the normal dashpot
///   does, which keeps them second order.
/// - **Coulomb truncation**: when |−k_t δ_t − w η_t v*_t| exceeds μ max(F_n, 0) at time t,
///   δ_t is reset to −(F_t + w η_t v*_t)/k_t so that it stays on the limit (its state at t).
/// - **Friction over the kick window**: the force kicks the window [t − Δt/2, t + Δt/2]. Where
///   the limit μ F_n crosses zero or the trial force within it (a contact that sticks until
///   its normal force turns tensile, which happens before the overlap ends when there is a
///   normal dashpot, would otherwise lose its whole tangential force in one step, a first
///   order impulse error), the magnitude applied is the window average of
///   max(0, min(|F_t,trial|(t′), μ F_n(t′))) with both taken linear across the window
///   ([`window_friction`], `friction_window`: the window length, Δt, or Δt/2 at the start);
///   away from such crossings it is the usual min(|F_t,trial|, μ F_n), to the bit.
///
/// w is the dashpot's share of the kick window, [`dashpot_window_weight`]: 1 inside a contact,
/// the in-contact fraction of the window in the step where a contact begins or ends; the caller
/// passes η as `damping` and w as `weight`. With `spring_displacement <= 0` (the window
/// straddles the start or end of a contact but the overlap at the step is not positive) the
/// weighted dashpots act, the history passed in (the contact's, in the step after it ended)
/// acts for the share of the window before the end, and the history is erased.
///
/// | argument | symbol | unit |
/// |---|---|---|
/// | `law` | k, k_t, 2ζ sqrt(k), η_t/η, μ | N/m, N/m, N s m⁻¹ kg^-½, -, - |
/// | `normal` | n (unit, towards i) | - |
/// | `spring_displacement` | s = δ_n for a pair, δ_n \|∇φ\| for an SDF wall | m |
/// | `relative_velocity` | v* (contact point of i relative to the other, predicted at t) | m/s |
/// | `slip` | Δs = Δt v_rel(t − Δt/2) (0 at the start of a run) | m |
/// | `damping` | η, the normal dashpot | N s/m |
/// | `weight` | w, its share of the kick window | - |
/// | `friction_window` | length of the kick window (Δt; Δt/2 at t = 0) | s |
/// | `history` | δ_t, updated in place | m |
///
/// References: Cundall & Strack, Géotechnique 29 (1979); Tsuji et al., Powder Technol. 71
/// (1992); the history rotation follows LAMMPS `pair gran/hooke/history`; docs/contact.md
/// gives the derivation and the convergence study.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn spring_dashpot_contact(
    law: &PairLaw,
    normal: Vec3,
    spring_displacement: f64,
    relative_velocity: Vec3,
    slip: Vec3,
    damping: f64,
    weight: f64,
    friction_window: f64,
    history: &mut Vec3,
) -> ContactForce {
    let mut h = V3::from(*history);
    let (force, lever, normal_force) = SpringDashpot::of(law).evaluate(
        V3::from(normal),
        spring_displacement,
        V3::from(relative_velocity),
        V3::from(slip),
        damping,
        weight,
        friction_window,
        &mut h,
    );
    *history = h.into();
    ContactForce {
        force: force.into(),
        normal_cross_tangential: lever.into(),
        normal_force,
    }
}

/// The relative displacement Δs \[m\] of the contact points of a pair over the step that ends
/// at t, from the half-step velocities (the ones the drift moved the centres with) and the
/// half-step geometry:
///
///   Δs = Δt [Δv − (r_i ω_i + r_j ω_j) × n_½]_{t − Δt/2},   tangent at n_½,
///
/// with v(t − Δt/2) = v* − Δv_kick, r ω(t − Δt/2) = r ω* − r Δω_kick (the kick Δt/2 · F/m,
/// Δt/2 · T/I that the prediction added) and the half-step normal n_½ = n − ε d ṅ,
/// ε = Δt/(2 |x_i − x_j|), d ṅ = Δv − n (n·Δv) the normal's turn. To second order, and with
/// the component along n left for the kernel's projection into the plane at t:
///
///   Δs/Δt = v*_rel − Δv_kick + r Δω_kick × n + ε [(r_i ω*_i + r_j ω*_j) × d ṅ + v_n d ṅ],
///
/// d ṅ = v*_rel − v_n n + (r_i ω*_i + r_j ω*_j) × n. The ε terms are what the turn of the
/// normal over half a step makes of the spin and of the approach (without them the pair
/// impact of the convergence test is order 1.83 instead of 2.06: the approach v_n taken along
/// the normal at t leaves v_n Δt²/2 ṅ in the tangent plane each step). The midpoint rule
/// makes Δs second-order accurate.
///
/// | argument | symbol | unit |
/// |---|---|---|
/// | `normal`, `inverse_distance` | n, 1/\|x_i − x_j\| at t | -, 1/m |
/// | `relative_velocity`, `normal_velocity` | v*_rel (as the kernel's), v_n = v*_rel·n | m/s |
/// | `surface_spin_sum` | r_i ω*_i + r_j ω*_j | m/s |
/// | `kick_difference` | Δv_kick,i − Δv_kick,j | m/s |
/// | `kick_spin_sum` | r_i Δω_kick,i + r_j Δω_kick,j | m/s |
/// | `time_step` | Δt | s |
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn pair_slip_increment<T: Real>(
    normal: V3<T>,
    inverse_distance: T,
    relative_velocity: V3<T>,
    normal_velocity: T,
    surface_spin_sum: V3<T>,
    kick_difference: V3<T>,
    kick_spin_sum: V3<T>,
    time_step: T,
) -> V3<T> {
    let half_step = relative_velocity - kick_difference + kick_spin_sum.cross(normal);
    let turn = relative_velocity - normal.scale(normal_velocity) + surface_spin_sum.cross(normal);
    let turned = surface_spin_sum.cross(turn) + turn.scale(normal_velocity);
    let epsilon = T::splat(0.5) * time_step * inverse_distance;
    (half_step + turned.scale(epsilon)).scale(time_step)
}

/// The relative displacement Δs \[m\] of a particle's contact point against a wall over the
/// step that ends at t: Δs = Δt [v(t − Δt/2) − V_wall(x_c) − r ω(t − Δt/2) × n], with the
/// half-step velocities as in [`pair_slip_increment`] and the wall's material velocity at the
/// contact point now. The normal is the one at t: exact on a plane; on a curved wall of radius
/// R_w the half-step normal would differ by O(Δt |v_t|/R_w), which this leaves out (walls are
/// far flatter than a pair contact, whose normal turns at |v_t|/(r_i + r_j)).
///
/// `relative_velocity` v* − V_wall − r ω* × n, `kick`, `kick_spin` the particle's Δv_kick,
/// r Δω_kick \[m/s\], `normal` n, `time_step` Δt \[s\].
#[inline(always)]
pub fn wall_slip_increment(relative_velocity: Vec3, kick: Vec3, kick_spin: Vec3, normal: Vec3, time_step: f64) -> Vec3 {
    (relative_velocity - kick + kick_spin.cross(&normal)) * time_step
}

/// A contact law composed of its four parts: the elastic normal force, the normal damping,
/// the tangential spring and the friction limit. Each part is a small type in its own file
/// ([`normal_elastic`], [`normal_damping`], [`tangential`], [`friction`]); a new law adds a
/// file with the part it changes and composes it here. Every part is generic over the lane
/// type `T` (`f64`, or `f64x4` for four contacts at once) and inlined into
/// [`ContactLaw::evaluate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw<Normal, Damping, Tangential, Friction> {
    /// Elastic normal force F_e(s).
    pub normal: Normal,
    /// Normal damping.
    pub damping: Damping,
    /// Tangential spring and dashpot.
    pub tangential: Tangential,
    /// Friction limit.
    pub friction: Friction,
}

/// demcfd's contact law: a linear spring–dashpot normal force with a Cundall–Strack
/// tangential spring and Coulomb's limit (see [`spring_dashpot_contact`]).
pub type SpringDashpot<T> = ContactLaw<LinearSpring<T>, ViscousDashpot, CundallStrack<T>, Coulomb<T>>;

impl SpringDashpot<f64> {
    /// The law of `law`'s parameters.
    #[inline(always)]
    pub fn of(law: &PairLaw) -> Self {
        ContactLaw {
            normal: LinearSpring::of(law),
            damping: ViscousDashpot,
            tangential: CundallStrack::of(law),
            friction: Coulomb::of(law),
        }
    }

    /// The same law in all four lanes.
    #[inline(always)]
    pub fn splat(&self) -> SpringDashpot<f64x4> {
        ContactLaw {
            normal: self.normal.splat(),
            damping: ViscousDashpot,
            tangential: self.tangential.splat(),
            friction: self.friction.splat(),
        }
    }

    /// The laws of four contacts as lanes.
    #[inline(always)]
    pub fn pack(laws: [&PairLaw; 4]) -> SpringDashpot<f64x4> {
        let parts = laws.map(SpringDashpot::of);
        ContactLaw {
            normal: LinearSpring::pack(parts.each_ref().map(|p| &p.normal)),
            damping: ViscousDashpot,
            tangential: CundallStrack::pack(parts.each_ref().map(|p| &p.tangential)),
            friction: Coulomb::pack(parts.each_ref().map(|p| &p.friction)),
        }
    }
}

impl<Normal, Damping, Tangential, Friction> ContactLaw<Normal, Damping, Tangential, Friction> {
    /// The force of one contact (`T = f64`) or four at once (`T = f64x4`), written with
    /// selects instead of branches; returns (F, n × F_t, F_n). The stages of the law, in
    /// order: the normal force F_n = F_e(s) + F_d; the tangential history advanced to t and
    /// its trial force; the history kept on the friction limit where the trial force exceeds
    /// it (its state at t); the force applied over the kick window. Arguments and units as
    /// [`spring_dashpot_contact`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn evaluate<T: Real>(
        &self,
        normal: V3<T>,
        spring_displacement: T,
        relative_velocity: V3<T>,
        slip: V3<T>,
        damping: T,
        weight: T,
        friction_window: T,
        history: &mut V3<T>,
    ) -> (V3<T>, V3<T>, T)
    where
        Normal: NormalElastic<T>,
        Damping: NormalDamping<T>,
        Tangential: TangentialSpring<T>,
        Friction: FrictionLimit<T>,
    {
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        let vn = relative_velocity.dot(normal);
        let vt = relative_velocity - normal.scale(vn);
        let in_contact = spring_displacement.gt(zero);

        // Normal force.
        let dashpot = self.damping.coefficient(damping, weight);
        let normal_force = self.normal.force(spring_displacement) + self.damping.force(dashpot, vn);

        // Tangential history at t and its trial force.
        let h = *history;
        let advanced = self
            .tangential
            .advance(h, normal, slip, vn, spring_displacement, friction_window);
        let h = V3::select(in_contact, advanced, h);
        let dashpot_t = self.tangential.dashpot(dashpot);
        let trial = self.tangential.trial(h, vt, dashpot_t);

        // The friction limit at t: the history stays on it while slipping.
        let limit = self.friction.limit(normal_force);
        let trial2 = trial.norm_squared();
        let trial_len = trial2.sqrt();
        let inverse_len = one / trial_len;
        let slip_now = trial2.gt(limit * limit);
        let ft_now = trial.scale(T::select(slip_now, limit * inverse_len, one));
        let on_limit = self.tangential.history_for(ft_now, vt, dashpot_t);
        let kept = V3::select(slip_now, on_limit, h);
        *history = V3::select(in_contact, kept, V3::zero());

        // The force over the kick window (see [`window_friction`]): the limit follows F_n
        // continued linearly past the end of the contact (with the whole dashpot, so that in
        // the step after a contact ends the history it had acts for the part of the window
        // before its limit reached zero), the trial force's length changes at
        // F̂·(dF_t/dt).
        let continued = T::select(
            in_contact,
            normal_force,
            self.normal.continued(spring_displacement) + self.damping.force(damping, vn),
        );
        let limit_change = self
            .friction
            .limit_change(self.normal.stiffness(spring_displacement), vn, friction_window);
        let trial_rate = self.tangential.trial_rate(trial, vt) * inverse_len;
        let trial_change = T::select(trial2.gt(zero), trial_rate * friction_window, zero);
        let applied = self.friction.applied(trial_len, trial_change, continued, limit_change);
        // A sticking spring (applied = |trial|; also no trial force at all) acts in full.
        let reduced = T::and(trial2.gt(zero), trial_len.gt(applied));
        let ft = trial.scale(T::select(reduced, applied * inverse_len, one));
        (normal.scale(normal_force) + ft, normal.cross(ft), normal_force)
    }
}

/// Builds the lane constructors of a contact-law part `Part<T> { fields }`: `splat` (one
/// part in all four lanes) and `pack` (four contacts' parts as lanes).
macro_rules! lane_part {
    ($part:ident { $($field:ident),* $(,)? }) => {
        impl $part<f64> {
            /// The same part in all four lanes.
            #[inline(always)]
            pub fn splat(&self) -> $part<wide::f64x4> {
                $part { $($field: wide::f64x4::splat(self.$field)),* }
            }

            /// The parts of four contacts as lanes.
            #[inline(always)]
            pub fn pack(parts: [&Self; 4]) -> $part<wide::f64x4> {
                $part {
                    $($field: wide::f64x4::new([
                        parts[0].$field,
                        parts[1].$field,
                        parts[2].$field,
                        parts[3].$field,
                    ])),*
                }
            }
        }
    };
}
use lane_part;

/// Effective mass m* = m_i m_j / (m_i + m_j) \[kg\] from the inverse masses \[1/kg\]; the
/// other particle's mass against a fixed one (inverse mass 0), and 0 between two fixed ones
/// (no dashpot where nothing can move).
#[inline(always)]
pub fn effective_mass(inverse_mass_i: f64, inverse_mass_j: f64) -> f64 {
    let sum = inverse_mass_i + inverse_mass_j;
    if sum > 0.0 {
        1.0 / sum
    } else {
        0.0
    }
}

/// Relative velocity of i's contact point with respect to j's \[m/s\]:
/// v_rel = v_i − v_j − (r_i ω_i + r_j ω_j) × n, with n the unit normal from j to i.
#[inline(always)]
pub fn pair_relative_velocity(
    normal: Vec3,
    velocity_i: Vec3,
    velocity_j: Vec3,
    radius_i: f64,
    angular_velocity_i: Vec3,
    radius_j: f64,
    angular_velocity_j: Vec3,
) -> Vec3 {
    (velocity_i - velocity_j) - (angular_velocity_i * radius_i + angular_velocity_j * radius_j).cross(&normal)
}

#[cfg(test)]
mod tests;
