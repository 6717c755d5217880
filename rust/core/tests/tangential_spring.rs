//! The tangential spring in stick and micro-slip: oblique impacts of a sphere on a plane wall
//! converge at second order in Δt to an independent reference integration
//! (`common::oblique`), for k_t = k and k_t = 2/7 k, with no tangential dashpot (seed k, e);
//! a pair's oblique impact converges at second order against the engine at t_c/10⁴.
//!
//! The figures (and `cargo run --release --example tangential_convergence`, which prints the
//! whole table) are in benchmarks/RESULTS.md, "Tangential spring".

mod common;
use common::oblique::{fitted_order, ObliqueImpact, Rebound};
use common::*;
use demcfd_core::{PairLaw, Simulation, TimeStep};

/// The impact at speed 0.2 m/s, θ from the normal, friction μ, k_t/k.
pub fn impact(kt_ratio: f64, friction: f64, theta_deg: f64) -> (ObliqueImpact, demcfd_core::Material) {
    let mut mat = material(0.9, friction);
    mat.contact.tangential_stiffness_ratio = kt_ratio;
    mat.contact.tangential_damping_ratio = 0.0;
    let law = PairLaw::new(&mat.contact);
    let m = seed_mass();
    let th = theta_deg.to_radians();
    let speed = 0.2;
    let reference = ObliqueImpact {
        mass: m,
        radius: R,
        stiffness: law.stiffness,
        tangential_stiffness: law.tangential_stiffness,
        damping: law.damping_per_sqrt_mass * m.sqrt(),
        friction,
        normal_speed: speed * th.cos(),
        tangential_speed: speed * th.sin(),
    };
    (reference, mat)
}

/// The engine's rebound at Δt = t_c/`steps_per_contact`, the contact starting `phase` of a
/// step after a whole step.
fn engine_rebound(case: &ObliqueImpact, mat: demcfd_core::Material, steps_per_contact: f64, phase: f64) -> Rebound {
    let tc = PairLaw::new(&mat.contact).contact_time(case.mass);
    let dt = tc / steps_per_contact;
    let gap = (2.0 + phase) * case.normal_speed * dt;
    let cfg = config(
        mat,
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0; 3],
        TimeStep::Fixed(dt),
    );
    let v0 = [case.tangential_speed, 0.0, -case.normal_speed];
    let mut sim = Simulation::new(&input(&[[0.0, 0.0, R + gap]], &[v0]), cfg).unwrap();
    while state(&sim, 0).1[2] < 0.0 || state(&sim, 0).0[2] < R + case.normal_speed * dt {
        sim.step_n(1).unwrap();
        assert!(sim.time() < 10.0 * tc);
    }
    let (_, v, w) = state(&sim, 0);
    Rebound {
        tangential_velocity: v[0],
        surface_spin: w[1] * R,
        normal_velocity: v[2],
        contact_time: f64::NAN,
    }
}

/// Contact phases (the fraction of a step at which the contact begins) over which the error
/// is taken: its largest value over them, so that an error that changes sign with the phase
/// does not fake a high order.
const PHASES: [f64; 4] = [0.1, 0.37, 0.63, 0.9];

/// Largest relative errors (v_t′, ω′r) over [`PHASES`] against the reference, per resolution.
fn errors(kt_ratio: f64, friction: f64, theta_deg: f64, resolutions: &[f64]) -> Vec<(f64, f64)> {
    let (case, mat) = impact(kt_ratio, friction, theta_deg);
    let exact = case.rebound(200_000);
    resolutions
        .iter()
        .map(|&n| {
            PHASES.iter().fold((0.0f64, 0.0f64), |(a, b), &phase| {
                let got = engine_rebound(&case, mat, n, phase);
                let ev = (got.tangential_velocity - exact.tangential_velocity).abs() / exact.tangential_velocity.abs();
                let ew = (got.surface_spin - exact.surface_spin).abs() / exact.surface_spin.abs();
                (a.max(ev), b.max(ew))
            })
        })
        .collect()
}

/// The resolutions Δt = t_c/n of the convergence study.
const RESOLUTIONS: [f64; 6] = [10.0, 20.0, 40.0, 80.0, 160.0, 400.0];

/// Checks one regime: the fitted order over t_c/20 … t_c/400 of both rebound quantities, and
/// their errors at the default t_c/20.
fn check(kt_ratio: f64, friction: f64, theta_deg: f64, at_default: (f64, f64)) {
    let e = errors(kt_ratio, friction, theta_deg, &RESOLUTIONS);
    let (ev, ew): (Vec<f64>, Vec<f64>) = e.iter().cloned().unzip();
    let (ov, ow) = (
        fitted_order(&RESOLUTIONS[1..], &ev[1..]),
        fitted_order(&RESOLUTIONS[1..], &ew[1..]),
    );
    println!(
        "k_t/k {kt_ratio:.3}, μ {friction}, θ {theta_deg}°: order v_t' {ov:.2}, ω'r {ow:.2}; at t_c/20 {:.2e}, {:.2e}",
        ev[1], ew[1]
    );
    for (n, (a, b)) in RESOLUTIONS.iter().zip(&e) {
        println!("  t_c/{n}: v_t' {a:.3e}  ω'r {b:.3e}");
    }
    assert!(ov >= 1.9 && ow >= 1.9, "orders {ov:.2}, {ow:.2}");
    assert!(
        ev[1] <= at_default.0 && ew[1] <= at_default.1,
        "at t_c/20: {:.2e}, {:.2e}",
        ev[1],
        ew[1]
    );
}

