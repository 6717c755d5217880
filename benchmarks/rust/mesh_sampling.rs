//! Sampling a closed STL mesh's signed distance on a grid: the bounding-volume hierarchy
//! (`TriangleMesh::sample`) against the brute force over every triangle, side by side, on an
//! icosphere of 20 · 4^levels triangles; the values are compared node by node.
//!
//!     cargo run --release --example mesh_sampling -- [levels=5] [radius_mm=20] [spacing_mm=1]
//!         [--no-brute]
use demcfd_core::walls::mesh::{icosphere, TriangleMesh};
use demcfd_core::Vec3;
use rayon::prelude::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let brute = !args.iter().any(|a| a == "--no-brute");
    let numbers: Vec<f64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let levels = numbers.first().copied().unwrap_or(5.0) as usize;
    let radius = numbers.get(1).copied().unwrap_or(20.0) * 1e-3;
    let spacing = numbers.get(2).copied().unwrap_or(1.0) * 1e-3;
    let soup: Vec<[Vec3; 3]> = icosphere(levels).iter().map(|t| t.map(|v| v * radius)).collect();
    let mesh = TriangleMesh::from_soup(&soup);
    let margin = 2.0 * spacing;
    let started = Instant::now();
    let field = mesh.sample(spacing, margin).expect("a closed mesh");
    let tree_seconds = started.elapsed().as_secs_f64();
    let dims = field.dims;
    let nodes = dims[0] * dims[1] * dims[2];
    println!(
        "{} triangles, {}×{}×{} = {nodes} nodes at {} mm, {} threads",
        mesh.triangles.len(),
        dims[0],
        dims[1],
        dims[2],
        spacing * 1e3,
        rayon::current_num_threads()
    );
    println!(
        "tree:  {tree_seconds:.3} s ({:.3e} nodes/s)",
        nodes as f64 / tree_seconds
    );
    if !brute {
        return;
    }
    let origin = field.origin;
    let started = Instant::now();
    let values: Vec<f64> = (0..nodes)
        .into_par_iter()
        .map(|n| {
            let (i, j, k) = (n % dims[0], (n / dims[0]) % dims[1], n / (dims[0] * dims[1]));
            mesh.signed_distance(&(origin + Vec3::new(i as f64, j as f64, k as f64) * spacing))
        })
        .collect();
    let brute_seconds = started.elapsed().as_secs_f64();
    let differ = values
        .iter()
        .zip(&field.values)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    let worst = values
        .iter()
        .zip(&field.values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "brute: {brute_seconds:.3} s ({:.3e} nodes/s)",
        nodes as f64 / brute_seconds
    );
    println!(
        "speed-up {:.1}×; nodes that differ: {differ} of {nodes} (largest difference {worst:.3e} m)",
        brute_seconds / tree_seconds
    );
}
