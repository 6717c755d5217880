//! Walls, their shapes and motions from their Python description: dicts of named settings that
//! the classes of `demcfd.shapes` and `demcfd.motion` build (`{"kind": "sphere", "radius": r}`,
//! `{"kind": "union", "shapes": [..]}`, …), each setting read by its name; plus the module
//! functions that evaluate shapes, sample meshes and query motions.

use crate::errors::{invalid, Result};
use crate::settings::{kind, setting, settings, unknown, vector};
use crate::vectors;
use demcfd_core::error::require_positive;
use demcfd_core::walls::mesh::TriangleMesh;
use demcfd_core::walls::sdf::{Profile, Vec2};
use demcfd_core::{Motion, SampledField, Shape, Vec3, Wall};
use nalgebra::{Unit, UnitQuaternion};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// (values (N,), gradients (N, 3)) or (vertices (V, 3), triangles (T, 3)) as numpy arrays.
type ArrayPair<'py, A, B> = (Bound<'py, A>, Bound<'py, B>);

/// Builds a core [`Shape`] from its description: a dict of named settings with its `kind`
/// (`{"kind": "sphere", "radius": r}`, `{"kind": "union", "shapes": [..]}`, …), as the
/// classes of `demcfd.shapes` build it; a missing or mistyped setting is refused naming
/// `field.key`. (Length: one match arm per kind of shape.)
pub fn shape_from_py(spec: &Bound<'_, PyAny>, field: &str) -> Result<Shape> {
    let d = settings(spec, field, "a shape built by the classes of demcfd.shapes")?;
    let nested = |key: &str| -> Result<Shape> { shape_from_py(&setting(d, field, key)?, &format!("{field}.{key}")) };
    let shape_kind = kind(d, field)?;
    Ok(match shape_kind.as_str() {
        "half_space" => {
            // Normalised here; a zero normal stays zero for the engine's check to name.
            let normal = vector(d, field, "normal")?;
            let length = normal.norm();
            Shape::HalfSpace {
                point: vector(d, field, "point")?,
                normal: if length > 0.0 { normal / length } else { normal },
            }
        }
        "box" => Shape::Box {
            half_extents: vector(d, field, "half_extents")?,
        },
        "sphere" => Shape::Sphere {
            radius: setting(d, field, "radius")?,
        },
        "extrusion" => {
            let owner = format!("{field}.profile");
            let p: Bound<'_, PyAny> = setting(d, field, "profile")?;
            let p = settings(&p, &owner, "a profile")?;
            let profile = match kind(p, &owner)?.as_str() {
                "disc" => Profile::Disc {
                    radius: setting(p, &owner, "radius")?,
                },
                "half_disc" => Profile::HalfDisc {
                    radius: setting(p, &owner, "radius")?,
                },
                "polygon" => Profile::Polygon {
                    vertices: setting::<Vec<[f64; 2]>>(p, &owner, "vertices")?
                        .into_iter()
                        .map(|[x, y]| Vec2::new(x, y))
                        .collect(),
                },
                other => return Err(unknown(&owner, "profile", other, "disc, half_disc or polygon")),
            };
            Shape::Extrusion {
                profile,
                half_length: setting(d, field, "half_length")?,
            }
        }
        "transform" => Shape::Transform {
            shape: Box::new(nested("shape")?),
            rotation: UnitQuaternion::from_scaled_axis(vector(d, field, "rotation")?),
            translation: vector(d, field, "translation")?,
        },
        "union" | "intersection" => {
            let parts: Vec<Bound<'_, PyAny>> = setting(d, field, "shapes")?;
            let shapes = parts
                .iter()
                .enumerate()
                .map(|(k, s)| shape_from_py(s, &format!("{field}.shapes[{k}]")))
                .collect::<Result<Vec<_>>>()?;
            if shape_kind == "union" {
                Shape::Union(shapes)
            } else {
                Shape::Intersection(shapes)
            }
        }
        "complement" => Shape::Complement(Box::new(nested("shape")?)),
        "sampled" => {
            let values: PyReadonlyArray1<'_, f64> = setting(d, field, "values")?;
            let spacing = setting(d, field, "spacing")?;
            require_positive(&format!("{field}.spacing"), spacing)?;
            Shape::Sampled(SampledField::new(
                setting(d, field, "origin")?,
                spacing,
                setting(d, field, "dims")?,
                values.as_slice().map_err(PyErr::from)?.to_vec(),
            )?)
        }
        other => {
            return Err(unknown(
                field,
                "shape",
                other,
                "half_space, box, sphere, extrusion, transform, union, intersection, complement or sampled",
            ))
        }
    })
}

/// Builds a core [`Motion`] from its description, a dict of named settings with its `kind`
/// as the classes of `demcfd.motion` build it.
pub fn motion_from_py(spec: &Bound<'_, PyAny>, field: &str) -> Result<Motion> {
    let d = settings(spec, field, "a demcfd.motion object")?;
    Ok(match kind(d, field)?.as_str() {
        "static" => Motion::Static,
        "linear" => Motion::Linear {
            velocity: vector(d, field, "velocity")?,
            start: setting(d, field, "start")?,
            stop: setting(d, field, "stop")?,
        },
        "spin" => Motion::Spin {
            axis: Unit::new_normalize(vector(d, field, "axis")?),
            center: vector(d, field, "center")?,
            rate: setting(d, field, "rate")?,
            start: setting(d, field, "start")?,
            stop: setting(d, field, "stop")?,
        },
        "keyframes" => Motion::Keyframes {
            times: setting(d, field, "times")?,
            translations: setting::<Vec<[f64; 3]>>(d, field, "positions")?
                .into_iter()
                .map(Vec3::from)
                .collect(),
            rotations: setting::<Vec<[f64; 3]>>(d, field, "rotations")?
                .into_iter()
                .map(|r| UnitQuaternion::from_scaled_axis(Vec3::from(r)))
                .collect(),
        },
        other => return Err(unknown(field, "motion", other, "static, linear, spin or keyframes")),
    })
}

/// Builds a core [`Wall`] from its description `{"shape": .., "material": k, "motion": ..}`
/// (`material` the index of the wall's material in the scene's list).
pub fn wall_from_py(spec: &Bound<'_, PyAny>, field: &str) -> Result<Wall> {
    let d = settings(spec, field, "a wall built by demcfd.Wall")?;
    let shape = shape_from_py(&setting(d, field, "shape")?, &format!("{field}.shape"))?;
    let motion = motion_from_py(&setting(d, field, "motion")?, &format!("{field}.motion"))?;
    Ok(Wall::new(shape, setting(d, field, "material")?).moving(motion))
}

/// Checks a shape description as the engine will when a wall is built of it: the range
/// checks of `demcfd.shapes`' classes, made when a shape is constructed, are the engine's
/// ([`Shape::validate`]), named after `name` (`"Sphere"` → `Sphere.radius`).
#[pyfunction]
pub fn check_shape(spec: &Bound<'_, PyAny>, name: &str) -> Result<()> {
    Ok(shape_from_py(spec, name)?.validate(name)?)
}

/// Checks a motion description as the engine will ([`Motion::validate`]), named after `name`.
#[pyfunction]
pub fn check_motion(spec: &Bound<'_, PyAny>, name: &str) -> Result<()> {
    Ok(motion_from_py(spec, name)?.validate(name)?)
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
