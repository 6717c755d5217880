//! Wall shapes and motions from their Python description: nested tuples that the classes of
//! `demcfd.shapes` and `demcfd.motion` build (`("sphere", radius)`, `("union", [..])`, …),
//! plus the module functions that evaluate shapes, sample meshes and query motions.

use crate::errors::{invalid, Result};
use crate::vectors;
use demcfd_core::walls::mesh::TriangleMesh;
use demcfd_core::walls::sdf::{Profile, Vec2};
use demcfd_core::{Motion, SampledField, Shape, Vec3};
use nalgebra::{Unit, UnitQuaternion};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// (values (N,), gradients (N, 3)) or (vertices (V, 3), triangles (T, 3)) as numpy arrays.
type ArrayPair<'py, A, B> = (Bound<'py, A>, Bound<'py, B>);

fn bad(field: &str, what: String) -> crate::errors::Error {
    invalid(field, what, "a shape built by the classes of demcfd.shapes")
}

fn v3(t: &Bound<'_, PyTuple>, k: usize) -> Result<Vec3> {
    let a: [f64; 3] = t.get_item(k)?.extract()?;
    Ok(Vec3::from(a))
}

/// Builds a core [`Shape`] from its tuple description.
pub fn shape_from_py(spec: &Bound<'_, PyAny>, field: &str) -> Result<Shape> {
    let t = spec
        .cast::<PyTuple>()
        .map_err(|_| bad(field, "not a shape description".into()))?;
    let kind: String = t.get_item(0)?.extract()?;
    let f = |k: usize| -> Result<f64> { Ok(t.get_item(k)?.extract()?) };
    Ok(match kind.as_str() {
        "half_space" => {
            let normal = v3(t, 2)?;
            Shape::HalfSpace {
                point: v3(t, 1)?,
                normal: normal / normal.norm(),
            }
        }
        "box" => Shape::Box {
            half_extents: v3(t, 1)?,
        },
        "sphere" => Shape::Sphere { radius: f(1)? },
        "extrusion" => {
            let p = t.get_item(1)?;
            let p = p.cast::<PyTuple>().map_err(|_| bad(field, "bad profile".into()))?;
            let pk: String = p.get_item(0)?.extract()?;
            let profile = match pk.as_str() {
                "disc" => Profile::Disc {
                    radius: p.get_item(1)?.extract()?,
                },
                "half_disc" => Profile::HalfDisc {
                    radius: p.get_item(1)?.extract()?,
                },
                "polygon" => {
                    let v: Vec<[f64; 2]> = p.get_item(1)?.extract()?;
                    Profile::Polygon {
                        vertices: v.into_iter().map(|[x, y]| Vec2::new(x, y)).collect(),
                    }
                }
                other => return Err(bad(field, format!("unknown profile '{other}'"))),
            };
            Shape::Extrusion {
                profile,
                half_length: f(2)?,
            }
        }
        "transform" => Shape::Transform {
            shape: Box::new(shape_from_py(&t.get_item(1)?, field)?),
            rotation: UnitQuaternion::from_scaled_axis(v3(t, 2)?),
            translation: v3(t, 3)?,
        },
        "union" | "intersection" => {
            let parts: Vec<Bound<'_, PyAny>> = t.get_item(1)?.extract()?;
            let shapes = parts
                .iter()
                .enumerate()
                .map(|(k, s)| shape_from_py(s, &format!("{field}[{k}]")))
                .collect::<Result<Vec<_>>>()?;
            if kind == "union" {
                Shape::Union(shapes)
            } else {
                Shape::Intersection(shapes)
            }
        }
        "complement" => Shape::Complement(Box::new(shape_from_py(&t.get_item(1)?, field)?)),
        "sampled" => {
            let origin: [f64; 3] = t.get_item(1)?.extract()?;
            let dims: [usize; 3] = t.get_item(3)?.extract()?;
            let values: PyReadonlyArray1<'_, f64> = t.get_item(4)?.extract()?;
            Shape::Sampled(SampledField::new(
                origin,
                f(2)?,
                dims,
                values.as_slice().map_err(PyErr::from)?.to_vec(),
            )?)
        }
        other => return Err(bad(field, format!("unknown shape '{other}'"))),
    })
}

/// Builds a core [`Motion`] from its tuple description.
pub fn motion_from_py(spec: &Bound<'_, PyAny>, field: &str) -> Result<Motion> {
    let t = spec
        .cast::<PyTuple>()
        .map_err(|_| invalid(field, "not a motion description".into(), "a demcfd.motion object"))?;
    let kind: String = t.get_item(0)?.extract()?;
    let f = |k: usize| -> Result<f64> { Ok(t.get_item(k)?.extract()?) };
    Ok(match kind.as_str() {
        "static" => Motion::Static,
        "linear" => Motion::Linear {
            velocity: v3(t, 1)?,
            start: f(2)?,
            stop: f(3)?,
        },
        "spin" => Motion::Spin {
            axis: Unit::new_normalize(v3(t, 1)?),
            center: v3(t, 2)?,
            rate: f(3)?,
            start: f(4)?,
            stop: f(5)?,
        },
        "keyframes" => {
            let times: Vec<f64> = t.get_item(1)?.extract()?;
            let positions: Vec<[f64; 3]> = t.get_item(2)?.extract()?;
            let rotations: Vec<[f64; 3]> = t.get_item(3)?.extract()?;
            Motion::Keyframes {
                times,
                translations: positions.into_iter().map(Vec3::from).collect(),
                rotations: rotations
                    .into_iter()
                    .map(|r| UnitQuaternion::from_scaled_axis(Vec3::from(r)))
                    .collect(),
            }
        }
        other => {
            return Err(invalid(
                field,
                format!("unknown motion '{other}'"),
                "a demcfd.motion object",
            ))
        }
    })
}

