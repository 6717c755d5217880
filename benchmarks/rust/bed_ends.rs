//! The table of benchmarks/RESULTS.md, "Bed ends": a packed plug (the random packing of
//! tests/data, ε ≈ 0.40, stacked beyond its 20 d slab) with air drawn through it at 0.083 m/s,
//! its pressure drop against Ergun × depth at the core's ε, for depths of 10–80 d on cells of
//! 1, 2 and 4 d, each the mean (and the spread) over four offsets of the plug against the grid,
//! with and without the packed-surface drag (docs/coupling.md); and the gas step's wall time.
//!
//!     cargo run --release --example bed_ends

#[path = "../../rust/core/tests/common/plug.rs"]
mod plug;

use plug::{plug_drop, D};

fn main() {
    println!("| depth | cells | Δp/(Ergun × depth) − 1, packed surfaces | smooth ε alone | core −∇p/Ergun − 1, with / without | gas step with / without |");
    println!("|---|---|---|---|---|---|");
    for depth in [10.0, 20.0, 40.0, 80.0] {
        for cells in [1.0, 2.0, 4.0] {
            if depth / cells < 5.0 {
                continue;
            }
            let (mut on, mut off, mut core, mut core_off) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let (mut t_on, mut t_off) = (0.0, 0.0);
            for offset in [0.0, 0.25, 0.5, 0.75] {
                // Alternate the two, so that the machine's load falls on both alike.
                let a = plug_drop(depth, cells * D, offset, true);
                let b = plug_drop(depth, cells * D, offset, false);
                on.push(a.error);
                off.push(b.error);
                core.push(a.core_error);
                core_off.push(b.core_error);
                t_on += a.step_time.as_secs_f64() / 4.0;
                t_off += b.step_time.as_secs_f64() / 4.0;
            }
            let stat = |v: &[f64]| {
                if v.iter().any(|x| x.is_nan()) {
                    return "– (core under two cells)".to_string();
                }
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let spread = v.iter().fold(0.0f64, |m, x| m.max((x - mean).abs()));
                format!("{:+.2} % ± {:.2}", mean * 100.0, spread * 100.0)
            };
            println!(
                "| {depth} d | {cells} d | {} | {} | {} / {} | {:.2} / {:.2} ms |",
                stat(&on),
                stat(&off),
                stat(&core),
                stat(&core_off),
                t_on * 1e3,
                t_off * 1e3
            );
        }
    }
}
