//! The gas's settings: properties, boundaries and numerical choices, and their checks.
use super::*;

/// Gas properties and numerical settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GasConfig {
    /// The grid and its boundaries.
    pub grid: Grid,
    /// ρ_f \[kg/m³\].
    pub density: f64,
    /// μ_f \[Pa s\].
    pub viscosity: f64,
    /// g \[m/s²\].
    pub gravity: Vec3,
    /// The drag closure.
    pub drag: DragLaw,
    /// Floor ε_min of the void fraction \[-\].
    pub min_void_fraction: f64,
    /// Relative residual of the pressure solve.
    pub pressure_tolerance: f64,
    /// Iteration limit of the pressure solve.
    pub max_pressure_iterations: usize,
    /// Whether the particles' drag acts back on the gas (false: one-way coupling).
    pub two_way: bool,
    /// How the pressure equation is solved.
    pub pressure_solver: PressureSolver,
    /// Whether the scene's walls act on the gas as an immersed boundary (docs/method.md §4.2).
    pub immersed_walls: bool,
    /// Times a control volume cut by a wall is split into 2³ for its solid fraction.
    pub wall_subdivisions: u32,
    /// How the walls impose their velocity on the gas.
    pub wall_forcing: Forcing,
    /// Whether a particle in a packing takes its drag at the packing's void fraction,
    /// converted into pressure gradient with it where the drag lands ([`PackedSurface`],
    /// docs/coupling.md): a packed bed's pressure drop right to its ends on cells of a few
    /// diameters.
    pub packed_surfaces: bool,
}

/// The solver of the pressure equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureSolver {
    /// Conjugate gradients with a geometric-multigrid V-cycle preconditioner, warm-started
    /// (the default: about 10 iterations to 1e-8 at any size, cost linear in the cells).
    MultigridCg,
    /// faer's sparse Cholesky, symbolic analysis once per grid (exact, but 13× slower at
    /// 32³ cells and 160× at 64³ on the development machine; see benchmarks/RESULTS.md).
    Cholesky,
}

impl GasConfig {
    /// Air of the seed case (ρ = 1 kg/m³, μ = 1.8e-5 Pa s) on `grid`, Gidaspow drag, ε_min 0.2,
    /// pressure tolerance 1e-8, gravity −9.81 z.
    pub fn air(grid: Grid) -> Self {
        GasConfig {
            grid,
            density: 1.0,
            viscosity: 1.8e-5,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag: DragLaw::Gidaspow,
            min_void_fraction: 0.2,
            pressure_tolerance: 1e-8,
            max_pressure_iterations: 500,
            two_way: true,
            pressure_solver: PressureSolver::MultigridCg,
            immersed_walls: true,
            wall_subdivisions: 1,
            wall_forcing: Forcing::Interpolated,
            packed_surfaces: true,
        }
    }

    /// Checks the physical and numerical parameters.
    pub fn validate(&self) -> Result<()> {
        require_positive("gas.density", self.density)?;
        require_positive("gas.viscosity", self.viscosity)?;
        crate::error::require_finite3("gas.gravity", self.gravity.into())?;
        let e = self.min_void_fraction;
        if !(e > 0.0 && e < 1.0) {
            return Err(DemError::invalid(
                "gas.min_void_fraction",
                format!("got {e}"),
                "0 < ε_min < 1",
            ));
        }
        let t = self.pressure_tolerance;
        if !(t > 0.0 && t < 1.0) {
            return Err(DemError::invalid(
                "gas.pressure_tolerance",
                format!("got {t}"),
                "0 < tolerance < 1",
            ));
        }
        if self.wall_subdivisions > 4 {
            return Err(DemError::invalid(
                "gas.wall_subdivisions",
                format!("got {}", self.wall_subdivisions),
                "0 to 4 (each level costs up to 8 times the evaluations of a cut cell)",
            ));
        }
        Ok(())
    }
}
