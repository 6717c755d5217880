//! Materials and the contact law of every pair of materials.
//!
//! A [`Material`] carries a density (used for particles only) and the parameters of the
//! linear spring–dashpot contact law of docs/method.md §1. The law acting between two materials is a
//! [`PairLaw`]: by default the mixing rule of [`PairLaw::mixed`], or set explicitly per pair.

use crate::error::{require_non_negative, require_positive, DemError, Result};

/// Contact parameters of one material (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParameters {
    /// Normal spring constant k \[N/m\].
    pub stiffness: f64,
    /// Coefficient of restitution e of a binary normal impact, in (0, 1].
    pub restitution: f64,
    /// Coulomb friction coefficient μ \[-\], >= 0.
    pub friction: f64,
    /// Tangential to normal spring ratio k_t/k \[-\], > 0 (seed: 1).
    pub tangential_stiffness_ratio: f64,
    /// Tangential to normal dashpot ratio η_t/η \[-\], >= 0 (seed: 1).
    pub tangential_damping_ratio: f64,
}

impl ContactParameters {
    /// The seed material: k = 50 N/m, e = 0.9, μ = 0.3, k_t/k = η_t/η = 1.
    pub fn seed() -> Self {
        ContactParameters {
            stiffness: 50.0,
            restitution: 0.9,
            friction: 0.3,
            tangential_stiffness_ratio: 1.0,
            tangential_damping_ratio: 1.0,
        }
    }

    /// Validates every field; `context` prefixes the field names in errors.
    pub fn validate(&self, context: &str) -> Result<()> {
        require_positive(&format!("{context}stiffness"), self.stiffness)?;
        let e = self.restitution;
        if !(e.is_finite() && e > 0.0 && e <= 1.0) {
            return Err(DemError::invalid(
                format!("{context}restitution"),
                format!("got {e}"),
                "0 < e <= 1",
            ));
        }
        require_non_negative(&format!("{context}friction"), self.friction)?;
        require_positive(
            &format!("{context}tangential_stiffness_ratio"),
            self.tangential_stiffness_ratio,
        )?;
        require_non_negative(
            &format!("{context}tangential_damping_ratio"),
            self.tangential_damping_ratio,
        )?;
        Ok(())
    }
}

/// A material: density and contact parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Solid density ρ_s \[kg/m³\] (ignored for wall materials).
    pub density: f64,
    /// Contact-law parameters.
    pub contact: ContactParameters,
}

impl Material {
    /// The seed powder: ρ_s = 1500 kg/m³ with [`ContactParameters::seed`].
    pub fn seed() -> Self {
        Material {
            density: 1500.0,
            contact: ContactParameters::seed(),
        }
    }

    /// Validates density and contact parameters.
    pub fn validate(&self, context: &str) -> Result<()> {
        require_positive(&format!("{context}density"), self.density)?;
        self.contact.validate(context)
    }
}

/// The damping ratio ζ = −ln e / sqrt(π² + ln² e) of a linear spring–dashpot that
/// rebounds with restitution `e` (dimensionless, 0 < e <= 1).
///
/// Reference: Tsuji, Tanaka & Ishida, Powder Technol. 71 (1992); docs/method.md §1.
pub fn damping_ratio(restitution: f64) -> f64 {
    let ln_e = restitution.ln();
    -ln_e / (std::f64::consts::PI * std::f64::consts::PI + ln_e * ln_e).sqrt()
}

/// The precomputed contact law between two materials.
///
/// The normal dashpot is η = 2 ζ sqrt(m* k) (equivalently
/// η = −2 ln e sqrt(m* k / (π² + ln² e))), with m* the effective mass of the contact
/// (m_i m_j/(m_i+m_j) for a pair, m_i against a wall); so the law stores
/// `damping_per_sqrt_mass` = 2 ζ sqrt(k) and each contact multiplies it by sqrt(m*).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairLaw {
    /// Normal spring k \[N/m\].
    pub stiffness: f64,
    /// Tangential spring k_t \[N/m\].
    pub tangential_stiffness: f64,
    /// 2 ζ sqrt(k) \[N s m⁻¹ kg^-1/2\]: η = this × sqrt(m*).
    pub damping_per_sqrt_mass: f64,
    /// η_t/η \[-\].
    pub tangential_damping_ratio: f64,
    /// Coulomb friction μ \[-\].
    pub friction: f64,
    /// Restitution e the law was built from \[-\].
    pub restitution: f64,
}

impl PairLaw {
    /// Builds the law from one set of contact parameters.
    pub fn new(p: &ContactParameters) -> Self {
        PairLaw {
            stiffness: p.stiffness,
            tangential_stiffness: p.stiffness * p.tangential_stiffness_ratio,
            damping_per_sqrt_mass: 2.0 * damping_ratio(p.restitution) * p.stiffness.sqrt(),
            tangential_damping_ratio: p.tangential_damping_ratio,
            friction: p.friction,
            restitution: p.restitution,
        }
    }