/// φ \[m\] and ∇φ at each row of `points` (N, 3) \[m\]: positive inside the solid.
#[pyfunction]
pub fn evaluate_shape<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    points: &Bound<'py, PyAny>,
) -> Result<ArrayPair<'py, PyArray1<f64>, PyArray2<f64>>> {
    let shape = shape_from_py(spec, "shape")?;
    shape.validate("shape")?;
    let points = vectors("points", points, None)?;
    let (values, gradients) = py.detach(|| {
        let mut values = Vec::with_capacity(points.len());
        let mut gradients = Array2::<f64>::zeros((points.len(), 3));
        for (k, p) in points.iter().enumerate() {
            let e = shape.evaluate(&Vec3::from(*p));
            values.push(e.value);
            for a in 0..3 {
                gradients[[k, a]] = e.gradient[a];
            }
        }
        (values, gradients)
    });
    Ok((values.into_pyarray(py), gradients.into_pyarray(py)))
}

/// Reads an STL file (binary or ASCII), coordinates times `scale`: (vertices (V, 3),
/// triangles (T, 3)) with equal corners welded.
#[pyfunction]
pub fn read_stl<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    scale: f64,
) -> Result<ArrayPair<'py, PyArray2<f64>, PyArray2<u32>>> {
    let mesh = TriangleMesh::read_stl(&path, scale)?;
    Ok(mesh_arrays(py, &mesh))
}

fn mesh_arrays<'py>(py: Python<'py>, mesh: &TriangleMesh) -> ArrayPair<'py, PyArray2<f64>, PyArray2<u32>> {
    let v = Array2::from_shape_fn((mesh.vertices.len(), 3), |(i, a)| mesh.vertices[i][a]);
    let t = Array2::from_shape_fn((mesh.triangles.len(), 3), |(i, a)| mesh.triangles[i][a]);
    (v.into_pyarray(py), t.into_pyarray(py))
}

/// Samples the signed distance of the closed mesh (vertices (V, 3) \[m\], triangles (T, 3)) on
/// a grid of `spacing` \[m\] reaching `margin` \[m\] beyond it: (values with x fastest, origin,
/// dims). Refuses open, inconsistently oriented or degenerate meshes.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn sample_mesh<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    triangles: PyReadonlyArray2<'py, i64>,
    spacing: f64,
    margin: f64,
) -> Result<(Bound<'py, PyArray1<f64>>, [f64; 3], [usize; 3])> {
    let vertices: Vec<Vec3> = vectors("vertices", vertices, None)?
        .into_iter()
        .map(Vec3::from)
        .collect();
    let shape = triangles.shape();
    if shape[1] != 3 {
        return Err(invalid(
            "triangles",
            format!("shape {shape:?}"),
            "an integer array of shape (T, 3)",
        ));
    }
    let flat = triangles.as_slice().map_err(PyErr::from)?;
    let mut tris = Vec::with_capacity(shape[0]);
    for (k, c) in flat.chunks(3).enumerate() {
        if c.iter().any(|&v| v < 0 || v as usize >= vertices.len()) {
            return Err(invalid(
                "triangles",
                format!("triangle {k} refers to vertex {c:?}"),
                &format!("indices 0..{}", vertices.len()),
            ));
        }
        tris.push([c[0] as u32, c[1] as u32, c[2] as u32]);
    }
    let mesh = TriangleMesh {
        vertices,
        triangles: tris,
    };
    let field = py.detach(|| mesh.sample(spacing, margin))?;
    Ok((field.values.into_pyarray(py), field.origin.into(), field.dims))
}

/// The pose of a motion at time `t` \[s\]: (translation \[m\], rotation matrix, velocity
/// \[m/s\], angular velocity \[rad/s\]), and its stop time \[s\] (infinite if it never stops).
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn motion_pose<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    t: f64,
) -> Result<([f64; 3], Bound<'py, PyArray2<f64>>, [f64; 3], [f64; 3], f64)> {
    let motion = motion_from_py(spec, "motion")?;
    motion.validate("motion")?;
    let pose = motion.pose(t);
    let r = pose.rotation.to_rotation_matrix();
    let m = Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)]);
    Ok((
        pose.translation.into(),
        m.into_pyarray(py),
        pose.velocity.into(),
        pose.angular_velocity.into(),
        motion.stop_time(),
    ))
}
