//! D2–D7 of docs/verification.md: bounce sequence, rest overlap, slide to roll, incline, oblique
//! impact, energy and momentum conservation.

mod common;
use common::*;
use demcfd_core::{PairLaw, Simulation, TimeStep};

const G: f64 = 9.81;

fn seed_dt(fraction: f64) -> TimeStep {
    TimeStep::FractionOfContactTime(fraction)
}

/// D2: apex heights of a particle dropped from h0 = 20 mm are e^{2n} h0.
#[test]
fn d2_bounce_sequence() {
    let h0 = 0.020;
    // Apex n compounds 2n restitution errors: at Δt = t_c/50 (2.1e-4 each, D1) the third apex
    // is 0.14 % low, so the sequence runs at t_c/100 (5e-5 each, 0.03 % at the third).
    let cfg = config(
        material(0.9, 0.3),
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0, 0.0, -G],
        seed_dt(0.01),
    );
    let mut sim = Simulation::new(&input(&[[0.0, 0.0, R + h0]], &[[0.0; 3]]), cfg).unwrap();
    let mut apexes = Vec::new();
    let mut prev_v = 0.0f64;
    while apexes.len() < 3 {
        sim.step_n(1).unwrap();
        let (x, v, _) = state(&sim, 0);
        if prev_v > 0.0 && v[2] <= 0.0 {
            // Ballistic apex: height + v²/(2g) (energy of the free flight).
            apexes.push(x[2] - R + v[2] * v[2] / (2.0 * G));
        }
        prev_v = v[2];
        assert!(sim.time() < 1.0);
    }
    let expected = [16.20e-3, 13.12e-3, 10.63e-3];
    for (n, (a, e)) in apexes.iter().zip(expected).enumerate() {
        let exact = 0.81f64.powi(n as i32 + 1) * h0;
        println!("apex {}: {:.4} mm (e^2n h0 = {:.4} mm)", n + 1, a * 1e3, exact * 1e3);
        // 2n restitution errors of 5e-5 plus gravity during the contacts (g/(ω v) ~ 3e-4):
        // 1e-3 holds it.
        assert!((a / exact - 1.0).abs() < 1e-3, "apex {n}: {a} vs {exact}");
        assert!((a - e).abs() < 0.01e-3);
    }
}

/// D3: rest overlap m g/k on a plane; a stack of two: m g/k between them, 2 m g/k at the wall.
#[test]
fn d3_rest_overlap_single_and_stack() {
    let m = seed_mass();
    let k = 50.0;
    let cfg = config(
        material(0.9, 0.3),
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0, 0.0, -G],
        seed_dt(0.05),
    );
    let mut sim = Simulation::new(&input(&[[0.0, 0.0, R]], &[[0.0; 3]]), cfg).unwrap();
    sim.step_n((0.012 / sim.time_step()) as u64).unwrap();
    let overlap = R - state(&sim, 0).0[2];
    println!("single: overlap {overlap:.6e} m, m g / k = {:.6e} m", m * G / k);
    assert!((overlap / (m * G / k) - 1.0).abs() < 1e-6);

    let cfg = config(
        material(0.9, 0.3),
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0, 0.0, -G],
        seed_dt(0.05),
    );
    let mut sim = Simulation::new(&input(&[[0.0, 0.0, R], [0.0, 0.0, 3.0 * R]], &[[0.0; 3]; 2]), cfg).unwrap();
    sim.step_n((0.04 / sim.time_step()) as u64).unwrap();
    let (z0, z1) = (state(&sim, 0).0[2], state(&sim, 1).0[2]);
    let (wall, pair) = (R - z0, 2.0 * R - (z1 - z0));
    println!(
        "stack: wall {wall:.6e} (2 m g/k = {:.6e}), pair {pair:.6e} (m g/k = {:.6e})",
        2.0 * m * G / k,
        m * G / k
    );
    assert!((wall / (2.0 * m * G / k) - 1.0).abs() < 1e-6);
    assert!((pair / (m * G / k) - 1.0).abs() < 1e-6);
}