    /// The default law between two different materials: springs in series
    /// (k = 2 k_a k_b/(k_a + k_b), so equal materials give their own k), and the
    /// arithmetic mean of e, μ and the two tangential ratios. Set a pair explicitly
    /// where measured values exist.
    pub fn mixed(a: &ContactParameters, b: &ContactParameters) -> Self {
        let mean = |x: f64, y: f64| 0.5 * (x + y);
        PairLaw::new(&ContactParameters {
            stiffness: 2.0 * a.stiffness * b.stiffness / (a.stiffness + b.stiffness),
            restitution: mean(a.restitution, b.restitution),
            friction: mean(a.friction, b.friction),
            tangential_stiffness_ratio: mean(a.tangential_stiffness_ratio, b.tangential_stiffness_ratio),
            tangential_damping_ratio: mean(a.tangential_damping_ratio, b.tangential_damping_ratio),
        })
    }

    /// Damping ratio ζ of the law.
    pub fn damping_ratio(&self) -> f64 {
        damping_ratio(self.restitution)
    }

    /// Contact time t_c = π / sqrt(k/m* − (η/2m*)²) \[s\] of a normal impact with
    /// effective mass `effective_mass` \[kg\].
    pub fn contact_time(&self, effective_mass: f64) -> f64 {
        let omega0 = (self.stiffness / effective_mass).sqrt();
        let zeta = self.damping_ratio();
        std::f64::consts::PI / (omega0 * (1.0 - zeta * zeta).sqrt())
    }

    /// Largest stable time step \[s\] of the explicit scheme for this law at effective mass
    /// `effective_mass` \[kg\]: Δt_crit = (2/ω)(sqrt(1+ζ²) − ζ) (central difference with
    /// damping; Belytschko et al., Nonlinear Finite Elements, §6.2), with ω the larger of the
    /// normal frequency sqrt(k/m*) and the tangential one sqrt(3.5 k_t/m*) (a sphere's contact
    /// point responds to a tangential force with mass 2/7 m).
    pub fn critical_time_step(&self, effective_mass: f64) -> (f64, &'static str) {
        let zeta = self.damping_ratio();
        let factor = (1.0 + zeta * zeta).sqrt() - zeta;
        let omega_n = (self.stiffness / effective_mass).sqrt();
        let omega_t = (3.5 * self.tangential_stiffness / effective_mass).sqrt();
        if omega_t > omega_n {
            (2.0 / omega_t * factor, "tangential spring with rotation")
        } else {
            (2.0 / omega_n * factor, "normal spring")
        }
    }
}

/// The contact laws of every pair of materials, stored as a dense symmetric table.
#[derive(Debug, Clone)]
pub struct PairTable {
    count: usize,
    laws: Vec<PairLaw>,
}

impl PairTable {
    /// Table with the mixing rule for every pair of `materials`.
    pub fn mixed(materials: &[ContactParameters]) -> Self {
        let count = materials.len();
        let mut laws = Vec::with_capacity(count * count);
        for a in materials {
            for b in materials {
                laws.push(if a == b { PairLaw::new(a) } else { PairLaw::mixed(a, b) });
            }
        }
        PairTable { count, laws }
    }

    /// Number of materials.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True when the table holds no material.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Sets the law between materials `a` and `b` (both orders).
    pub fn set(&mut self, a: usize, b: usize, parameters: &ContactParameters) -> Result<()> {
        for (name, index) in [("first", a), ("second", b)] {
            if index >= self.count {
                return Err(DemError::invalid(
                    format!("pair_laws: {name} material index"),
                    format!("got {index}"),
                    format!("0..{}", self.count),
                ));
            }
        }
        parameters.validate(&format!("pair_laws[({a}, {b})]."))?;
        let law = PairLaw::new(parameters);
        self.laws[a * self.count + b] = law;
        self.laws[b * self.count + a] = law;
        Ok(())
    }

    /// The law between materials `a` and `b`.
    #[inline(always)]
    pub fn get(&self, a: usize, b: usize) -> &PairLaw {
        &self.laws[a * self.count + b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_damping_and_contact_time_match_verification_constants() {
        // docs/verification.md: ζ = 0.03352, η_pp = 3.713e-5, t_c,pp = 3.482e-5 s, t_c,pw = 4.925e-5 s.
        let law = PairLaw::new(&ContactParameters::seed());
        let m = 1500.0 * std::f64::consts::PI / 6.0 * 250e-6_f64.powi(3);
        assert!((law.damping_ratio() - 0.03352).abs() < 5e-6);
        let eta_pp = law.damping_per_sqrt_mass * (m / 2.0).sqrt();
        assert!((eta_pp / 3.713e-5 - 1.0).abs() < 5e-4);
        assert!((law.contact_time(m / 2.0) / 3.482e-5 - 1.0).abs() < 5e-4);
        assert!((law.contact_time(m) / 4.925e-5 - 1.0).abs() < 5e-4);
    }

    #[test]
    fn mixing_equal_materials_is_identity() {
        let p = ContactParameters::seed();
        assert_eq!(PairLaw::mixed(&p, &p), PairLaw::new(&p));
    }

    #[test]
    fn restitution_outside_range_names_field() {
        let mut p = ContactParameters::seed();
        p.restitution = 1.5;
        let err = p.validate("materials[0].").unwrap_err().to_string();
        assert!(err.contains("materials[0].restitution") && err.contains("0 < e <= 1"));
    }
}