/// With k_t = 2/7 k the tangential stick oscillation has the normal one's period; at t_c/20
/// both quantities are within 0.5 %.
#[test]
fn stick_and_micro_slip_with_kt_two_sevenths_of_k() {
    for (mu, theta) in [(1e6, 20.0), (1e6, 45.0), (0.3, 10.0), (0.3, 20.0), (0.3, 30.0)] {
        check(2.0 / 7.0, mu, theta, (5e-3, 5e-3));
    }
}

/// With k_t = k the stick oscillation is √3.5 = 1.87 times faster than the normal one, so at
/// t_c/20 it turns 0.29 rad a step and velocity Verlet's phase error, (ω_t Δt)²/24 a step,
/// is what is left: v_t′ within 1.5 %, and ω′r, here the small remainder of one and a half
/// tangential oscillations (a tenth of v_t), within 35 % in stick and 10 % in micro-slip;
/// both converge at second order (0.5 % needs t_c/80 in stick, see RESULTS.md).
#[test]
fn stick_and_micro_slip_with_kt_equal_to_k() {
    check(1.0, 1e6, 20.0, (1.5e-2, 0.35));
    check(1.0, 1e6, 45.0, (1.5e-2, 0.35));
    check(1.0, 0.3, 10.0, (1e-2, 0.1));
    check(1.0, 0.3, 20.0, (7e-3, 3e-2));
    check(1.0, 0.3, 30.0, (5e-3, 1e-2));
}

/// The reference itself: 20,000 and 200,000 RK4 steps agree to 1e-9 (its switches are
/// located by bisection, so its error is RK4's, far below the engine's at t_c/400).
#[test]
fn reference_is_converged() {
    for (kt, mu, th) in [(1.0, 1e6, 20.0), (1.0, 0.3, 30.0), (2.0 / 7.0, 0.3, 10.0)] {
        let (case, _) = impact(kt, mu, th);
        let (a, b) = (case.rebound(200_000), case.rebound(20_000));
        let dv = (a.tangential_velocity - b.tangential_velocity).abs() / a.tangential_velocity.abs();
        let dw = (a.surface_spin - b.surface_spin).abs() / a.surface_spin.abs();
        assert!(dv < 1e-9 && dw < 1e-9, "{dv:.2e} {dw:.2e}");
    }
}

/// A pair's oblique impact (two seed spheres, equal and opposite velocities, 20° from the line
/// of centres, μ = 0.3, k_t = k): the lane kernel, the half-step normal and the kick rows of
/// the pair stage converge at second order against the engine at t_c/10⁴; the planar
/// reference (the normal held fixed, m* = m/2) agrees within what the turn of the normal
/// during the contact (about 0.5°, so that the normal impulse, six times the tangential
/// rebound, tilts into the y direction) makes of it: 5 %.
#[test]
fn pair_oblique_impact_converges_at_second_order() {
    let mut mat = material(0.9, 0.3);
    mat.contact.tangential_damping_ratio = 0.0;
    let law = PairLaw::new(&mat.contact);
    let m = seed_mass();
    let tc = law.contact_time(m / 2.0);
    let (vn, vt) = (0.2 * 20f64.to_radians().cos(), 0.2 * 20f64.to_radians().sin());
    let run = |n: f64, phase: f64| {
        let dt = tc / n;
        // Free flight back from touching along the line of centres, so that the impact is the
        // same at every Δt (only its phase against the steps differs).
        let flight = (2.0 + phase) * dt;
        let cfg = config(mat, vec![], [0.0; 3], TimeStep::Fixed(dt));
        let pos = [[0.0, 0.0, 0.0], [2.0 * R + vn * flight, vt * flight, 0.0]];
        let vel = [[vn / 2.0, vt / 2.0, 0.0], [-vn / 2.0, -vt / 2.0, 0.0]];
        let mut sim = Simulation::new(&input(&pos, &vel), cfg).unwrap();
        sim.step_n((3.0 * n) as u64).unwrap();
        let (_, v0, w0) = state(&sim, 0);
        let (_, v1, _) = state(&sim, 1);
        (v0[1] - v1[1], w0[2].abs() * R)
    };
    let reference = run(10_000.0, 0.37);
    let planar = ObliqueImpact {
        mass: m / 2.0,
        radius: R,
        stiffness: law.stiffness,
        tangential_stiffness: law.tangential_stiffness,
        damping: law.damping_per_sqrt_mass * (m / 2.0).sqrt(),
        friction: 0.3,
        normal_speed: vn,
        tangential_speed: vt,
    }
    .rebound(200_000);
    let planar_spin = planar.surface_spin.abs() / 2.0;
    println!(
        "t_c/10⁴: v_t' {:.6} ω'r {:.6}; planar {:.6} {:.6}",
        reference.0, reference.1, planar.tangential_velocity, planar_spin
    );
    assert!((reference.0 / planar.tangential_velocity - 1.0).abs() < 5e-2);
    assert!((reference.1 / planar_spin - 1.0).abs() < 5e-2);
    let errs: Vec<(f64, f64)> = RESOLUTIONS
        .iter()
        .map(|&n| {
            PHASES.iter().fold((0.0f64, 0.0f64), |(a, b), &ph| {
                let (v, w) = run(n, ph);
                (
                    a.max((v / reference.0 - 1.0).abs()),
                    b.max((w / reference.1 - 1.0).abs()),
                )
            })
        })
        .collect();
    let (ev, ew): (Vec<f64>, Vec<f64>) = errs.iter().cloned().unzip();
    let (ov, ow) = (
        fitted_order(&RESOLUTIONS[1..], &ev[1..]),
        fitted_order(&RESOLUTIONS[1..], &ew[1..]),
    );
    println!("pair: orders {ov:.2} {ow:.2}; errors {ev:?} {ew:?}");
    assert!(ov >= 1.9 && ow >= 1.9, "orders {ov:.2}, {ow:.2}");
}