/// D4: launched at v0 = 0.5 m/s without spin, a sphere slides with v = v0 − μ g t until
/// t* = 2 v0/(7 μ g), then rolls at v* = 5/7 v0.
#[test]
fn d4_slide_to_roll() {
    let (v0, mu) = (0.5, 0.3);
    let m = seed_mass();
    let rest = R - m * G / 50.0;
    let cfg = config(
        material(0.9, mu),
        vec![plane([0.0; 3], [0.0, 0.0, 1.0])],
        [0.0, 0.0, -G],
        seed_dt(0.05),
    );
    let mut sim = Simulation::new(&input(&[[0.0, 0.0, rest]], &[[v0, 0.0, 0.0]]), cfg).unwrap();
    let dt = sim.time_step();
    let mut t_star = None;
    let mut prev_slip = v0;
    while sim.time() < 0.08 {
        sim.step_n(1).unwrap();
        let (_, v, w) = state(&sim, 0);
        let slip = v[0] - R * w[1];
        if t_star.is_none() && slip <= 0.0 {
            t_star = Some(sim.time() - dt * slip / (slip - prev_slip));
        }
        prev_slip = slip;
    }
    let v_star = state(&sim, 0).1[0];
    let (t_exact, v_exact) = (2.0 * v0 / (7.0 * mu * G), 5.0 / 7.0 * v0);
    let t_star = t_star.expect("rolling reached");
    println!("t* = {t_star:.5} s (exact {t_exact:.5}), v* = {v_star:.5} m/s (exact {v_exact:.5})");
    assert!((t_star / t_exact - 1.0).abs() < 0.02);
    assert!((v_star / v_exact - 1.0).abs() < 0.01);
}

/// Acceleration along an incline of angle `theta` \[deg\] (a plane with tilted normal).
fn incline_acceleration(theta_deg: f64) -> f64 {
    let th = theta_deg.to_radians();
    let normal = [-th.sin(), 0.0, th.cos()];
    let down_slope = [th.cos(), 0.0, th.sin()]; // unit vector down the slope... sign fixed below
    let m = seed_mass();
    let rest = R - m * G * th.cos() / 50.0;
    let start = [normal[0] * rest, 0.0, normal[2] * rest];
    let cfg = config(
        material(0.9, 0.3),
        vec![plane([0.0; 3], normal)],
        [0.0, 0.0, -G],
        seed_dt(0.05),
    );
    let mut sim = Simulation::new(&input(&[start], &[[0.0; 3]]), cfg).unwrap();
    let along = |s: &Simulation| {
        let v = state(s, 0).1;
        -(v[0] * down_slope[0] + v[2] * down_slope[2])
    };
    sim.step_n((0.005 / sim.time_step()) as u64).unwrap();
    let (t1, v1) = (sim.time(), along(&sim));
    sim.step_n((0.025 / sim.time_step()) as u64).unwrap();
    let (t2, v2) = (sim.time(), along(&sim));
    (v2 - v1) / (t2 - t1)
}

/// D5: rolling without slip below θ_c = 46.4° (a = 5/7 g sin θ), sliding above
/// (a = g (sin θ − μ cos θ)).
#[test]
fn d5_incline_roll_and_slide() {
    let a30 = incline_acceleration(30.0);
    let a60 = incline_acceleration(60.0);
    let (e30, e60) = (5.0 / 7.0 * G * 0.5, G * (60f64.to_radians().sin() - 0.3 * 0.5));
    println!("30°: a = {a30:.4} (exact {e30:.4}); 60°: a = {a60:.4} (exact {e60:.4})");
    assert!((e30 - 3.504).abs() < 1e-3 && (e60 - 7.024).abs() < 1e-3);
    assert!((a30 / e30 - 1.0).abs() < 0.01);
    assert!((a60 / e60 - 1.0).abs() < 0.01);
}

