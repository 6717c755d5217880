//! Tests of [`super`].

use super::multigrid::{shared_depth, LevelShares, MIN_SHARED_CELLS};
use super::*;

/// Constant-coefficient Laplacian on an n³ box: Dirichlet on x−, Neumann elsewhere, or
/// fully periodic.
fn laplacian(dims: [usize; 3], h: f64, periodic: bool) -> Level {
    let k = [0, 1, 2].map(|a| {
        let mut d = dims;
        d[a] += 1;
        let mut v = vec![1.0 / (h * h); d.iter().product()];
        if !periodic {
            for kk in 0..d[2] {
                for j in 0..d[1] {
                    for i in 0..d[0] {
                        let idx = [i, j, kk];
                        if idx[a] == 0 || idx[a] == d[a] - 1 {
                            // x− Dirichlet (doubled), every other box face Neumann.
                            v[i + d[0] * (j + d[1] * kk)] = if a == 0 && idx[a] == 0 { 2.0 / (h * h) } else { 0.0 };
                        }
                    }
                }
            }
        }
        v
    });
    Level::new(dims, [periodic; 3], k)
}

#[test]
fn solves_to_tolerance_with_few_iterations_and_matches_the_operator() {
    for (dims, periodic) in [([32, 32, 32], false), ([16, 8, 32], true), ([24, 12, 10], false)] {
        let h = 1.0 / dims[0] as f64;
        let level = laplacian(dims, h, periodic);
        let n = level.len();
        let b: Vec<f64> = (0..n).map(|c| ((c * 7919) % 113) as f64 / 113.0 - 0.5).collect();
        let mut mg = Multigrid::new(level.clone(), periodic);
        let mut phi = vec![0.0; n];
        let report = mg.solve(&b, &mut phi, 1e-10, 100).unwrap();
        let mut r = vec![0.0; n];
        level.apply(&phi, &mut r);
        let mut rhs = b.clone();
        if periodic {
            let m = rhs.iter().sum::<f64>() / n as f64;
            rhs.iter_mut().for_each(|v| *v -= m);
        }
        let res = r.iter().zip(&rhs).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt()
            / rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
        println!(
            "{dims:?} periodic={periodic}: {} iterations, residual {res:.2e}, {} levels",
            report.iterations,
            mg.levels.len()
        );
        assert!(res < 1e-9, "{res}");
        assert!(report.iterations < 40, "{}", report.iterations);
    }
}

