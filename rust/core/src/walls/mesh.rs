//! Closed triangle meshes (STL, binary or ASCII) as walls: the mesh is checked to be closed
//! and consistently oriented, then its signed distance is sampled on a grid
//! ([`SampledField`]) that the wall evaluates by trilinear interpolation.
//!
//! Distance: the exact distance to the nearest triangle (closest point on a triangle,
//! Ericson, Real-Time Collision Detection §5.1.5). Sign: the generalised winding number
//! w(x) = Σ Ω_t(x) / 4π with Ω_t the solid angle of each triangle (Van Oosterom & Strackee,
//! IEEE TBME 30 (1983)); |w| > ½ is inside. For a closed mesh w is ±1 inside and 0 outside
//! whatever the orientation, so the sign never leaks along a bad ray. The region the mesh
//! encloses is the solid (φ > 0); a container is the complement of its cavity's mesh.

mod bvh;
pub use bvh::MeshBvh;

use crate::error::{DemError, Result};
use crate::lanes::Vec3;
use crate::walls::sdf::SampledField;
use rayon::prelude::*;
use std::collections::HashMap;

/// A triangle mesh with welded vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions \[m\].
    pub vertices: Vec<Vec3>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Welds exactly equal corner positions of a triangle soup into shared vertices.
    pub fn from_soup(corners: &[[Vec3; 3]]) -> Self {
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let triangles = corners
            .iter()
            .map(|tri| {
                tri.map(|v| {
                    let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
                    *index.entry(key).or_insert_with(|| {
                        vertices.push(v);
                        (vertices.len() - 1) as u32
                    })
                })
            })
            .collect();
        TriangleMesh { vertices, triangles }
    }

    /// Reads an STL file, binary or ASCII, with coordinates multiplied by `scale` (e.g. 1e-3
    /// for a file in millimetres).
    pub fn read_stl(path: &std::path::Path, scale: f64) -> Result<Self> {
        let field = "mesh.path";
        let bytes = std::fs::read(path).map_err(|e| {
            DemError::invalid(
                field,
                format!("cannot read {}: {e}", path.display()),
                "a readable STL file",
            )
        })?;
        let soup = parse_stl(&bytes)
            .map_err(|p| DemError::invalid(field, format!("{}: {p}", path.display()), "an STL file"))?;
        let scaled: Vec<[Vec3; 3]> = soup.iter().map(|t| t.map(|v| v * scale)).collect();
        Ok(Self::from_soup(&scaled))
    }

    /// Checks that the mesh bounds a volume: finite vertices, no degenerate triangle, every
    /// edge shared by exactly two triangles that traverse it in opposite directions.
    pub fn validate(&self) -> Result<()> {
        let field = "mesh";
        if self.triangles.len() < 4 {
            return Err(DemError::invalid(
                field,
                format!("{} triangles", self.triangles.len()),
                "a closed mesh (at least 4 triangles)",
            ));
        }
        if let Some(k) = self.vertices.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
            return Err(DemError::invalid(
                field,
                format!("vertex {k} is {:?}", self.vertices[k]),
                "finite coordinates",
            ));
        }
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for (t, tri) in self.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|v| self.vertices[v as usize]);
            if (b - a).cross(&(c - a)).norm() == 0.0 {
                return Err(DemError::invalid(
                    field,
                    format!("triangle {t} has zero area"),
                    "non-degenerate triangles",
                ));
            }
            for e in 0..3 {
                let (u, v) = (tri[e], tri[(e + 1) % 3]);
                if let Some(other) = directed.insert((u, v), t) {
                    return Err(DemError::invalid(
                        field,
                        format!("triangles {other} and {t} traverse edge {u}–{v} in the same direction"),
                        "a consistently oriented mesh (or an edge shared by more than two triangles)",
                    ));
                }
            }
        }
        for (&(u, v), &t) in &directed {
            if !directed.contains_key(&(v, u)) {
                return Err(DemError::invalid(
                    field,
                    format!("edge {u}–{v} of triangle {t} has no neighbour: the mesh is open"),
                    "a closed mesh (every edge shared by two triangles)",
                ));
            }
        }
        Ok(())
    }

    /// Bounding box of the vertices \[m\].
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.vertices.iter().fold(
            (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), v| (lo.inf(v), hi.sup(v)),
        )
    }

    /// Signed distance φ at `x` \[m\] (positive inside), by brute force over the triangles.
    pub fn signed_distance(&self, x: &Vec3) -> f64 {
        let mut d2 = f64::INFINITY;
        let mut solid_angle = 0.0;
        for tri in &self.triangles {
            let [a, b, c] = tri.map(|v| self.vertices[v as usize]);
            d2 = d2.min((closest_on_triangle(x, &a, &b, &c) - x).norm_squared());
            solid_angle += triangle_solid_angle(&(a - x), &(b - x), &(c - x));
        }
        let inside = (solid_angle / (4.0 * std::f64::consts::PI)).abs() > 0.5;
        if inside {
            d2.sqrt()
        } else {
            -d2.sqrt()
        }
    }

    /// Samples φ on a grid of spacing `spacing` \[m\] covering the mesh and `margin` \[m\]
    /// around it (validates the mesh first), through a [`MeshBvh`]: the brute force's values
    /// at a cost of about nodes × log(triangles).
    pub fn sample(&self, spacing: f64, margin: f64) -> Result<SampledField> {
        self.validate()?;
        crate::error::require_positive("mesh.spacing", spacing)?;
        crate::error::require_non_negative("mesh.margin", margin)?;
        let (lo, hi) = self.bounds();
        let origin = lo - Vec3::repeat(margin);
        let span = hi - lo + Vec3::repeat(2.0 * margin);
        let dims = [0, 1, 2].map(|a| ((span[a] / spacing).ceil() as usize + 1).max(2));
        let nodes = dims[0] * dims[1] * dims[2];
        if nodes > 200_000_000 {
            return Err(DemError::invalid(
                "mesh.spacing",
                format!("{spacing} m gives {nodes} nodes"),
                "a spacing with at most 2e8 nodes",
            ));
        }
        let plane = dims[0] * dims[1];
        let tree = MeshBvh::new(self);
        let mut values = vec![0.0; nodes];
        values.par_chunks_mut(plane).enumerate().for_each(|(k, slab)| {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let x = origin + Vec3::new(i as f64, j as f64, k as f64) * spacing;
                    slab[i + dims[0] * j] = tree.signed_distance(&x);
                }
            }
        });
        SampledField::new(origin.into(), spacing, dims, values)
    }
}

