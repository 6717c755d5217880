//! Benchmark of the pressure solvers on n³ boxes of 0.5 mm cells: the lower half a dense bed
//! (c = ε²/K, ε = 0.4, K = 3.9e4 kg m⁻³ s⁻¹, the seed's), the upper half free air
//! (c = Δt/ρ at Δt = 1e-4 s), an outlet (Dirichlet) on top, walls elsewhere. Times a cold solve
//! from zero and a warm-started one (right-hand side changed by 1 %) to relative residual
//! 1e-8 with the multigrid-preconditioned CG, and the faer sparse Cholesky (symbolic analysis
//! once, numeric factorisation + solve per call).
//!
//!     cargo run --release --example pressure_solvers -- 32 64 128   (cells per side; Cholesky
//!     is skipped above 2e6 unknowns unless --cholesky-all, and with --multigrid-only; the
//!     warm solve is timed as the median of --repeat R solves, default 5)

use demcfd_core::gas::poisson::{CholeskySolver, Level, Multigrid};
use std::time::Instant;

fn level(n: usize) -> Level {
    let h = 0.5e-3;
    let dims = [n, n, n];
    let (bed, free) = (0.4f64 * 0.4 / 3.9e4, 1e-4);
    let k = [0, 1, 2].map(|a| {
        let mut d = dims;
        d[a] += 1;
        let mut v = vec![0.0; d.iter().product()];
        for kk in 0..d[2] {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    let idx = [i, j, kk];
                    let z = if a == 2 { kk as f64 } else { kk as f64 + 0.5 };
                    let c = if z < n as f64 / 2.0 { bed } else { free };
                    let boundary = idx[a] == 0 || idx[a] == d[a] - 1;
                    v[i + d[0] * (j + d[1] * kk)] = if !boundary {
                        c / (h * h)
                    } else if a == 2 && idx[a] == d[a] - 1 {
                        2.0 * c / (h * h)
                    } else {
                        0.0
                    };
                }
            }
        }
        v
    });
    Level::new(dims, [false; 3], k)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let all = args.iter().any(|a| a == "--cholesky-all");
    let multigrid_only = args.iter().any(|a| a == "--multigrid-only");
    let repeat: usize = args
        .iter()
        .position(|a| a == "--repeat")
        .and_then(|k| args.get(k + 1))
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    let sizes: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(k, _)| *k == 0 || args[k - 1] != "--repeat")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    println!("threads: {}", rayon::current_num_threads());
    for n in sizes {
        let lv = level(n);
        let cells = lv.len();
        let b: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 1009) as f64 / 1009.0 - 0.5).collect();
        let t = Instant::now();
        let mut mg = Multigrid::new(lv.clone(), false);
        let setup = t.elapsed().as_secs_f64();
        let mut phi = vec![0.0; cells];
        let cold = mg.solve(&b, &mut phi, 1e-8, 500).unwrap();
        let b2: Vec<f64> = b
            .iter()
            .enumerate()
            .map(|(c, v)| v * (1.0 + 0.01 * ((c % 7) as f64 - 3.0) / 3.0))
            .collect();
        let start = phi.clone();
        let mut warms: Vec<_> = (0..repeat.max(1))
            .map(|_| {
                phi.copy_from_slice(&start);
                mg.solve(&b2, &mut phi, 1e-8, 500).unwrap()
            })
            .collect();
        warms.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
        let warm = warms[warms.len() / 2];
        println!(
            "{n}³ = {cells} cells, MG-PCG ({} levels): setup {:.1} ms, cold {:.1} ms ({} it), warm {:.1} ms ({} it)",
            mg.levels.len(),
            setup * 1e3,
            cold.seconds * 1e3,
            cold.iterations,
            warm.seconds * 1e3,
            warm.iterations
        );
        if !multigrid_only && (cells <= 2_000_000 || all) {
            let t = Instant::now();
            let chol = CholeskySolver::new(&lv).unwrap();
            let symbolic = t.elapsed().as_secs_f64();
            let mut x = vec![0.0; cells];
            let r = chol.solve(&lv, false, &b, &mut x).unwrap();
            println!(
                "{n}³ = {cells} cells, faer Cholesky: symbolic {:.1} ms (once), factorise + solve {:.1} ms, residual {:.1e}",
                symbolic * 1e3,
                r.seconds * 1e3,
                r.relative_residual
            );
        }
    }
}
