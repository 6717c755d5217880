//! The staggered (MAC) grid: cubic cells of side h, cell-centred ε and p, face-normal
//! velocities on the cell faces, and the boundary condition of each of the six box faces.
//!
//! Layout: cell (i, j, k) is `i + nx (j + ny k)`; the faces normal to axis a form a grid with
//! one more node along a (faces 0 and n_a lie on the box), indexed the same way.

use crate::error::{require_finite3, require_positive, DemError, Result};
use crate::lanes::Vec3;

/// A boundary condition on one face of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// No-slip wall moving tangentially at `velocity` \[m/s\] (its normal part is ignored):
    /// a lid-driven cavity's lid, or a fixed wall with zero velocity.
    Wall {
        /// Wall velocity \[m/s\].
        velocity: Vec3,
    },
    /// Free slip: no normal flow, no shear.
    FreeSlip,
    /// Prescribed inflow: the normal component is the superficial velocity U_n \[m/s\] (volume
    /// flux per unit area, what a fluidisation experiment sets; the gas at the face moves at
    /// U_n / ε, ε of the cell next to it); the tangential components are the gas velocity along
    /// the face.
    VelocityInlet {
        /// Superficial normal, interstitial tangential gas velocity \[m/s\].
        velocity: Vec3,
    },
    /// Prescribed pressure p \[Pa\]; the flow leaves (or enters) freely, zero normal gradient.
    PressureOutlet {
        /// p at the face \[Pa\].
        pressure: f64,
    },
    /// Periodic: the opposite face must be periodic too.
    Periodic,
}

impl Boundary {
    /// A fixed no-slip wall.
    pub fn wall() -> Self {
        Boundary::Wall {
            velocity: Vec3::zeros(),
        }
    }

    /// Whether the face velocity on this boundary is prescribed (walls, free slip, inlets).
    pub fn fixes_normal_velocity(&self) -> bool {
        matches!(
            self,
            Boundary::Wall { .. } | Boundary::FreeSlip | Boundary::VelocityInlet { .. }
        )
    }
}

/// The box faces in order x−, x+, y−, y+, z−, z+.
pub const FACE_NAMES: [&str; 6] = ["x-", "x+", "y-", "y+", "z-", "z+"];

/// A uniform Cartesian grid of cubic cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells per axis.
    pub cells: [usize; 3],
    /// Cell side h \[m\].
    pub spacing: f64,
    /// Lower corner of the box \[m\].
    pub origin: Vec3,
    /// Boundary of each box face, in [`FACE_NAMES`] order.
    pub boundaries: [Boundary; 6],
}

impl Grid {
    /// Builds and validates a grid: positive cell counts and spacing, periodic faces in pairs,
    /// finite boundary values.
    pub fn new(cells: [usize; 3], spacing: f64, origin: [f64; 3], boundaries: [Boundary; 6]) -> Result<Self> {
        require_positive("gas.cell_size", spacing)?;
        require_finite3("gas.origin", origin)?;
        for (a, &n) in cells.iter().enumerate() {
            if n == 0 {
                return Err(DemError::invalid(format!("gas.cells[{a}]"), "got 0", ">= 1"));
            }
        }
        // Checked: (2²²)³ wraps a usize to 0.
        let total = cells.iter().try_fold(1usize, |p, &n| p.checked_mul(n));
        if total.is_none_or(|t| t > 200_000_000) {
            return Err(DemError::invalid(
                "gas.cells",
                format!("{cells:?}"),
                "at most 2e8 cells",
            ));
        }
        for a in 0..3 {
            let (lo, hi) = (boundaries[2 * a], boundaries[2 * a + 1]);
            if (lo == Boundary::Periodic) != (hi == Boundary::Periodic) {
                return Err(DemError::invalid(
                    format!("gas.boundaries['{}']", FACE_NAMES[2 * a]),
                    format!("{} is periodic but {} is not", pick(lo, hi, a).0, pick(lo, hi, a).1),
                    "periodic on both opposite faces or on neither",
                ));
            }
        }
        for (f, b) in boundaries.iter().enumerate() {
            let name = format!("gas.boundaries['{}']", FACE_NAMES[f]);
            match b {
                Boundary::Wall { velocity } | Boundary::VelocityInlet { velocity } => {
                    require_finite3(&name, (*velocity).into())?
                }
                Boundary::PressureOutlet { pressure } if !pressure.is_finite() => {
                    return Err(DemError::invalid(name, format!("pressure {pressure}"), "finite"))
                }
                _ => {}
            }
        }
        Ok(Grid {
            cells,
            spacing,
            origin: Vec3::from(origin),
            boundaries,
        })
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.cells.iter().product()
    }

