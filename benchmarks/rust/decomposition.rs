//! The decomposition of a bed over ranks (docs/parallel.md): for R ranks, the recursive
//! bisection's balance (largest rank over the mean), the ghosts each rank holds, the face
//! neighbours it talks to and the bytes a step's forward exchange sends (168 bytes a ghost:
//! position, half-step velocity and spin, and the contact rows of predicted velocity, r ω*
//! and the kick), from the particle positions of a settled bed (raw little-endian f64, x y z per
//! particle).
//!
//!     python -c "import h5py; h5py.File('out/die_filling_full/bed.h5')['positions'][()].tofile('/tmp/bed.f64')"
//!     cargo run --release --example decomposition -- /tmp/bed.f64 2.75e-4 5e-4 \
//!         -0.02 0 -0.022 0.02 0.02 0.02
//!     (positions, reach = 2 r_max + skin [m], grain = cut spacing [m], then the domain's box)

use demcfd_core::parallel::decomposition::RankParticles;
use demcfd_core::parallel::{Decomposition, Region, SingleProcess};
use std::time::Instant;

/// Bytes of one ghost's contact rows in the per-step exchange.
const ROW_BYTES: usize = 168;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bytes = std::fs::read(&args[0]).expect("the positions file");
    let numbers: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    let points: Vec<[f64; 3]> = numbers.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let value = |k: usize| args[k].parse::<f64>().expect("a number");
    let (reach, grain) = (value(1), value(2));
    let bounds = Region {
        lower: [value(3), value(4), value(5)],
        upper: [value(6), value(7), value(8)],
    };
    println!("{} particles, reach {reach} m, grain {grain} m", points.len());
    println!("| ranks | largest / mean owned | ghosts per rank (mean, largest) | ghosts / owned | neighbours (largest) | bytes per step per rank (largest) | bisection [s] |");
    println!("|---|---|---|---|---|---|---|");
    for ranks in [1, 2, 3, 4, 8, 16, 32, 64] {
        let started = Instant::now();
        let mut particles = RankParticles::new(&SingleProcess, &points);
        let Some(d) = Decomposition::bisect(bounds, [false; 3], ranks, grain, reach, &mut particles) else {
            println!("| {ranks} | no room for the cuts | | | | | |");
            continue;
        };
        let seconds = started.elapsed().as_secs_f64();
        let mut owned = vec![0usize; ranks];
        let mut ghosts = vec![0usize; ranks];
        let mut neighbours = vec![std::collections::BTreeSet::new(); ranks];
        let mut targets = Vec::new();
        for &x in &points {
            let o = d.owner(x);
            owned[o] += 1;
            targets.clear();
            d.ghost_targets(x, o, reach, &mut targets);
            for &(r, _) in &targets {
                ghosts[r] += 1;
                neighbours[o].insert(r);
            }
        }
        let mean = points.len() as f64 / ranks as f64;
        let most = *owned.iter().max().unwrap() as f64;
        let ghost_mean = ghosts.iter().sum::<usize>() as f64 / ranks as f64;
        let ghost_most = *ghosts.iter().max().unwrap();
        let talk = neighbours.iter().map(|n| n.len()).max().unwrap();
        // A rank sends each neighbour the rows of its particles ghosted there: as many rows
        // as ghosts it makes; the largest sender bounds the step.
        let mut sent = vec![0usize; ranks];
        for &x in &points {
            let o = d.owner(x);
            targets.clear();
            d.ghost_targets(x, o, reach, &mut targets);
            sent[o] += targets.len();
        }
        let sent_most = *sent.iter().max().unwrap() * ROW_BYTES;
        println!(
            "| {ranks} | {:.3} | {ghost_mean:.0}, {ghost_most} | {:.3} | {talk} | {sent_most} | {seconds:.3} |",
            most / mean,
            ghost_mean / mean,
        );
    }
}
