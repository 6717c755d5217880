//! Contact-force kernels: pure functions of plain numbers, shared by particle–particle and
//! particle–wall contacts (SPEC §1, §4.1).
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

use crate::lanes::{Real, V3};
use crate::material::PairLaw;
use crate::Vec3;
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
/// Normal:      F_n = (k s − w η (v_rel·n)) n,   η = 2ζ sqrt(m* k) ([`normal_damping`])
/// Tangential:  δ_t ← R(δ_t) + v_t Δt,   F_t = −k_t δ_t − w η_t v_t,   |F_t| ≤ μ max(F_n, 0)
/// where R rotates the old history into the current tangent plane keeping its length and, when
/// the slider slips, δ_t is reset to −(F_t + w η_t v_t)/k_t so that it stays on the limit.
///
/// w is the dashpot's share of the kick window, [`dashpot_window_weight`]: 1 inside a contact,
/// the in-contact fraction of the window in the step where a contact begins or ends; the caller
/// passes the weighted dashpot w η as `damping`. With `spring_displacement <= 0` (the window
/// straddles the start or end of a contact but the overlap at the step is not positive) only
/// the weighted dashpots act and the history is left untouched.
///
/// | argument | symbol | unit |
/// |---|---|---|
/// | `law` | k, k_t, 2ζ sqrt(k), η_t/η, μ | N/m, N/m, N s m⁻¹ kg^-½, -, - |
/// | `normal` | n (unit, towards i) | - |
/// | `spring_displacement` | s = δ_n for a pair, δ_n \|∇φ\| for an SDF wall | m |
/// | `relative_velocity` | v_rel (contact point of i relative to the other) | m/s |
/// | `damping` | w η, the weighted normal dashpot | N s/m |
/// | `time_step` | Δt | s |
/// | `history` | δ_t, updated in place | m |
///
/// References: Cundall & Strack, Géotechnique 29 (1979); Tsuji et al., Powder Technol. 71
/// (1992); the tangential update follows LAMMPS `pair gran/hooke/history`.
#[inline(always)]
pub fn spring_dashpot_contact(
    law: &PairLaw,
    normal: Vec3,
    spring_displacement: f64,
    relative_velocity: Vec3,
    damping: f64,
    time_step: f64,
    history: &mut Vec3,
) -> ContactForce {
    let mut h = V3::from(*history);
    let (force, lever, normal_force) = spring_dashpot(
        &LawLanes::from(law),
        V3::from(normal),
        spring_displacement,
        V3::from(relative_velocity),
        damping,
        time_step,
        &mut h,
    );
    *history = h.into();
    ContactForce {
        force: force.into(),
        normal_cross_tangential: lever.into(),
        normal_force,
    }
}

/// The parameters of [`PairLaw`] that the kernel reads, per lane.
#[derive(Debug, Clone, Copy)]
pub struct LawLanes<T> {
    /// k \[N/m\].
    pub stiffness: T,
    /// k_t \[N/m\].
    pub tangential_stiffness: T,
    /// η_t/η \[-\].
    pub tangential_damping_ratio: T,
    /// μ \[-\].
    pub friction: T,
}

impl From<&PairLaw> for LawLanes<f64> {
    #[inline(always)]
    fn from(l: &PairLaw) -> Self {
        LawLanes {
            stiffness: l.stiffness,
            tangential_stiffness: l.tangential_stiffness,
            tangential_damping_ratio: l.tangential_damping_ratio,
            friction: l.friction,
        }
    }
}

impl LawLanes<f64x4> {
    /// The laws of four contacts as lanes.
    #[inline(always)]
    pub fn pack(l: [&PairLaw; 4]) -> Self {
        let get = |f: fn(&PairLaw) -> f64| f64x4::new([f(l[0]), f(l[1]), f(l[2]), f(l[3])]);
        LawLanes {
            stiffness: get(|l| l.stiffness),
            tangential_stiffness: get(|l| l.tangential_stiffness),
            tangential_damping_ratio: get(|l| l.tangential_damping_ratio),
            friction: get(|l| l.friction),
        }
    }
}

