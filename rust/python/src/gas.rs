//! The gas of a scene from its Python description, `demcfd.Gas._spec()`: a dict of named
//! settings (`cells`, `cell_size`, `origin`, `boundaries`, `density`, `viscosity`, `gravity`,
//! `drag`, `min_void_fraction`, `pressure_tolerance`, `max_pressure_iterations`, `two_way`,
//! `pressure_solver`, `immersed_walls`, `wall_subdivisions`, `wall_forcing`,
//! `packed_surfaces`), each boundary a dict with its `kind` — `wall` (`velocity`),
//! `free_slip`, `inlet` (`velocity`), `outlet` (`pressure`) or `periodic`.

use crate::errors::{invalid, Result};
use crate::settings::{kind, setting, settings, unknown, vector};
use demcfd_core::gas::{Boundary, DragLaw, Forcing, GasConfig, Grid, PressureSolver};
use pyo3::prelude::*;

fn boundary(spec: &Bound<'_, PyAny>, face: &str) -> Result<Boundary> {
    let field = format!("gas.boundaries['{face}']");
    let b = settings(spec, &field, "a boundary description")?;
    Ok(match kind(b, &field)?.as_str() {
        "wall" => Boundary::Wall {
            velocity: vector(b, &field, "velocity")?,
        },
        "free_slip" => Boundary::FreeSlip,
        "inlet" => Boundary::VelocityInlet {
            velocity: vector(b, &field, "velocity")?,
        },
        "outlet" => Boundary::PressureOutlet {
            pressure: setting(b, &field, "pressure")?,
        },
        "periodic" => Boundary::Periodic,
        other => {
            return Err(unknown(
                &field,
                "boundary",
                other,
                "wall, free_slip, inlet, outlet or periodic",
            ))
        }
    })
}

/// Builds and validates the core [`GasConfig`].
pub fn gas_from_py(spec: &Bound<'_, PyAny>) -> Result<GasConfig> {
    let g = settings(spec, "gas", "a gas description")?;
    let faces: Vec<Bound<'_, PyAny>> = setting(g, "gas", "boundaries")?;
    if faces.len() != 6 {
        return Err(invalid("gas.boundaries", format!("{} faces", faces.len()), "6 faces"));
    }
    let names = demcfd_core::gas::grid::FACE_NAMES;
    let mut b = [Boundary::FreeSlip; 6];
    for (k, f) in faces.iter().enumerate() {
        b[k] = boundary(f, names[k])?;
    }
    let grid = Grid::new(
        setting(g, "gas", "cells")?,
        setting(g, "gas", "cell_size")?,
        setting(g, "gas", "origin")?,
        b,
    )?;
    let choice = |key: &str| setting::<String>(g, "gas", key);
    let config = GasConfig {
        grid,
        density: setting(g, "gas", "density")?,
        viscosity: setting(g, "gas", "viscosity")?,
        gravity: vector(g, "gas", "gravity")?,
        drag: match choice("drag")?.as_str() {
            "gidaspow" => DragLaw::Gidaspow,
            "blended" => DragLaw::Blended,
            other => return Err(invalid("gas.drag", format!("'{other}'"), "'gidaspow' or 'blended'")),
        },
        min_void_fraction: setting(g, "gas", "min_void_fraction")?,
        pressure_tolerance: setting(g, "gas", "pressure_tolerance")?,
        max_pressure_iterations: setting(g, "gas", "max_pressure_iterations")?,
        two_way: setting(g, "gas", "two_way")?,
        pressure_solver: match choice("pressure_solver")?.as_str() {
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
        immersed_walls: setting(g, "gas", "immersed_walls")?,
        wall_subdivisions: setting(g, "gas", "wall_subdivisions")?,
        wall_forcing: match choice("wall_forcing")?.as_str() {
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
        packed_surfaces: setting(g, "gas", "packed_surfaces")?,
    };
    config.validate()?;
    Ok(config)
}

/// Checks a gas description as the engine will when a scene is built with it
/// ([`GasConfig::validate`] and the grid's checks): the range checks of `demcfd.Gas`, made
/// when one is constructed, are the engine's.
#[pyfunction]
pub fn check_gas(spec: &Bound<'_, PyAny>) -> Result<()> {
    gas_from_py(spec).map(|_| ())
}
