//! A bounding-volume hierarchy over a closed mesh's triangles, for the signed distance at
//! many points ([`TriangleMesh::sample`]): the nearest triangle by a branch-and-bound descent,
//! the winding number by the fast winding number of Barill et al. (ACM TOG 37 (2018) 43):
//! near clusters summed triangle by triangle, far ones (farther than [`FAR`] × their radius)
//! as one dipole, Ω ≈ N·(p − x)/|p − x|³ with N the cluster's area-weighted normal and p its
//! area-weighted centroid.
//!
//! The distance is the brute force's bit for bit: a box is skipped only when even its nearest
//! point is farther than the best triangle so far (by a relative margin of 1e-9 that covers
//! the rounding of a closest point just outside its triangle's box), so the minimum is taken
//! over a set that holds the nearest triangle, and a minimum of the same numbers is the same
//! number. The sign is the brute force's wherever the winding number is not within the
//! dipoles' error (≲ 1e-2 at [`FAR`] = 2) of ½, which on a closed mesh means everywhere but
//! on the surface itself, where φ = 0 to within that error times nothing.
//!
//! Written here rather than taken from a crate (parry3d) so that the distance stays the
//! brute force's in f64, with no new dependency: the tree is 150 lines and tested against the
//! brute force at every node of a sampled grid.

use super::{closest_on_triangle, triangle_solid_angle, TriangleMesh};
use crate::lanes::Vec3;

/// A cluster is one dipole when the point is farther than this many cluster radii.
pub const FAR: f64 = 2.0;
/// Triangles per leaf at most.
const LEAF: usize = 4;

struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: triangles `order[start..start + count]`; inner (count 0): children `left`, `right`.
    start: u32,
    count: u32,
    left: u32,
    right: u32,
    /// Σ ½ (b − a) × (c − a) over the cluster \[m²\].
    dipole: Vec3,
    /// Area-weighted centroid \[m\].
    centre: Vec3,
    /// The largest distance from `centre` to a vertex of the cluster \[m\].
    radius: f64,
}

/// The hierarchy of one mesh (borrowed).
pub struct MeshBvh<'a> {
    mesh: &'a TriangleMesh,
    nodes: Vec<Node>,
    order: Vec<u32>,
}

impl<'a> MeshBvh<'a> {
    /// Builds the tree: median splits of the triangles' centroids along the longest axis.
    pub fn new(mesh: &'a TriangleMesh) -> Self {
        let corners = |t: u32| mesh.triangles[t as usize].map(|v| mesh.vertices[v as usize]);
        let centroids: Vec<Vec3> = (0..mesh.triangles.len() as u32)
            .map(|t| {
                let [a, b, c] = corners(t);
                (a + b + c) / 3.0
            })
            .collect();
        let mut tree = MeshBvh {
            mesh,
            nodes: Vec::with_capacity(2 * mesh.triangles.len() / LEAF + 1),
            order: (0..mesh.triangles.len() as u32).collect(),
        };
        tree.build(0, mesh.triangles.len(), &centroids);
        tree
    }

    fn build(&mut self, start: usize, end: usize, centroids: &[Vec3]) -> u32 {
        let mesh = self.mesh;
        let corners = |t: u32| mesh.triangles[t as usize].map(|v| mesh.vertices[v as usize]);
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        let (mut dipole, mut weighted, mut area) = (Vec3::zeros(), Vec3::zeros(), 0.0);
        for &t in &self.order[start..end] {
            let [a, b, c] = corners(t);
            for v in [a, b, c] {
                lo = lo.inf(&v);
                hi = hi.sup(&v);
            }
            let n = 0.5 * (b - a).cross(&(c - a));
            dipole += n;
            weighted += n.norm() * centroids[t as usize];
            area += n.norm();
        }
        let centre = weighted / area;
        let radius = self.order[start..end]
            .iter()
            .flat_map(|&t| corners(t))
            .map(|v| (v - centre).norm())
            .fold(0.0, f64::max);
        let index = self.nodes.len() as u32;
        self.nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            count: (end - start) as u32,
            left: 0,
            right: 0,
            dipole,
            centre,
            radius,
        });
        if end - start > LEAF {
            let (mut clo, mut chi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for &t in &self.order[start..end] {
                clo = clo.inf(&centroids[t as usize]);
                chi = chi.sup(&centroids[t as usize]);
            }
            let axis = (chi - clo).imax();
            let mid = (start + end) / 2;
            self.order[start..end].select_nth_unstable_by(mid - start, |&p, &q| {
                centroids[p as usize][axis]
                    .total_cmp(&centroids[q as usize][axis])
                    .then(p.cmp(&q))
            });
            let left = self.build(start, mid, centroids);
            let right = self.build(mid, end, centroids);
            let node = &mut self.nodes[index as usize];
            node.count = 0;
            node.left = left;
            node.right = right;
        }
        index
    }

    /// φ at `x` \[m\] (positive inside): what [`TriangleMesh::signed_distance`] gives.
    pub fn signed_distance(&self, x: &Vec3) -> f64 {
        let d = self.nearest_squared(x).sqrt();
        if (self.winding_number(x)).abs() > 0.5 {
            d
        } else {
            -d
        }
    }

    /// The squared distance to the nearest triangle \[m²\].
    fn nearest_squared(&self, x: &Vec3) -> f64 {
        let box_squared = |n: &Node| (n.lo - x).sup(&Vec3::zeros()).sup(&(x - n.hi)).norm_squared();
        let mut best = f64::INFINITY;
        let mut stack = vec![(0u32, 0.0)];
        while let Some((i, bound)) = stack.pop() {
            if bound * (1.0 - 1e-9) > best {
                continue;
            }
            let node = &self.nodes[i as usize];
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    let [a, b, c] = self.mesh.triangles[t as usize].map(|v| self.mesh.vertices[v as usize]);
                    best = best.min((closest_on_triangle(x, &a, &b, &c) - x).norm_squared());
                }
                continue;
            }
            let (l, r) = (&self.nodes[node.left as usize], &self.nodes[node.right as usize]);
            let (dl, dr) = (box_squared(l), box_squared(r));
            // The nearer child is searched first (pushed last).
            if dl <= dr {
                stack.push((node.right, dr));
                stack.push((node.left, dl));
            } else {
                stack.push((node.left, dl));
                stack.push((node.right, dr));
            }
        }
        best
    }

    /// The generalised winding number w(x) = Σ Ω_t / 4π (≈ ±1 inside, ≈ 0 outside).
    fn winding_number(&self, x: &Vec3) -> f64 {
        let mut solid_angle = 0.0;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            let r = node.centre - x;
            let distance = r.norm();
            if distance > FAR * node.radius {
                solid_angle += node.dipole.dot(&r) / (distance * distance * distance);
            } else if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    let [a, b, c] = self.mesh.triangles[t as usize].map(|v| self.mesh.vertices[v as usize]);
                    solid_angle += triangle_solid_angle(&(a - x), &(b - x), &(c - x));
                }
            } else {
                stack.push(node.left);
                stack.push(node.right);
            }
        }
        solid_angle / (4.0 * std::f64::consts::PI)
    }
}
