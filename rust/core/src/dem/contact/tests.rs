//! Tests of [`super`].

use super::*;
use crate::dem::material::ContactParameters;
use proptest::prelude::*;

fn law() -> PairLaw {
    PairLaw::new(&ContactParameters::seed())
}

/// A Hertzian spring F_e = K s^(3/2): a part demcfd's law does not use, composed here
/// with the other three to show that a law is its parts.
#[derive(Debug, Clone, Copy)]
struct Hertz<T> {
    constant: T,
}

impl<T: Real> NormalElastic<T> for Hertz<T> {
    fn force(&self, s: T) -> T {
        let s = s.max(T::splat(0.0));
        self.constant * s * s.sqrt()
    }
    fn continued(&self, s: T) -> T {
        self.force(s)
    }
    fn stiffness(&self, s: T) -> T {
        T::splat(1.5) * self.constant * s.max(T::splat(0.0)).sqrt()
    }
}

/// A head-on elastic impact under the composed Hertz law lasts Hertz's contact time
/// t_c = 2.9432 δ_max / v, δ_max = (5 m v² / (4 K))^(2/5) (Johnson, Contact Mechanics
/// (1985) §11.1: 2 ∫₀¹ dx / sqrt(1 − x^(5/2)) = 2.9432), rebounds at the speed it came
/// in, and four lanes give the bits of one.
#[test]
fn a_law_composed_of_other_parts_runs_through_the_same_kernel() {
    let (mass, speed, constant) = (1e-6, 0.5, 1e6);
    let law = ContactLaw {
        normal: Hertz { constant },
        damping: ViscousDashpot,
        tangential: CundallStrack::of(&law()),
        friction: Coulomb::of(&law()),
    };
    let lanes = ContactLaw {
        normal: Hertz {
            constant: f64x4::splat(constant),
        },
        damping: ViscousDashpot,
        tangential: law.tangential.splat(),
        friction: law.friction.splat(),
    };
    let peak = (5.0 * mass * speed * speed / (4.0 * constant)).powf(0.4);
    let expected = 2.9432 * peak / speed;
    let dt = expected / 2000.0;
    // Velocity Verlet on the overlap s (approach speed −ṡ = v), from s = 0.
    let (mut s, mut v, mut t) = (0.0f64, speed, 0.0);
    let (mut h, mut h4) = (V3::<f64>::zero(), V3::<f64x4>::zero());
    let force = |s: f64, h: &mut V3<f64>, h4: &mut V3<f64x4>| {
        let n = V3::from(Vec3::z());
        let (f, _, _) = law.evaluate(n, s, V3::zero(), V3::zero(), 0.0, 1.0, dt, h);
        let up = V3 {
            x: f64x4::splat(0.0),
            y: f64x4::splat(0.0),
            z: f64x4::splat(1.0),
        };
        let (f4, _, _) = lanes.evaluate(
            up,
            f64x4::splat(s),
            V3::zero(),
            V3::zero(),
            f64x4::splat(0.0),
            f64x4::splat(1.0),
            f64x4::splat(dt),
            h4,
        );
        assert_eq!(f4.z.to_array(), [f.z; 4]);
        f.z
    };
    let mut a = -force(s, &mut h, &mut h4) / mass;
    loop {
        let v_half = v + 0.5 * dt * a;
        let s_new = s + dt * v_half;
        if s_new <= 0.0 {
            t += dt * s / (s - s_new);
            v = v_half;
            break;
        }
        s = s_new;
        a = -force(s, &mut h, &mut h4) / mass;
        v = v_half + 0.5 * dt * a;
        t += dt;
    }
    assert!((t / expected - 1.0).abs() < 1e-3, "contact time {t} against {expected}");
    assert!((-v / speed - 1.0).abs() < 1e-4, "rebound {v} against {speed}");
}

#[test]
fn pure_normal_compression_gives_spring_force() {
    let mut h = Vec3::zeros();
    let f = spring_dashpot_contact(
        &law(),
        Vec3::z(),
        1e-6,
        Vec3::zeros(),
        Vec3::zeros(),
        normal_damping(&law(), 1e-8),
        1.0,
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
            Vec3::new(0.1 * dt, 0.0, 0.0),
            normal_damping(&l, 1e-8),
            1.0,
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
        Vec3::new(0.1 * dt, 0.0, 0.0),
        normal_damping(&l, 1e-8),
        1.0,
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
        Vec3::zeros(),
        normal_damping(&law(), 1e-8),
        1.0,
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
    let s = Vec3::new(1e-8, -3e-9, 2e-9);
    let eta = normal_damping(&l, 1e-8);
    let fi = spring_dashpot_contact(&l, n, 2e-6, v, s, eta, 0.7, 1e-6, &mut hi);
    let fj = spring_dashpot_contact(&l, -n, 2e-6, -v, -s, eta, 0.7, 1e-6, &mut hj);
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
            let f = spring_dashpot_contact(&law(), n, ri + rj - sep.norm(), vrel, vrel * 1e-6, normal_damping(&law(), 5e-9), 1.0, 1e-6, &mut h);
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
