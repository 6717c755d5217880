//! Prescribed rigid motion of a wall. A motion maps the wall's shape as built (its reference
//! placement at t = 0) to its placement at time t:
//!
//!   x(t) = R(t) x_ref + d(t),   velocity of the wall material at x: v(x) = ḋ + ω × (x − d),
//!
//! with R(0) = I and d(0) = 0 for every motion except keyframes, whose first frame may be any
//! pose. The signed distance at time t is φ(x, t) = φ_ref(Rᵀ (x − d)) and ∇φ = R ∇φ_ref.

use crate::error::{require_finite3, DemError, Result};
use crate::lanes::Vec3;
use nalgebra::{Unit, UnitQuaternion};

/// A rigid placement with its rates at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// R: reference frame → world.
    pub rotation: UnitQuaternion<f64>,
    /// d \[m\].
    pub translation: Vec3,
    /// ḋ \[m/s\].
    pub velocity: Vec3,
    /// ω \[rad/s\] (world frame).
    pub angular_velocity: Vec3,
}

impl Pose {
    /// No displacement, at rest.
    pub fn identity() -> Self {
        Pose {
            rotation: UnitQuaternion::identity(),
            translation: Vec3::zeros(),
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
        }
    }

    /// World point of the reference point `x_ref` \[m\].
    pub fn apply(&self, x_ref: &Vec3) -> Vec3 {
        self.rotation.transform_vector(x_ref) + self.translation
    }

    /// Reference point of the world point `x` \[m\].
    pub fn inverse_apply(&self, x: &Vec3) -> Vec3 {
        self.rotation.inverse_transform_vector(&(x - self.translation))
    }

    /// Velocity of the wall material at world point `x` \[m/s\].
    pub fn velocity_at(&self, x: &Vec3) -> Vec3 {
        self.velocity + self.angular_velocity.cross(&(x - self.translation))
    }

    /// Whether the wall is at rest at this time.
    pub fn is_at_rest(&self) -> bool {
        self.velocity == Vec3::zeros() && self.angular_velocity == Vec3::zeros()
    }
}

/// A prescribed motion.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// The wall never moves.
    Static,
    /// Constant velocity v between `start` and `stop`, at rest before and after:
    /// d(t) = v · clamp(t − start, 0, stop − start) (the punch: 20 mm down, then stops).
    Linear {
        /// v \[m/s\].
        velocity: Vec3,
        /// Start time \[s\].
        start: f64,
        /// Stop time \[s\] (may be infinite).
        stop: f64,
    },
    /// Rotation about the axis through `center` at `rate` between `start` and `stop`.
    Spin {
        /// Unit axis \[-\].
        axis: Unit<Vec3>,
        /// A point of the axis \[m\].
        center: Vec3,
        /// Angular rate Ω \[rad/s\] (right-handed about `axis`).
        rate: f64,
        /// Start time \[s\].
        start: f64,
        /// Stop time \[s\] (may be infinite).
        stop: f64,
    },
    /// Piecewise-linear poses: translation linear and rotation interpolated along the
    /// shortest arc (constant ω) between keyframes; at the first pose before the first
    /// time and at the last pose after the last one.
    Keyframes {
        /// Strictly increasing times \[s\].
        times: Vec<f64>,
        /// d at each time \[m\].
        translations: Vec<Vec3>,
        /// R at each time.
        rotations: Vec<UnitQuaternion<f64>>,
    },
}

