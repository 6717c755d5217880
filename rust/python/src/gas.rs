//! The gas of a scene from its Python description (`demcfd.Gas._spec()`):
//! `(cells, cell_size, origin, [boundary × 6], density, viscosity, gravity, drag,
//! min_void_fraction, pressure_tolerance, max_iterations, two_way, pressure_solver,
//! immersed_walls, wall_subdivisions, wall_forcing, packed_surfaces)`, each boundary
//! `("wall", velocity)`, `("free_slip",)`, `("inlet", velocity)`, `("outlet", pressure)` or
//! `("periodic",)`.

use crate::errors::{invalid, Result};
use demcfd_core::gas::{Boundary, DragLaw, Forcing, GasConfig, Grid, PressureSolver};
use demcfd_core::Vec3;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

fn boundary(spec: &Bound<'_, PyAny>, face: &str) -> Result<Boundary> {
    let field = format!("gas.boundaries['{face}']");
    let t = spec
        .cast::<PyTuple>()
        .map_err(|_| invalid(&field, "not a boundary description".into(), "a demcfd.gas boundary"))?;
    let kind: String = t.get_item(0)?.extract()?;
    let v3 = |k: usize| -> Result<Vec3> { Ok(Vec3::from(t.get_item(k)?.extract::<[f64; 3]>()?)) };
    Ok(match kind.as_str() {
        "wall" => Boundary::Wall { velocity: v3(1)? },
        "free_slip" => Boundary::FreeSlip,
        "inlet" => Boundary::VelocityInlet { velocity: v3(1)? },
        "outlet" => Boundary::PressureOutlet {
            pressure: t.get_item(1)?.extract()?,
        },
        "periodic" => Boundary::Periodic,
        other => {
            return Err(invalid(
                &field,
                format!("unknown boundary '{other}'"),
                "wall, free_slip, inlet, outlet or periodic",
            ))
        }
    })
}

/// Builds and validates the core [`GasConfig`].
pub fn gas_from_py(spec: &Bound<'_, PyAny>) -> Result<GasConfig> {
    let t = spec
        .cast::<PyTuple>()
        .map_err(|_| invalid("gas", "not a gas description".into(), "a demcfd.Gas"))?;
    let cells: [usize; 3] = t.get_item(0)?.extract()?;
    let spacing: f64 = t.get_item(1)?.extract()?;
    let origin: [f64; 3] = t.get_item(2)?.extract()?;
    let faces: Vec<Bound<'_, PyAny>> = t.get_item(3)?.extract()?;
    if faces.len() != 6 {
        return Err(invalid("gas.boundaries", format!("{} faces", faces.len()), "6 faces"));
    }
    let names = demcfd_core::gas::grid::FACE_NAMES;
    let mut b = [Boundary::FreeSlip; 6];
    for (k, f) in faces.iter().enumerate() {
        b[k] = boundary(f, names[k])?;
    }
    let grid = Grid::new(cells, spacing, origin, b)?;
    let drag: String = t.get_item(7)?.extract()?;
    let config = GasConfig {
        grid,
        density: t.get_item(4)?.extract()?,
        viscosity: t.get_item(5)?.extract()?,
        gravity: Vec3::from(t.get_item(6)?.extract::<[f64; 3]>()?),
        drag: match drag.as_str() {
            "gidaspow" => DragLaw::Gidaspow,
            "blended" => DragLaw::Blended,
            other => return Err(invalid("gas.drag", format!("'{other}'"), "'gidaspow' or 'blended'")),
        },
        min_void_fraction: t.get_item(8)?.extract()?,
        pressure_tolerance: t.get_item(9)?.extract()?,
        max_pressure_iterations: t.get_item(10)?.extract()?,
        two_way: t.get_item(11)?.extract()?,
        pressure_solver: match t.get_item(12)?.extract::<String>()?.as_str() {
            "multigrid" => PressureSolver::MultigridCg,
            "cholesky" => PressureSolver::Cholesky,
            other => {
                return Err(invalid(
                    "gas.pressure_solver",
                    format!("'{other}'"),
                    "'multigrid' or 'cholesky'",
                ))
            }
        },
        immersed_walls: t.get_item(13)?.extract()?,
        wall_subdivisions: t.get_item(14)?.extract()?,
        wall_forcing: match t.get_item(15)?.extract::<String>()?.as_str() {
            "interpolated" => Forcing::Interpolated,
            "volume_fraction" => Forcing::VolumeFraction,
            other => {
                return Err(invalid(
                    "gas.wall_forcing",
                    format!("'{other}'"),
                    "'interpolated' or 'volume_fraction'",
                ))
            }
        },
        packed_surfaces: t.get_item(16)?.extract()?,
    };
    config.validate()?;
    Ok(config)
}
