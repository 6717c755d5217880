//! The elastic part of the normal force: F_e(s) as a function of the spring displacement s.
//!
//! A law's normal spring gives the force, its continuation past the end of the contact and its
//! stiffness dF_e/ds; the friction limit reads the last two to follow μ F_n across the kick
//! window ([`super::friction`]).

use crate::dem::material::PairLaw;
use crate::lanes::Real;

/// The elastic normal force of a contact law.
pub trait NormalElastic<T: Real>: Copy {
    /// F_e(s) \[N\]: the repulsive force at spring displacement s \[m\] (0 for s ≤ 0).
    fn force(&self, spring_displacement: T) -> T;
    /// F_e continued past the end of the contact (s ≤ 0) as the smooth extension of its
    /// in-contact branch \[N\], so that the friction limit can be followed to its zero within
    /// the window of the step after a contact ends.
    fn continued(&self, spring_displacement: T) -> T;
    /// dF_e/ds \[N/m\] at s: the rate at which the normal force, and with it the Coulomb limit,
    /// changes as the overlap does.
    fn stiffness(&self, spring_displacement: T) -> T;
}

/// Linear (Hookean) spring F_e = k max(s, 0), k \[N/m\] (Cundall & Strack, Géotechnique 29
/// (1979); docs/contact.md "The law").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSpring<T> {
    /// k \[N/m\].
    pub stiffness: T,
}

impl LinearSpring<f64> {
    /// The spring of `law`.
    #[inline(always)]
    pub fn of(law: &PairLaw) -> Self {
        LinearSpring {
            stiffness: law.stiffness,
        }
    }
}

super::lane_part!(LinearSpring { stiffness });

impl<T: Real> NormalElastic<T> for LinearSpring<T> {
    #[inline(always)]
    fn force(&self, spring_displacement: T) -> T {
        self.stiffness * spring_displacement.max(T::splat(0.0))
    }

    #[inline(always)]
    fn continued(&self, spring_displacement: T) -> T {
        self.stiffness * spring_displacement
    }

    #[inline(always)]
    fn stiffness(&self, _spring_displacement: T) -> T {
        self.stiffness
    }
}