    /// Cell volume h³ \[m³\].
    pub fn cell_volume(&self) -> f64 {
        self.spacing.powi(3)
    }

    /// Linear index of cell (i, j, k).
    #[inline(always)]
    pub fn cell(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.cells[0] * (j + self.cells[1] * k)
    }

    /// Node counts of the faces normal to axis `a`.
    #[inline(always)]
    pub fn face_dims(&self, a: usize) -> [usize; 3] {
        let mut d = self.cells;
        d[a] += 1;
        d
    }

    /// Number of faces normal to axis `a`.
    pub fn face_count(&self, a: usize) -> usize {
        self.face_dims(a).iter().product()
    }

    /// Linear index of face (i, j, k) normal to axis `a`.
    #[inline(always)]
    pub fn face(&self, a: usize, i: usize, j: usize, k: usize) -> usize {
        let d = self.face_dims(a);
        i + d[0] * (j + d[1] * k)
    }

    /// Whether axis `a` is periodic.
    #[inline(always)]
    pub fn periodic(&self, a: usize) -> bool {
        self.boundaries[2 * a] == Boundary::Periodic
    }

    /// The boundary a face normal to `a` at face index `idx` lies on, if it is a box face.
    #[inline]
    pub fn box_face(&self, a: usize, idx: [usize; 3]) -> Option<Boundary> {
        if idx[a] == 0 {
            Some(self.boundaries[2 * a])
        } else if idx[a] == self.cells[a] {
            Some(self.boundaries[2 * a + 1])
        } else {
            None
        }
    }

    /// Centre of cell (i, j, k) \[m\].
    pub fn cell_centre(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.origin + Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * self.spacing
    }

    /// Upper corner of the box \[m\].
    pub fn upper(&self) -> Vec3 {
        self.origin + Vec3::new(self.cells[0] as f64, self.cells[1] as f64, self.cells[2] as f64) * self.spacing
    }
}

fn pick(lo: Boundary, _hi: Boundary, a: usize) -> (&'static str, &'static str) {
    if lo == Boundary::Periodic {
        (FACE_NAMES[2 * a], FACE_NAMES[2 * a + 1])
    } else {
        (FACE_NAMES[2 * a + 1], FACE_NAMES[2 * a])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_periodic_axis_is_refused() {
        let mut b = [Boundary::wall(); 6];
        b[0] = Boundary::Periodic;
        let e = Grid::new([4, 4, 4], 1e-3, [0.0; 3], b).unwrap_err().to_string();
        assert!(e.contains("gas.boundaries['x-']") && e.contains("x+ is not"), "{e}");
        let e = Grid::new([4, 0, 4], 1e-3, [0.0; 3], [Boundary::wall(); 6])
            .unwrap_err()
            .to_string();
        assert!(e.contains("gas.cells[1]"), "{e}");
    }

    #[test]
    fn indices_and_geometry() {
        let g = Grid::new([3, 4, 5], 0.5, [1.0, 0.0, 0.0], [Boundary::wall(); 6]).unwrap();
        assert_eq!(g.cell_count(), 60);
        assert_eq!(g.face_count(0), 4 * 4 * 5);
        assert_eq!(g.cell(2, 3, 4), 59);
        assert_eq!(g.cell_centre(0, 0, 0), Vec3::new(1.25, 0.25, 0.25));
        assert_eq!(g.upper(), Vec3::new(2.5, 2.0, 2.5));
    }
}