/// D6: oblique impact in gross sliding (tan θ > 3.5 μ (1 + e)): v_t' = v_t − μ (1+e) v_n and
/// ω' r = 5/2 μ (1+e) v_n, whatever the tangential stiffness.
#[test]
fn d6_oblique_impact_gross_sliding() {
    for kt_ratio in [1.0, 2.0 / 7.0] {
        for theta_deg in [70.0f64, 80.0] {
            let (mu, e, speed) = (0.3, 0.9, 1.0);
            let th = theta_deg.to_radians();
            let (vn, vt) = (speed * th.cos(), speed * th.sin());
            let mut mat = material(e, mu);
            mat.contact.tangential_stiffness_ratio = kt_ratio;
            let cfg = config(mat, vec![plane([0.0; 3], [0.0, 0.0, 1.0])], [0.0; 3], seed_dt(0.02));
            let mut sim = Simulation::new(&input(&[[0.0, 0.0, R + 1e-6]], &[[vt, 0.0, -vn]]), cfg).unwrap();
            while state(&sim, 0).1[2] < 0.0 || state(&sim, 0).0[2] < R {
                sim.step_n(1).unwrap();
            }
            let (_, v, w) = state(&sim, 0);
            let vt_exact = vt - mu * (1.0 + e) * vn;
            let wr_exact = 2.5 * mu * (1.0 + e) * vn;
            println!(
                "kt/k={kt_ratio:.3} θ={theta_deg}: v_t' {:.5} (exact {vt_exact:.5}), ω'r {:.5} (exact {wr_exact:.5}), v_n' {:.5}",
                v[0],
                w[1] * R,
                v[2]
            );
            assert!((v[0] / vt_exact - 1.0).abs() < 5e-3);
            assert!((w[1] * R / wr_exact - 1.0).abs() < 5e-3);
        }
    }
}

/// D7: e = 1, μ = 0 particles in a closed box keep their total energy; an isolated cloud keeps
/// its momentum to round-off.
#[test]
fn d7_energy_in_closed_box_and_momentum_of_cloud() {
    let side = 40.0 * R;
    let walls = vec![
        plane([0.0; 3], [0.0, 0.0, 1.0]),
        plane([0.0, 0.0, side], [0.0, 0.0, -1.0]),
        plane([0.0; 3], [1.0, 0.0, 0.0]),
        plane([side, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        plane([0.0; 3], [0.0, 1.0, 0.0]),
        plane([0.0, side, 0.0], [0.0, -1.0, 0.0]),
    ];
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    let mut s = 12345u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..6 {
        for j in 0..6 {
            for k in 0..6 {
                let c = |n: usize| (n as f64 + 0.5) * side / 6.0;
                pos.push([c(i), c(j), c(k)]);
                vel.push([rnd() * 0.4, rnd() * 0.4, rnd() * 0.4]);
            }
        }
    }
    let law = PairLaw::new(&material(1.0, 0.0).contact);
    let cfg = config(material(1.0, 0.0), walls, [0.0, 0.0, -G], seed_dt(0.05));
    let mut sim = Simulation::new(&input(&pos, &vel), cfg).unwrap();
    let e0 = sim.diagnostics().total_energy();
    let steps = 100_000u64;
    let mut max_dev = 0.0f64;
    for _ in 0..100 {
        sim.step_n(steps / 100).unwrap();
        max_dev = max_dev.max((sim.diagnostics().total_energy() / e0 - 1.0).abs());
    }
    let collision_times = sim.time() / law.contact_time(seed_mass() / 2.0);
    let drift = (sim.diagnostics().total_energy() / e0 - 1.0).abs();
    println!(
        "energy: drift {drift:.3e} over {collision_times:.0} collision times ({:.3e} per t_c), max deviation {max_dev:.3e}, {} rebuilds",
        drift / collision_times,
        sim.neighbors().builds
    );
    assert!(drift / collision_times < 1e-4);
    assert!(max_dev < 1e-3);

    // Momentum: the same cloud, no walls and no gravity.
    let cfg = config(material(0.5, 0.3), vec![], [0.0; 3], seed_dt(0.05));
    let mut sim = Simulation::new(&input(&pos, &vel), cfg).unwrap();
    let p0 = sim.diagnostics().momentum;
    let scale: f64 = vel
        .iter()
        .map(|v| seed_mass() * (v[0].abs() + v[1].abs() + v[2].abs()))
        .sum();
    let mut contacts_seen = 0;
    for _ in 0..200 {
        sim.step_n(100).unwrap();
        contacts_seen += sim.diagnostics().pair_contacts;
    }
    assert!(contacts_seen > 10, "the cloud must collide");
    let d = sim.diagnostics();
    println!(
        "momentum change {:.3e} of scale {scale:.3e}; {} contacts at end",
        (d.momentum - p0).norm(),
        d.pair_contacts
    );
    assert!((d.momentum - p0).norm() < 1e-13 * scale);
}
