//! The simulation domain and the particles that leave it.
//!
//! Policy: a scene may bound its particles by an axis-aligned box, the domain. A particle
//! whose centre leaves the box in a drift (x < lower or x > upper on any axis) is removed at
//! that step, before any force on it is evaluated: its stable id, the step and time, its
//! position, predicted velocity v*(t+Δt) and mass are recorded ([`LostParticle`]), and the
//! count and mass lost appear in the diagnostics and the run summary. The remaining particles
//! keep their ids and contact histories (the removal is a neighbour rebuild without them).
//! A scene with a gas is bounded by the gas box unless it names a domain (a particle outside
//! the grid has no cell to exchange volume and drag with); a scene without gas and without a
//! domain removes nothing. A run from which every particle has left stops with an error.
//! Along a periodic axis nothing leaves: the particle re-enters at the opposite face.

use crate::error::{DemError, Result};
use crate::lanes::Vec3;

/// An axis-aligned box that bounds the particle centres \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Lower corner \[m\].
    pub lower: Vec3,
    /// Upper corner \[m\].
    pub upper: Vec3,
    /// Axes along which the box is periodic (nothing leaves along them).
    pub periodic: [bool; 3],
}

impl Domain {
    /// Validates the corners: finite, and lower < upper on every axis.
    pub fn new(lower: [f64; 3], upper: [f64; 3]) -> Result<Self> {
        for a in 0..3 {
            if !(lower[a].is_finite() && upper[a].is_finite() && lower[a] < upper[a]) {
                return Err(DemError::invalid(
                    "domain",
                    format!("lower {lower:?}, upper {upper:?}"),
                    "finite corners with lower < upper on every axis",
                ));
            }
        }
        Ok(Domain {
            lower: Vec3::from(lower),
            upper: Vec3::from(upper),
            periodic: [false; 3],
        })
    }

    /// Whether the point `x` \[m\] lies in the box (faces included) along every axis that is
    /// not periodic.
    pub fn contains(&self, x: &Vec3) -> bool {
        (0..3).all(|a| self.periodic[a] || (x[a] >= self.lower[a] && x[a] <= self.upper[a]))
    }

    /// Whether the box `lower..upper` \[m\] lies wholly in the domain.
    pub fn contains_box(&self, lower: &Vec3, upper: &Vec3) -> bool {
        self.contains(lower) && self.contains(upper)
    }
}

/// The record of a particle removed because it left the domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostParticle {
    /// Stable id \[-\].
    pub id: u32,
    /// The step in which it left \[-\].
    pub step: u64,
    /// The time at the end of that step \[s\].
    pub time: f64,
    /// Centre after the drift that took it out \[m\].
    pub position: Vec3,
    /// Predicted velocity v*(t+Δt) \[m/s\].
    pub velocity: Vec3,
    /// Mass \[kg\].
    pub mass: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_belong_to_the_domain_and_bad_corners_are_refused() {
        let d = Domain::new([0.0; 3], [1.0, 2.0, 3.0]).unwrap();
        assert!(d.contains(&Vec3::new(0.0, 2.0, 1.5)));
        assert!(!d.contains(&Vec3::new(0.5, 2.0 + 1e-12, 1.5)));
        assert!(d.contains_box(&Vec3::new(0.1, 0.1, 0.1), &Vec3::new(1.0, 1.0, 1.0)));
        assert!(!d.contains_box(&Vec3::new(-0.1, 0.1, 0.1), &Vec3::new(1.0, 1.0, 1.0)));
        let open_x = Domain {
            periodic: [true, false, false],
            ..d
        };
        assert!(open_x.contains(&Vec3::new(-0.1, 1.0, 1.0)) && !open_x.contains(&Vec3::new(0.5, -0.1, 1.0)));
        for (lo, hi) in [([0.0; 3], [1.0, 0.0, 1.0]), ([f64::NAN, 0.0, 0.0], [1.0; 3])] {
            let e = Domain::new(lo, hi).unwrap_err().to_string();
            assert!(e.contains("domain") && e.contains("lower < upper"), "{e}");
        }
    }
}