impl Motion {
    /// Checks the parameters; `field` names the motion in messages. (Length: one arm per
    /// kind of motion.)
    pub fn validate(&self, field: &str) -> Result<()> {
        let times = |start: f64, stop: f64| -> Result<()> {
            if !start.is_finite() {
                return Err(DemError::invalid(
                    format!("{field}.start"),
                    format!("got {start}"),
                    "finite",
                ));
            }
            if stop.is_nan() || stop < start {
                return Err(DemError::invalid(
                    format!("{field}.stop"),
                    format!("stop {stop} s before start {start} s"),
                    ">= start (infinite allowed)",
                ));
            }
            Ok(())
        };
        match self {
            Motion::Static => Ok(()),
            Motion::Linear { velocity, start, stop } => {
                require_finite3(&format!("{field}.velocity"), (*velocity).into())?;
                times(*start, *stop)
            }
            Motion::Spin {
                axis,
                center,
                rate,
                start,
                stop,
            } => {
                require_finite3(&format!("{field}.axis"), (*axis.as_ref()).into())?;
                require_finite3(&format!("{field}.center"), (*center).into())?;
                if !rate.is_finite() {
                    return Err(DemError::invalid(
                        format!("{field}.rate"),
                        format!("got {rate}"),
                        "finite",
                    ));
                }
                times(*start, *stop)
            }
            Motion::Keyframes {
                times: t,
                translations,
                rotations,
            } => {
                if t.is_empty() || t.len() != translations.len() || t.len() != rotations.len() {
                    return Err(DemError::invalid(
                        format!("{field}.times"),
                        format!(
                            "{} times, {} positions, {} rotations",
                            t.len(),
                            translations.len(),
                            rotations.len()
                        ),
                        "at least one keyframe, as many positions and rotations as times",
                    ));
                }
                if let Some(k) = t
                    .windows(2)
                    .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
                {
                    return Err(DemError::invalid(
                        format!("{field}.times"),
                        format!("times[{}] = {} is not after times[{k}] = {}", k + 1, t[k + 1], t[k]),
                        "strictly increasing times",
                    ));
                }
                if let Some(k) = t.iter().position(|v| !v.is_finite()) {
                    return Err(DemError::invalid(
                        format!("{field}.times"),
                        format!("times[{k}] = {}", t[k]),
                        "finite",
                    ));
                }
                for (k, d) in translations.iter().enumerate() {
                    require_finite3(&format!("{field}.positions[{k}]"), (*d).into())?;
                }
                Ok(())
            }
        }
    }

    /// Whether the wall ever moves.
    pub fn is_static(&self) -> bool {
        match self {
            Motion::Static => true,
            Motion::Linear { velocity, start, stop } => *velocity == Vec3::zeros() || stop == start,
            Motion::Spin { rate, start, stop, .. } => *rate == 0.0 || stop == start,
            Motion::Keyframes {
                translations,
                rotations,
                ..
            } => translations.iter().all(|d| *d == translations[0]) && rotations.iter().all(|r| *r == rotations[0]),
        }
    }

    /// The time after which the wall is at rest for good \[s\] (0 for a static wall,
    /// infinite for one that never stops).
    pub fn stop_time(&self) -> f64 {
        match self {
            Motion::Static => 0.0,
            Motion::Linear { stop, .. } | Motion::Spin { stop, .. } => *stop,
            Motion::Keyframes { times, .. } => *times.last().expect("validated"),
        }
    }