#[test]
fn a_reused_hierarchy_gives_the_bits_of_a_new_one() {
    // Coefficients that change from solve to solve (as the void fraction does), in a
    // singular and a non-singular problem: update_coefficients and the reused buffers
    // must give what a hierarchy built afresh for each solve gives, bit for bit.
    for (dims, periodic) in [([16, 8, 12], true), ([12, 12, 10], false)] {
        let base = laplacian(dims, 0.1, periodic);
        let n = base.len();
        // Each axis scaled by its own factor per solve (a periodic axis's last face repeats
        // its first, so a factor per face would make A unsymmetric).
        let scaled = |s: usize| {
            let k = [0, 1, 2].map(|a| {
                let factor = 1.0 + 0.3 * (((a * 7 + s * 5) % 11) as f64 / 11.0);
                base.k[a].iter().map(|v| v * factor).collect::<Vec<f64>>()
            });
            Level::new(dims, [periodic; 3], k)
        };
        let mut reused = Multigrid::new(Level::zeros(dims, [periodic; 3]), periodic);
        let (mut phi_new, mut phi_reused) = (vec![0.0; n], vec![0.0; n]);
        for s in 0..3 {
            let level = scaled(s);
            let b: Vec<f64> = (0..n).map(|c| ((c * 7919 + s) % 113) as f64 / 113.0 - 0.5).collect();
            let fresh = Multigrid::new(level.clone(), periodic).solve(&b, &mut phi_new, 1e-10, 100);
            reused.update_coefficients(|k| {
                for a in 0..3 {
                    k[a].copy_from_slice(&level.k[a]);
                }
            });
            let again = reused.solve(&b, &mut phi_reused, 1e-10, 100);
            assert_eq!(fresh.unwrap().iterations, again.unwrap().iterations);
            assert!(phi_new.iter().zip(&phi_reused).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }
}

#[test]
fn cholesky_agrees_with_multigrid() {
    for (dims, periodic) in [([12, 10, 8], false), ([8, 8, 6], true), ([2, 6, 4], true)] {
        let level = laplacian(dims, 0.1, periodic);
        let n = level.len();
        let b: Vec<f64> = (0..n).map(|c| ((c * 31) % 17) as f64 - 8.0).collect();
        let mut x_mg = vec![0.0; n];
        Multigrid::new(level.clone(), periodic)
            .solve(&b, &mut x_mg, 1e-12, 200)
            .unwrap();
        let chol = CholeskySolver::new(&level).unwrap();
        let mut x_ch = vec![0.0; n];
        let report = chol.solve(&level, periodic, &b, &mut x_ch).unwrap();
        assert!(report.relative_residual < 1e-10, "{}", report.relative_residual);
        let diff = x_mg.iter().zip(&x_ch).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let scale = x_ch.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(diff < 1e-9 * scale, "{diff} vs {scale}");
    }
}

/// Cells cut off from every neighbour (inside a wall) keep φ = 0 and do not disturb the
/// rest, singular or not; both solvers agree.
#[test]
fn uncoupled_cells_are_left_out() {
    for periodic in [false, true] {
        let dims = [8, 8, 8];
        let mut level = laplacian(dims, 0.1, periodic);
        // Decouple the block i, j, k < 3 (every face touching it).
        for a in 0..3 {
            let mut d = dims;
            d[a] += 1;
            for kk in 0..d[2] {
                for j in 0..d[1] {
                    for i in 0..d[0] {
                        let idx = [i, j, kk];
                        // (On a periodic axis the last face repeats the first.)
                        let touches = (0..3).all(|b| {
                            if b == a {
                                idx[b] <= 3 || (periodic && idx[b] == dims[b])
                            } else {
                                idx[b] < 3
                            }
                        });
                        if touches {
                            level.k[a][i + d[0] * (j + d[1] * kk)] = 0.0;
                        }
                    }
                }
            }
        }
        let level = Level::new(level.dims, level.periodic, level.k);
        let n = level.len();
        let blocked = |c: usize| c % 8 < 3 && (c / 8) % 8 < 3 && c / 64 < 3;
        assert_eq!((0..n).filter(|&c| level.diag_eff[c] == 0.0).count(), 27);
        let b: Vec<f64> = (0..n)
            .map(|c| if blocked(c) { 5.0 } else { ((c * 31) % 17) as f64 - 8.0 })
            .collect();
        let mut x_mg = vec![1.0; n];
        Multigrid::new(level.clone(), periodic)
            .solve(&b, &mut x_mg, 1e-11, 200)
            .unwrap();
        let mut x_ch = vec![0.0; n];
        CholeskySolver::new(&level)
            .unwrap()
            .solve(&level, periodic, &b, &mut x_ch)
            .unwrap();
        assert!((0..n).filter(|&c| blocked(c)).all(|c| x_mg[c] == 0.0 && x_ch[c] == 0.0));
        let diff = x_mg.iter().zip(&x_ch).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let scale = x_ch.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(diff < 1e-8 * scale, "periodic {periodic}: {diff} vs {scale}");
    }
}

#[test]
fn non_convergence_is_an_error_with_the_residual() {
    let level = laplacian([16, 16, 16], 1.0 / 16.0, false);
    let b = vec![1.0; level.len()];
    let mut mg = Multigrid::new(level, false);
    let mut phi = vec![0.0; b.len()];
    let e = mg.solve(&b, &mut phi, 1e-14, 1).unwrap_err().to_string();
    assert!(e.contains("pressure solve") && e.contains("after 1 iterations"), "{e}");
}

/// The solve with its levels' planes shared over 2, 3 and 4 ranks (threads standing for
/// processes; the fine level alone, and as many levels as can be shared) gives the
/// one-process φ bit for bit in the same iterations: Dirichlet and
/// singular periodic problems, an odd periodic axis (damped Jacobi, no colouring), a grid the
/// hierarchy cannot coarsen along z (odd planes), one of more ranks than plane pairs, and one
/// with cells cut off (inside a wall); every rank receives the same φ.
#[test]
fn the_solve_over_ranks_is_the_one_process_solve_bit_for_bit() {
    use crate::parallel::{GasRanks, LocalRanks};
    let cases: [([usize; 3], [bool; 3], bool); 7] = [
        ([12, 10, 16], [false; 3], false),
        ([8, 8, 12], [true; 3], true),
        ([6, 5, 8], [false, true, true], false),
        ([10, 8, 7], [false; 3], false),
        ([8, 8, 4], [false; 3], false),
        ([8, 8, 8], [false; 3], false),
        ([24, 24, 40], [false; 3], false),
    ];
    let mut shared_levels = Vec::new();
    for (case, (dims, periodic, singular)) in cases.into_iter().enumerate() {
        let base = laplacian(dims, 0.1, periodic == [true; 3]);
        // Coefficients varying face by face along every axis but the periodic ones (whose last
        // face repeats the first), cells cut off in the last case.
        let k = [0, 1, 2].map(|a| {
            (base.k[a].iter().enumerate())
                .map(|(f, v)| {
                    let vary = if periodic[a] {
                        1.0
                    } else {
                        1.0 + ((f * 13) % 7) as f64 / 7.0
                    };
                    let boxed = if periodic == [true; 3] || !periodic[a] {
                        *v
                    } else {
                        100.0
                    };
                    boxed * vary * if case == 5 && f % 64 < 9 { 0.0 } else { 1.0 }
                })
                .collect::<Vec<f64>>()
        });
        let level = Level::new(dims, periodic, k);
        let n = level.len();
        let cut_off = (0..n).filter(|&c| level.diag_eff[c] == 0.0).count();
        assert_eq!(cut_off > 0, case == 5, "case {case}: {cut_off} cells cut off");
        let b: Vec<f64> = (0..n).map(|c| ((c * 7919) % 113) as f64 / 113.0 - 0.5).collect();
        let warm: Vec<f64> = (0..n).map(|c| ((c * 31) % 17) as f64 * 1e-3).collect();
        let mut one = warm.clone();
        let report = Multigrid::new(level.clone(), singular)
            .solve(&b, &mut one, 1e-10, 200)
            .unwrap();
        // The default shares the coarse levels of none of these small grids; with no floor
        // every level the plane alignment allows is shared.
        for (size, min_shared_cells) in [2, 3, 4].into_iter().flat_map(|r| [(r, MIN_SHARED_CELLS), (r, 0)]) {
            let runs = LocalRanks::run(size, |comm| {
                let ranks = GasRanks::new(comm);
                let mut phi = warm.clone();
                let mut mg = Multigrid::new(level.clone(), singular);
                mg.min_shared_cells = min_shared_cells;
                let shared = LevelShares::new(&ranks, &mg).shared_levels();
                let r = mg.solve_over(&b, &mut phi, 1e-10, 200, &ranks).unwrap();
                (phi, r.iterations, r.relative_residual, shared)
            });
            shared_levels.push(((case, size, min_shared_cells), runs[0].3));
            for (rank, (phi, iterations, residual, _)) in runs.iter().enumerate() {
                assert_eq!(*iterations, report.iterations, "case {case}, {size} ranks, rank {rank}");
                assert_eq!(residual.to_bits(), report.relative_residual.to_bits());
                assert!(
                    phi.iter().zip(&one).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "case {case} {dims:?}, {size} ranks, rank {rank}: φ differs"
                );
            }
        }
    }
    // Which levels were shared: the fine one always; the second of the 24 × 24 × 40 grid
    // (2,880 cells) on 2 ranks by default, not on 3 or 4 (under 1,024 a rank); with no floor,
    // every level the plane alignment and the balance allow (the 24 × 24 × 40 grid's third
    // level would need its 40 fine planes in multiples of 8, 24 and 16 on 2 ranks).
    let shared = |key| shared_levels.iter().find(|(k, _)| *k == key).map(|(_, s)| *s);
    assert_eq!(shared((6, 2, MIN_SHARED_CELLS)), Some(2));
    assert_eq!(shared((6, 3, MIN_SHARED_CELLS)), Some(1));
    assert_eq!(shared((0, 2, MIN_SHARED_CELLS)), Some(1));
    assert_eq!(shared((0, 2, 0)), Some(2));
    assert_eq!(shared((6, 2, 0)), Some(2));
    assert!(shared_levels.iter().all(|(_, s)| *s >= 1), "{shared_levels:?}");
}

/// The levels of the paper case's grid (80 × 40 × 82 cells: 262,400, 32,800, 8,200, 2,050 and
/// 1,025 cells, z halved once) shared by planes over R ranks, as docs/parallel.md §4 gives
/// them: all but the coarsest on 2, the second and third too up to 8 and 16, the fine level
/// alone from 21 ranks on (41 second-level planes); the fine ranges always in pairs.
#[test]
fn the_paper_grid_shares_its_levels_down_to_a_thousand_cells_a_rank() {
    let mg = Multigrid::new(laplacian([80, 40, 82], 5e-4, false), false);
    let dims: Vec<[usize; 3]> = mg.levels.iter().map(|l| l.dims).collect();
    assert_eq!(
        dims,
        [[80, 40, 82], [40, 20, 41], [20, 10, 41], [10, 5, 41], [5, 5, 41]]
    );
    let depth = |size| shared_depth(&dims, &mg.halved, size, MIN_SHARED_CELLS);
    for (size, shared) in [(2, 4), (4, 3), (8, 3), (16, 2), (20, 2), (21, 1), (41, 1), (64, 1)] {
        assert_eq!(depth(size), (shared, 2), "{size} ranks");
    }
    let cells: Vec<usize> = dims.iter().map(|d| d.iter().product()).collect();
    let whole = |size| cells[depth(size).0..].iter().sum::<usize>() as f64 / cells.iter().sum::<usize>() as f64;
    assert!((whole(2) - 0.0033).abs() < 1e-4 && (whole(8) - 0.0100).abs() < 1e-4);
    assert!((whole(16) - 0.0368).abs() < 1e-4 && (whole(64) - 0.1438).abs() < 1e-4);
}