/// Solid angle of triangle (a, b, c) seen from the origin \[sr\], signed by orientation.
fn triangle_solid_angle(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let numerator = a.dot(&b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * numerator.atan2(denominator)
}

/// The point of triangle (a, b, c) closest to p (Ericson §5.1.5).
fn closest_on_triangle(p: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// Parses binary STL (when the size matches the triangle count) or ASCII STL.
fn parse_stl(bytes: &[u8]) -> std::result::Result<Vec<[Vec3; 3]>, String> {
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as usize;
        if bytes.len() == 84 + 50 * count {
            let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes")) as f64;
            return Ok((0..count)
                .map(|t| {
                    let base = 84 + 50 * t + 12;
                    std::array::from_fn(|v| {
                        let o = base + 12 * v;
                        Vec3::new(f(o), f(o + 4), f(o + 8))
                    })
                })
                .collect());
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| "neither binary STL (size mismatch) nor ASCII".to_string())?;
    if !text.trim_start().starts_with("solid") {
        return Err("not an STL file (no 'solid' header, size not 84 + 50 n)".into());
    }
    let mut corners = Vec::new();
    for (line_no, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() == Some("vertex") {
            let coords: Vec<f64> = words
                .map(|w| {
                    w.parse::<f64>()
                        .map_err(|_| format!("line {}: bad number '{w}'", line_no + 1))
                })
                .collect::<std::result::Result<_, _>>()?;
            if coords.len() != 3 {
                return Err(format!("line {}: a vertex needs 3 coordinates", line_no + 1));
            }
            corners.push(Vec3::new(coords[0], coords[1], coords[2]));
        }
    }
    if corners.is_empty() || corners.len() % 3 != 0 {
        return Err(format!("{} vertices: not whole triangles", corners.len()));
    }
    Ok(corners.chunks(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// A triangle soup of the unit icosphere: the icosahedron subdivided `levels` times, every
/// vertex projected onto the sphere (20 · 4^levels triangles, outward-oriented); tests and
/// benchmarks.
pub fn icosphere(levels: usize) -> Vec<[Vec3; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let f = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[Vec3; 3]> = f.iter().map(|t| t.map(|k| v[k])).collect();
    for _ in 0..levels {
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    tris
}

/// Writes a triangle soup as binary STL (tests and examples).
pub fn write_binary_stl(path: &std::path::Path, triangles: &[[Vec3; 3]]) -> std::io::Result<()> {
    let mut out = vec![0u8; 80];
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
        for v in std::iter::once(n).chain(t.iter().copied()) {
            for c in v.iter() {
                out.extend_from_slice(&(*c as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    std::fs::write(path, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::sdf::Shape;

    fn cube() -> Vec<[Vec3; 3]> {
        let c = |x: f64, y: f64, z: f64| Vec3::new(x, y, z);
        let q = |a: Vec3, b: Vec3, cc: Vec3, d: Vec3| [[a, b, cc], [a, cc, d]];
        let (o, x, y, z) = (0.0, 1.0, 1.0, 1.0);
        [
            q(c(o, o, o), c(o, y, o), c(x, y, o), c(x, o, o)), // bottom, outward −z
            q(c(o, o, z), c(x, o, z), c(x, y, z), c(o, y, z)), // top
            q(c(o, o, o), c(x, o, o), c(x, o, z), c(o, o, z)), // front −y
            q(c(o, y, o), c(o, y, z), c(x, y, z), c(x, y, o)), // back +y
            q(c(o, o, o), c(o, o, z), c(o, y, z), c(o, y, o)), // left −x
            q(c(x, o, o), c(x, y, o), c(x, y, z), c(x, o, z)), // right +x
        ]
        .concat()
    }

    #[test]
    fn cube_mesh_distance_matches_the_box() {
        let mesh = TriangleMesh::from_soup(&cube());
        mesh.validate().unwrap();
        let exact = Shape::Box {
            half_extents: Vec3::repeat(0.5),
        };
        for x in [
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::new(0.1, 0.3, 0.9),
            Vec3::new(1.4, 0.2, 0.6),
            Vec3::new(-0.3, 1.2, 1.5),
        ] {
            let want = exact.evaluate(&(x - Vec3::repeat(0.5))).value;
            assert!((mesh.signed_distance(&x) - want).abs() < 1e-14, "{x:?}");
        }
        // Reversed orientation: same sign (winding number magnitude).
        let reversed: Vec<[Vec3; 3]> = cube().iter().map(|&[a, b, c]| [a, c, b]).collect();
        let m2 = TriangleMesh::from_soup(&reversed);
        assert!(m2.signed_distance(&Vec3::repeat(0.5)) > 0.0);
    }

    #[test]
    fn stl_binary_and_ascii_round_trip_and_sample_a_sphere() {
        let dir = std::env::temp_dir().join(format!("demcfd-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tris = icosphere(3); // 1280 triangles
        let bin = dir.join("sphere.stl");
        write_binary_stl(&bin, &tris).unwrap();
        let mut ascii = String::from("solid sphere\n");
        for t in &tris {
            ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
            for v in t {
                // Through f32 like the binary file, so both weld identically.
                ascii.push_str(&format!("   vertex {} {} {}\n", v.x as f32, v.y as f32, v.z as f32));
            }
            ascii.push_str("  endloop\n endfacet\n");
        }
        ascii.push_str("endsolid sphere\n");
        let txt = dir.join("sphere_ascii.stl");
        std::fs::write(&txt, ascii).unwrap();
        let a = TriangleMesh::read_stl(&bin, 1e-3).unwrap();
        let b = TriangleMesh::read_stl(&txt, 1e-3).unwrap();
        assert_eq!(a.triangles.len(), 1280);
        assert_eq!(a.vertices.len(), 642);
        // ASCII numbers are read as f64, binary ones as f32: the same mesh to f32 precision.
        assert_eq!(a.triangles, b.triangles);
        let worst = a
            .vertices
            .iter()
            .zip(&b.vertices)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        assert!(worst < 1e-10, "{worst:e}"); // f32 rounding of 1 mm coordinates
                                             // Sampled at 0.1 mm: φ of the 1 mm sphere within the faceting (1 − cos of the edge
                                             // half-angle ≈ 1.2e-3 R) plus the trilinear error.
        let field = a.sample(1e-4, 2e-4).unwrap();
        let s = Shape::Sampled(field);
        let mut worst: f64 = 0.0;
        for k in 0..50 {
            let x = Vec3::new(
                (k as f64 * 0.37).sin(),
                (k as f64 * 0.71).cos(),
                ((k as f64) * 0.13).sin(),
            ) * 1.2e-3;
            let want = 1e-3 - x.norm();
            worst = worst.max((s.evaluate(&x).value - want).abs());
        }
        assert!(worst < 1.5e-5, "worst |φ − φ_exact| = {worst:e} m");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The tree's φ is the brute force's, bit for bit, at every node of a grid around and
    /// through an icosphere (1280 triangles) and a cube, and at points on a sphere hugging
    /// the surface (10⁻⁹ of the radius inside and outside).
    #[test]
    fn the_tree_gives_the_brute_force_values() {
        for soup in [icosphere(3), cube()] {
            let mesh = TriangleMesh::from_soup(&soup);
            let tree = MeshBvh::new(&mesh);
            let (lo, hi) = mesh.bounds();
            let n = 24;
            let mut checked = 0;
            for k in 0..=n {
                for j in 0..=n {
                    for i in 0..=n {
                        let f = Vec3::new(i as f64, j as f64, k as f64) / n as f64;
                        let x = lo - (hi - lo) * 0.3 + (hi - lo).component_mul(&f) * 1.6;
                        let (brute, fast) = (mesh.signed_distance(&x), tree.signed_distance(&x));
                        assert_eq!(brute.to_bits(), fast.to_bits(), "{x:?}: {brute} vs {fast}");
                        checked += 1;
                    }
                }
            }
            assert_eq!(checked, 25 * 25 * 25);
        }
        let mesh = TriangleMesh::from_soup(&icosphere(3));
        let tree = MeshBvh::new(&mesh);
        for k in 0..2000 {
            let u = Vec3::new(
                (k as f64 * 0.37).sin(),
                (k as f64 * 0.71).cos(),
                (k as f64 * 0.13).sin(),
            )
            .normalize();
            // Radially onto the faceted surface, then just inside and just outside it.
            let on = u * (1.0 + mesh.signed_distance(&u));
            for x in [on * (1.0 - 1e-9), on * (1.0 + 1e-9)] {
                assert_eq!(
                    mesh.signed_distance(&x).to_bits(),
                    tree.signed_distance(&x).to_bits(),
                    "{x:?}"
                );
            }
        }
    }

    #[test]
    fn open_inconsistent_and_degenerate_meshes_are_refused() {
        let mut open = cube();
        open.pop();
        let e = TriangleMesh::from_soup(&open).validate().unwrap_err().to_string();
        assert!(e.contains("open"), "{e}");
        let mut flipped = cube();
        flipped[0] = [flipped[0][0], flipped[0][2], flipped[0][1]];
        let e = TriangleMesh::from_soup(&flipped).validate().unwrap_err().to_string();
        assert!(e.contains("same direction"), "{e}");
        let mut flat = cube();
        flat.push([Vec3::zeros(), Vec3::x(), Vec3::x() * 2.0]);
        let e = TriangleMesh::from_soup(&flat).validate().unwrap_err().to_string();
        assert!(e.contains("zero area"), "{e}");
        let e = parse_stl(b"not an stl").unwrap_err();
        assert!(e.contains("not an STL"), "{e}");
    }
}
