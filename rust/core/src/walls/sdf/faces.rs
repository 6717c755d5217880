//! A wall as the faces that each give a particle one contact (docs/method.md §4.1): the CSG
//! tree split into the solids whose union it is, so that a particle in a concave edge or
//! corner touches each face within reach with its own contact.

use super::*;

/// The most contact faces a wall is split into ([`Shape::contact_faces`]); a shape that
/// would need more keeps its one contact.
pub const MAX_CONTACT_FACES: usize = 64;

impl Shape {
    /// The shape as a union of faces, each of which gives a particle one contact: the
    /// solid is the union of the faces' solids, and where a particle touches two faces at a
    /// concave edge (the floor and the curved wall of a container, the inner corners of a die)
    /// each face acts with its own contact and history, as the same faces given as separate
    /// walls would. A primitive, a smooth shape or an intersection (convex edges) is one face;
    /// the complement of a primitive with edges is the union of the complements of its
    /// smooth pieces (a box cavity: six half-spaces turned inside out); an intersection with
    /// a union distributes over it. More than [`MAX_CONTACT_FACES`] faces: the shape itself.
    pub fn contact_faces(&self) -> Vec<Shape> {
        let faces = self.union_faces();
        if faces.is_empty() || faces.len() > MAX_CONTACT_FACES {
            vec![self.clone()]
        } else {
            faces
        }
    }

    /// Faces whose union is the shape (see [`Shape::contact_faces`]).
    fn union_faces(&self) -> Vec<Shape> {
        match self {
            Shape::Union(parts) => parts.iter().flat_map(Shape::union_faces).collect(),
            Shape::Complement(s) => s
                .intersection_pieces()
                .into_iter()
                .map(|p| match p {
                    Shape::Complement(inner) => *inner,
                    other => Shape::Complement(Box::new(other)),
                })
                .collect(),
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => shape
                .union_faces()
                .into_iter()
                .map(|f| f.transformed(*rotation, *translation))
                .collect(),
            Shape::Intersection(parts) => {
                // (A₁ ∪ A₂) ∩ B = (A₁ ∩ B) ∪ (A₂ ∩ B), over every part that splits.
                let mut combos: Vec<Vec<Shape>> = vec![Vec::new()];
                for part in parts {
                    let faces = part.union_faces();
                    if combos.len() * faces.len() > MAX_CONTACT_FACES {
                        return vec![self.clone()];
                    }
                    combos = combos
                        .into_iter()
                        .flat_map(|c| {
                            faces.iter().map(move |f| {
                                let mut c = c.clone();
                                c.push(f.clone());
                                c
                            })
                        })
                        .collect();
                }
                combos
                    .into_iter()
                    .map(|mut c| {
                        if c.len() == 1 {
                            c.remove(0)
                        } else {
                            Shape::Intersection(c)
                        }
                    })
                    .collect()
            }
            _ => vec![self.clone()],
        }
    }

    /// Pieces whose intersection is the shape, each smooth or with concave edges only, so
    /// that its complement is a single-contact face: a box is six half-spaces, a cylinder an
    /// infinite cylinder and its end planes, a half-cylinder also its flat side, a convex prism
    /// its side planes and ends.
    fn intersection_pieces(&self) -> Vec<Shape> {
        let plane = |point: Vec3, normal: Vec3| Shape::HalfSpace { point, normal };
        match self {
            Shape::Intersection(parts) => parts.iter().flat_map(Shape::intersection_pieces).collect(),
            Shape::Complement(s) => s
                .union_faces()
                .into_iter()
                .map(|f| Shape::Complement(Box::new(f)))
                .collect(),
            Shape::Transform {
                shape,
                rotation,
                translation,
            } => shape
                .intersection_pieces()
                .into_iter()
                .map(|f| f.transformed(*rotation, *translation))
                .collect(),
            Shape::Box { half_extents: h } => (0..3)
                .flat_map(|a| {
                    let mut e = Vec3::zeros();
                    e[a] = 1.0;
                    [plane(e * h[a], e), plane(-e * h[a], -e)]
                })
                .collect(),
            Shape::Extrusion { profile, half_length } => {
                let mut pieces = match profile {
                    Profile::Disc { .. } => vec![],
                    Profile::HalfDisc { radius } => vec![
                        Shape::Extrusion {
                            profile: Profile::Disc { radius: *radius },
                            half_length: f64::INFINITY,
                        },
                        plane(Vec3::zeros(), -Vec3::y()),
                    ],
                    Profile::Polygon { vertices } => match convex_edge_planes(vertices) {
                        Some(planes) => planes.into_iter().map(|(p, n)| plane(p, n)).collect(),
                        None => vec![],
                    },
                };
                if pieces.is_empty() {
                    pieces.push(Shape::Extrusion {
                        profile: profile.clone(),
                        half_length: f64::INFINITY,
                    });
                }
                if half_length.is_finite() {
                    pieces.push(plane(Vec3::z() * *half_length, Vec3::z()));
                    pieces.push(plane(-Vec3::z() * *half_length, -Vec3::z()));
                }
                pieces
            }
            _ => vec![self.clone()],
        }
    }
}

/// The side planes (point, outward unit normal) of a convex polygon prism, or `None` for a
/// polygon that is not convex.
pub(super) fn convex_edge_planes(vertices: &[Vec2]) -> Option<Vec<(Vec3, Vec3)>> {
    let n = vertices.len();
    let area2: f64 = (0..n)
        .map(|k| {
            let (a, b) = (vertices[k], vertices[(k + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum();
    let sign = area2.signum();
    let mut planes = Vec::with_capacity(n);
    for k in 0..n {
        let (a, b, c) = (vertices[k], vertices[(k + 1) % n], vertices[(k + 2) % n]);
        let (e, f) = (b - a, c - b);
        if (e.x * f.y - e.y * f.x) * sign < 0.0 {
            return None;
        }
        // Outward normal of edge a→b: the edge turned away from the interior.
        let normal = Vec3::new(e.y, -e.x, 0.0) * sign;
        let len = normal.norm();
        if len == 0.0 {
            return None;
        }
        planes.push((Vec3::new(a.x, a.y, 0.0), normal / len));
    }
    Some(planes)
}
