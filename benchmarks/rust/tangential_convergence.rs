//! The convergence table of the tangential spring (benchmarks/RESULTS.md, "Tangential
//! spring"): oblique impacts of a seed sphere on a plane at 0.2 m/s in stick (μ = 10⁶) and
//! micro-slip (μ = 0.3, 10–30° from the normal), k_t = k and 2/7 k, no tangential dashpot,
//! against the independent reference integration of the tests; the worst error over four
//! contact phases at each Δt, the engine at t_c/10⁴ beside it, and the fitted order.
//!
//!     cargo run --release --example tangential_convergence

#[path = "../../rust/core/tests/common/oblique.rs"]
mod oblique;

use demcfd_core::{ContactParameters, Material, PairLaw, ParticleInput, Simulation, SimulationConfig, TimeStep, Wall};
use oblique::ObliqueImpact;

const R: f64 = 125e-6;
const PHASES: [f64; 4] = [0.1, 0.37, 0.63, 0.9];
const RESOLUTIONS: [f64; 7] = [10.0, 20.0, 40.0, 80.0, 160.0, 400.0, 10_000.0];

fn rebound(case: &ObliqueImpact, material: Material, n: f64, phase: f64) -> (f64, f64) {
    let dt = PairLaw::new(&material.contact).contact_time(case.mass) / n;
    let gap = (2.0 + phase) * case.normal_speed * dt;
    let config = SimulationConfig {
        materials: vec![material],
        walls: vec![Wall::plane([0.0; 3], [0.0, 0.0, 1.0], 0).unwrap()],
        gravity: [0.0; 3],
        time_step: TimeStep::Fixed(dt),
        threads: Some(1),
        ..Default::default()
    };
    let input = ParticleInput {
        positions: vec![[0.0, 0.0, R + gap]],
        velocities: vec![[case.tangential_speed, 0.0, -case.normal_speed]],
        radii: vec![R],
        ..Default::default()
    };
    let mut sim = Simulation::new(&input, config).unwrap();
    sim.step_n((1.5 * n) as u64 + 4).unwrap();
    let p = sim.particles();
    (p.velocity[0].x, p.angular_velocity[0].y * R)
}

fn order(errors: &[f64]) -> f64 {
    oblique::fitted_order(&RESOLUTIONS[1..6], &errors[1..6])
}

fn main() {
    let header: Vec<String> = RESOLUTIONS.iter().map(|n| format!("t_c/{n}")).collect();
    println!(
        "| k_t/k | μ | θ | quantity | {} | order (t_c/20…400) |",
        header.join(" | ")
    );
    println!("|---|---|---|---|{}---|", "---|".repeat(RESOLUTIONS.len()));
    for kt in [1.0, 2.0 / 7.0] {
        for (mu, theta) in [(1e6, 20.0), (0.3, 10.0), (0.3, 20.0), (0.3, 30.0)] {
            let mut material = Material {
                density: 1500.0,
                contact: ContactParameters {
                    friction: mu,
                    tangential_stiffness_ratio: kt,
                    tangential_damping_ratio: 0.0,
                    ..ContactParameters::seed()
                },
                coarse_grain: 1.0,
            };
            material.contact.restitution = 0.9;
            let law = PairLaw::new(&material.contact);
            let m = 1500.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
            let th = f64::to_radians(theta);
            let case = ObliqueImpact {
                mass: m,
                radius: R,
                stiffness: law.stiffness,
                tangential_stiffness: law.tangential_stiffness,
                damping: law.damping_per_sqrt_mass * m.sqrt(),
                friction: mu,
                normal_speed: 0.2 * th.cos(),
                tangential_speed: 0.2 * th.sin(),
            };
            let exact = case.rebound(200_000);
            let mut ev = Vec::new();
            let mut ew = Vec::new();
            for &n in &RESOLUTIONS {
                let phases: &[f64] = if n > 1000.0 { &PHASES[1..2] } else { &PHASES };
                let (mut a, mut b) = (0.0f64, 0.0f64);
                for &ph in phases {
                    let (v, w) = rebound(&case, material, n, ph);
                    a = a.max((v / exact.tangential_velocity - 1.0).abs());
                    b = b.max((w / exact.surface_spin - 1.0).abs());
                }
                ev.push(a);
                ew.push(b);
            }
            for (name, e) in [("v_t′", &ev), ("ω′r", &ew)] {
                let cells: Vec<String> = e.iter().map(|x| format!("{x:.1e}")).collect();
                println!(
                    "| {kt:.3} | {} | {theta}° | {name} | {} | {:.2} |",
                    if mu > 1e3 { "10⁶".to_string() } else { format!("{mu}") },
                    cells.join(" | "),
                    order(e)
                );
            }
        }
    }
}