    /// The pose at time t \[s\]. Rates are those of the interval [t, t + dt) for dt → 0, so a
    /// wall is at rest from its stop time on.
    pub fn pose(&self, t: f64) -> Pose {
        match self {
            Motion::Static => Pose::identity(),
            Motion::Linear { velocity, start, stop } => {
                let moving = t >= *start && t < *stop;
                Pose {
                    translation: velocity * (t.min(*stop) - start).max(0.0),
                    velocity: if moving { *velocity } else { Vec3::zeros() },
                    ..Pose::identity()
                }
            }
            Motion::Spin {
                axis,
                center,
                rate,
                start,
                stop,
            } => {
                let angle = rate * (t.min(*stop) - start).max(0.0);
                let rotation = UnitQuaternion::from_axis_angle(axis, angle);
                let moving = t >= *start && t < *stop;
                let omega = if moving { axis.as_ref() * *rate } else { Vec3::zeros() };
                // Rotation about `center`: x = R (x_ref − c) + c, so d = c − R c.
                let translation = center - rotation.transform_vector(center);
                Pose {
                    rotation,
                    translation,
                    // v(x) = ω × (x − c) = ḋ + ω × (x − d) with ḋ = ω × (d − c).
                    velocity: omega.cross(&(translation - center)),
                    angular_velocity: omega,
                }
            }
            Motion::Keyframes {
                times,
                translations,
                rotations,
            } => {
                let n = times.len();
                if t < times[0] || n == 1 {
                    return Pose {
                        rotation: rotations[0],
                        translation: translations[0],
                        ..Pose::identity()
                    };
                }
                if t >= times[n - 1] {
                    return Pose {
                        rotation: rotations[n - 1],
                        translation: translations[n - 1],
                        ..Pose::identity()
                    };
                }
                let k = times.partition_point(|&tk| tk <= t) - 1;
                let span = times[k + 1] - times[k];
                let s = (t - times[k]) / span;
                let step = rotations[k + 1] * rotations[k].inverse();
                let rotvec = step.scaled_axis();
                Pose {
                    rotation: UnitQuaternion::from_scaled_axis(rotvec * s) * rotations[k],
                    translation: translations[k] + (translations[k + 1] - translations[k]) * s,
                    velocity: (translations[k + 1] - translations[k]) / span,
                    angular_velocity: rotvec / span,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn punch_descends_then_stops() {
        let m = Motion::Linear {
            velocity: Vec3::new(0.0, 0.0, -0.1),
            start: 0.0,
            stop: 0.2,
        };
        assert_eq!(m.pose(-1.0).translation, Vec3::zeros());
        let p = m.pose(0.1);
        assert!((p.translation.z + 0.01).abs() < 1e-15);
        assert_eq!(p.velocity.z, -0.1);
        let p = m.pose(0.3);
        assert!((p.translation.z + 0.02).abs() < 1e-15);
        assert!(p.is_at_rest());
        assert_eq!(m.stop_time(), 0.2);
    }

    #[test]
    fn spin_moves_points_on_circles_with_omega_cross_r() {
        let c = Vec3::new(1.0, 2.0, 0.0);
        let m = Motion::Spin {
            axis: Vec3::z_axis(),
            center: c,
            rate: 2.0,
            start: 0.0,
            stop: f64::INFINITY,
        };
        let t = 0.25 * std::f64::consts::PI; // quarter turn
        let p = m.pose(t);
        let x = p.apply(&(c + Vec3::x()));
        assert!((x - (c + Vec3::y())).norm() < 1e-14);
        assert!((p.velocity_at(&x) - Vec3::new(-2.0, 0.0, 0.0)).norm() < 1e-14);
        // A velocity by finite differences of the placement.
        let h = 1e-6;
        let fd = (m.pose(t + h).apply(&(c + Vec3::x())) - m.pose(t - h).apply(&(c + Vec3::x()))) / (2.0 * h);
        assert!((fd - p.velocity_at(&x)).norm() < 1e-8);
    }

    #[test]
    fn keyframes_interpolate_and_rates_match_finite_differences() {
        let m = Motion::Keyframes {
            times: vec![0.0, 1.0, 3.0],
            translations: vec![Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 2.0, 0.0)],
            rotations: vec![
                UnitQuaternion::identity(),
                UnitQuaternion::from_axis_angle(&Vec3::z_axis(), 0.5),
                UnitQuaternion::from_axis_angle(&Vec3::x_axis(), 0.3),
            ],
        };
        m.validate("m").unwrap();
        assert_eq!(m.pose(0.5).translation, Vec3::new(0.5, 0.0, 0.0));
        assert!((m.pose(0.5).rotation.angle() - 0.25).abs() < 1e-14);
        assert_eq!(m.pose(10.0).translation, Vec3::new(1.0, 2.0, 0.0));
        assert!(m.pose(10.0).is_at_rest());
        let x_ref = Vec3::new(0.3, -0.4, 0.7);
        for t in [0.3, 1.7, 2.5] {
            let h = 1e-6;
            let fd = (m.pose(t + h).apply(&x_ref) - m.pose(t - h).apply(&x_ref)) / (2.0 * h);
            let p = m.pose(t);
            assert!((fd - p.velocity_at(&p.apply(&x_ref))).norm() < 1e-8, "t = {t}");
        }
        assert_eq!(m.stop_time(), 3.0);
    }

    #[test]
    fn motion_that_ends_before_it_starts_is_refused() {
        let m = Motion::Linear {
            velocity: Vec3::z(),
            start: 1.0,
            stop: 0.5,
        };
        assert!(m
            .validate("walls[2].motion")
            .unwrap_err()
            .to_string()
            .contains("walls[2].motion.stop"));
        let k = Motion::Keyframes {
            times: vec![0.0, 0.0],
            translations: vec![Vec3::zeros(); 2],
            rotations: vec![UnitQuaternion::identity(); 2],
        };
        assert!(k.validate("m").unwrap_err().to_string().contains("m.times"));
    }
}