/// [`spring_dashpot_contact`] for one contact (`f64`) or four at once (`f64x4`), written with
/// selects instead of branches; returns (F, n × F_t, F_n). Arguments as there.
#[inline(always)]
pub fn spring_dashpot<T: Real>(
    law: &LawLanes<T>,
    normal: V3<T>,
    spring_displacement: T,
    relative_velocity: V3<T>,
    damping: T,
    time_step: T,
    history: &mut V3<T>,
) -> (V3<T>, V3<T>, T) {
    let (zero, one) = (T::splat(0.0), T::splat(1.0));
    let eta = damping;
    let vn = relative_velocity.dot(normal);
    let normal_force = law.stiffness * spring_displacement.max(zero) - eta * vn;
    let vt = relative_velocity - normal.scale(vn);
    let in_contact = spring_displacement.gt(zero);

    // Rotate the history into the current tangent plane, keeping its magnitude. When the
    // normal has turned so little that the length lost by projecting is below round-off
    // ((δ_t·n)² <= 1e-16 |δ_t|²), the projection alone is that rotation.
    let h = *history;
    let along = h.dot(normal);
    let old_len2 = h.norm_squared();
    let projected = h - normal.scale(along);
    let new_len2 = projected.norm_squared();
    let rescale = T::and((along * along).gt(T::splat(1e-16) * old_len2), new_len2.gt(zero));
    let factor = T::select(rescale, (old_len2 / new_len2).sqrt(), one);
    let rotated = projected.scale(factor) + vt.scale(time_step);
    let h = V3::select(in_contact, rotated, h);

    let kt = law.tangential_stiffness;
    let eta_t = eta * law.tangential_damping_ratio;
    let trial = -h.scale(kt) - vt.scale(eta_t);
    let limit = law.friction * normal_force.max(zero);
    let trial2 = trial.norm_squared();
    let slip = trial2.gt(limit * limit);
    let ft = trial.scale(T::select(slip, limit / trial2.sqrt(), one));
    let on_limit = -(ft + vt.scale(eta_t)).scale(one / kt);
    *history = V3::select(T::and(slip, in_contact), on_limit, h);
    (normal.scale(normal_force) + ft, normal.cross(ft), normal_force)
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

/// Effective mass m* = m_i m_j / (m_i + m_j) \[kg\] from the inverse masses \[1/kg\].
#[inline(always)]
pub fn effective_mass(inverse_mass_i: f64, inverse_mass_j: f64) -> f64 {
    1.0 / (inverse_mass_i + inverse_mass_j)
}

/// Normal dashpot η = 2ζ sqrt(m* k) \[N s/m\] of `law` at effective mass `effective_mass`
/// \[kg\] (SPEC §1: η = −2 ln e sqrt(m* k / (π² + ln² e))).
#[inline(always)]
pub fn normal_damping(law: &PairLaw, effective_mass: f64) -> f64 {
    law.damping_per_sqrt_mass * effective_mass.sqrt()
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
mod tests {
    use super::*;
    use crate::material::ContactParameters;
    use proptest::prelude::*;

    fn law() -> PairLaw {
        PairLaw::new(&ContactParameters::seed())
    }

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

    #[test]
    fn pure_normal_compression_gives_spring_force() {
        let mut h = Vec3::zeros();
        let f = spring_dashpot_contact(
            &law(),
            Vec3::z(),
            1e-6,
            Vec3::zeros(),
            normal_damping(&law(), 1e-8),
            1e-6,
            &mut h,
        );
        assert!((f.force.z - 50.0e-6).abs() < 1e-18);
        assert_eq!(f.force.x, 0.0);
        assert_eq!(h, Vec3::zeros());
    }

    #[test]
    fn sliding_force_sits_on_coulomb_limit_and_history_stays_consistent() {
        let mut h = Vec3::zeros();
        let l = law();
        let dt = 1e-6;
        for _ in 0..1000 {
            let f = spring_dashpot_contact(
                &l,
                Vec3::z(),
                1e-6,
                Vec3::new(0.1, 0.0, 0.0),
                normal_damping(&l, 1e-8),
                dt,
                &mut h,
            );
            let ft = f.force - Vec3::z() * f.force.z;
            assert!(ft.norm() <= l.friction * f.normal_force * (1.0 + 1e-12));
        }
        let f = spring_dashpot_contact(
            &l,
            Vec3::z(),
            1e-6,
            Vec3::new(0.1, 0.0, 0.0),
            normal_damping(&l, 1e-8),
            dt,
            &mut h,
        );
        assert!((f.force.x + l.friction * f.normal_force).abs() < 1e-15);
    }

    #[test]
    fn history_is_rotated_into_the_tangent_plane_with_its_length() {
        let mut h = Vec3::new(1e-7, 0.0, 0.0);
        let n = Vec3::new(0.1, 0.0, 1.0).normalize();
        spring_dashpot_contact(
            &law(),
            n,
            1e-5,
            Vec3::zeros(),
            normal_damping(&law(), 1e-8),
            1e-6,
            &mut h,
        );
        assert!(h.dot(&n).abs() < 1e-20);
        assert!((h.norm() - 1e-7).abs() < 1e-20);
    }

    /// A pair seen from j is the pair seen from i with n → −n, v_rel → −v_rel, δ_t → −δ_t:
    /// the kernel must return exactly the opposite force (Newton's third law, bit for bit).
    #[test]
    fn pair_kernel_is_exactly_antisymmetric() {
        let l = law();
        let n = Vec3::new(0.3, -0.2, 0.9).normalize();
        let v = Vec3::new(0.01, -0.3, 0.2);
        let mut hi = Vec3::new(1e-8, 2e-8, -1e-8);
        let mut hj = -hi;
        let fi = spring_dashpot_contact(&l, n, 2e-6, v, 0.7 * normal_damping(&l, 1e-8), 1e-6, &mut hi);
        let fj = spring_dashpot_contact(&l, -n, 2e-6, -v, 0.7 * normal_damping(&l, 1e-8), 1e-6, &mut hj);
        assert_eq!(fi.force, -fj.force);
        assert_eq!(hi, -hj);
        assert_eq!(fi.normal_cross_tangential, fj.normal_cross_tangential);
    }

    fn rotation_from(axis: [f64; 3], angle: f64) -> nalgebra::Rotation3<f64> {
        let a = Vec3::from(axis);
        if a.norm() < 1e-9 {
            nalgebra::Rotation3::identity()
        } else {
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), angle)
        }
    }

    proptest! {
        /// Frame invariance: rotating and translating the whole configuration (positions,
        /// velocities, angular velocities, history) rotates the force and the torques with it.
        #[test]
        fn pair_force_is_frame_invariant(
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in 0.0f64..std::f64::consts::TAU,
            shift in prop::array::uniform3(-0.05f64..0.05),
            dir in prop::array::uniform3(-1.0f64..1.0),
            overlap in 1e-7f64..2e-5,
            vi in prop::array::uniform3(-1.0f64..1.0),
            vj in prop::array::uniform3(-1.0f64..1.0),
            wi in prop::array::uniform3(-500.0f64..500.0),
            wj in prop::array::uniform3(-500.0f64..500.0),
            h0 in prop::array::uniform3(-1e-6f64..1e-6),
        ) {
            let d = Vec3::from(dir);
            prop_assume!(d.norm() > 1e-3);
            let (ri, rj) = (125e-6, 100e-6);
            let xj = Vec3::zeros();
            let xi = d.normalize() * (ri + rj - overlap);
            let eval = |rot: &nalgebra::Rotation3<f64>, t: Vec3| {
                let (xi, xj) = (rot * xi + t, rot * xj + t);
                let sep = xi - xj;
                let n = sep / sep.norm();
                let vrel = pair_relative_velocity(n, rot * Vec3::from(vi), rot * Vec3::from(vj), ri, rot * Vec3::from(wi), rj, rot * Vec3::from(wj));
                let mut h = rot * Vec3::from(h0);
                let f = spring_dashpot_contact(&law(), n, ri + rj - sep.norm(), vrel, normal_damping(&law(), 5e-9), 1e-6, &mut h);
                (f, h)
            };
            let (f0, h0r) = eval(&nalgebra::Rotation3::identity(), Vec3::zeros());
            let rot = rotation_from(axis, angle);
            let (f1, h1) = eval(&rot, Vec3::from(shift));
            let scale = f0.force.norm().max(1e-12);
            prop_assert!((rot * f0.force - f1.force).norm() <= 1e-8 * scale);
            prop_assert!((rot * f0.normal_cross_tangential - f1.normal_cross_tangential).norm() <= 1e-8 * scale);
            prop_assert!((rot * h0r - h1).norm() <= 1e-8 * h0r.norm().max(1e-12));
        }
    }
}
