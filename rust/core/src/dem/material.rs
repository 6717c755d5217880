//! Materials and the contact law of every pair of materials.
//!
//! A [`Material`] carries a density (used for particles only), the parameters of the
//! linear spring–dashpot contact law of docs/method.md §1 and a coarse-grain ratio ℓ
//! (docs/coarse_graining.md). The law acting between two materials is a [`PairLaw`]: by
//! default the mixing rule of [`PairLaw::mixed`], or set explicitly per pair; a coarse-grained
//! material's springs are then scaled by ℓ ([`ContactParameters::coarse_grained`]).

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

impl ContactParameters {
    /// The parameters that act between coarse particles of ratio `ratio` = ℓ \[-\] when
    /// `self` acts between the particles they stand for: both springs ℓ times stiffer (the
    /// contact stiffness of a linear law grows with the contact's size at a fixed modulus),
    /// e, μ and the ratios kept; the dashpot, built from e and the coarse effective mass,
    /// follows. Then overlaps, contact times and stiffness numbers k/(p d) scale as the
    /// particles do: δ_c/d_c = δ/d, t_c,c = ℓ t_c (docs/coarse_graining.md §2). ℓ = 1 returns
    /// `self` bit for bit.
    pub fn coarse_grained(&self, ratio: f64) -> Self {
        ContactParameters {
            stiffness: self.stiffness * ratio,
            ..*self
        }
    }
}

/// A material: density, contact parameters and coarse-grain ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Solid density ρ_s \[kg/m³\] (ignored for wall materials).
    pub density: f64,
    /// Contact-law parameters, of the original particles.
    pub contact: ContactParameters,
    /// Coarse-grain ratio ℓ \[-\], >= 1: each particle of this material, of diameter d_c,
    /// stands for ℓ³ original particles of diameter d_c/ℓ (docs/coarse_graining.md). 1 (the
    /// default) is the original system. Ignored for wall materials.
    pub coarse_grain: f64,
}

impl Material {
    /// The seed powder: ρ_s = 1500 kg/m³ with [`ContactParameters::seed`], not coarse-grained.
    pub fn seed() -> Self {
        Material {
            density: 1500.0,
            contact: ContactParameters::seed(),
            coarse_grain: 1.0,
        }
    }

    /// Validates density, contact parameters and coarse-grain ratio.
    pub fn validate(&self, context: &str) -> Result<()> {
        require_positive(&format!("{context}density"), self.density)?;
        self.contact.validate(context)?;
        let l = self.coarse_grain;
        if !(l.is_finite() && l >= 1.0) {
            return Err(DemError::invalid(
                format!("{context}coarse_grain"),
                format!("got {l}"),
                "a finite ratio >= 1 (1: the original particles; ℓ: each particle stands for ℓ³ of diameter d/ℓ)",
            ));
        }
        Ok(())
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
        PairLaw::new(&Self::mixed_parameters(a, b))
    }

    /// The parameters of [`PairLaw::mixed`].
    pub fn mixed_parameters(a: &ContactParameters, b: &ContactParameters) -> ContactParameters {
        let mean = |x: f64, y: f64| 0.5 * (x + y);
        ContactParameters {
            stiffness: 2.0 * a.stiffness * b.stiffness / (a.stiffness + b.stiffness),
            restitution: mean(a.restitution, b.restitution),
            friction: mean(a.friction, b.friction),
            tangential_stiffness_ratio: mean(a.tangential_stiffness_ratio, b.tangential_stiffness_ratio),
            tangential_damping_ratio: mean(a.tangential_damping_ratio, b.tangential_damping_ratio),
        }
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

/// The contact laws of every pair of materials, stored as dense tables: one for particle
/// pairs (symmetric) and one for a particle of the first material against a wall of the
/// second. They differ only for coarse-grained materials: a pair of ratios ℓ_a, ℓ_b is
/// scaled by ℓ_ab = 2 ℓ_a ℓ_b/(ℓ_a + ℓ_b) (springs in series, each ℓ times its original),
/// a particle against a wall by its own ℓ_a ([`ContactParameters::coarse_grained`]).
#[derive(Debug, Clone)]
pub struct PairTable {
    count: usize,
    /// Coarse-grain ratio of each material.
    ratios: Vec<f64>,
    /// The laws before coarse graining (what `set` was given), pair-major.
    original: Vec<ContactParameters>,
    laws: Vec<PairLaw>,
    wall_laws: Vec<PairLaw>,
}

/// The ratio ℓ_ab = 2 ℓ_a ℓ_b/(ℓ_a + ℓ_b) that scales the law between coarse particles of
/// ratios `a` and `b` \[-\] (equal ratios give their own; 1 and 1 give exactly 1).
fn pair_ratio(a: f64, b: f64) -> f64 {
    if a == b {
        a
    } else {
        2.0 * a * b / (a + b)
    }
}

impl PairTable {
    /// Table with the mixing rule for every pair of `materials` (contact parameters of the
    /// original particles), not coarse-grained.
    pub fn mixed(materials: &[ContactParameters]) -> Self {
        Self::coarse_grained(materials, &vec![1.0; materials.len()])
    }

    /// Table with the mixing rule for every pair of `materials`, of coarse-grain ratios
    /// `ratios` (one per material, >= 1; checked by [`Material::validate`]).
    pub fn coarse_grained(materials: &[ContactParameters], ratios: &[f64]) -> Self {
        assert_eq!(materials.len(), ratios.len(), "one coarse-grain ratio per material");
        let count = materials.len();
        let mut original = Vec::with_capacity(count * count);
        for a in materials {
            for b in materials {
                original.push(if a == b { *a } else { PairLaw::mixed_parameters(a, b) });
            }
        }
        let mut table = PairTable {
            count,
            ratios: ratios.to_vec(),
            original,
            laws: vec![PairLaw::new(&ContactParameters::seed()); count * count],
            wall_laws: vec![PairLaw::new(&ContactParameters::seed()); count * count],
        };
        for a in 0..count {
            for b in 0..count {
                table.build(a, b);
            }
        }
        table
    }

    /// Builds the pair and wall laws of materials `a`, `b` from their original parameters.
    fn build(&mut self, a: usize, b: usize) {
        let k = a * self.count + b;
        let p = self.original[k];
        let (la, lb) = (self.ratios[a], self.ratios[b]);
        self.laws[k] = PairLaw::new(&p.coarse_grained(pair_ratio(la, lb)));
        self.wall_laws[k] = PairLaw::new(&p.coarse_grained(la));
    }

    /// Coarse-grain ratio ℓ of each material \[-\].
    pub fn coarse_grain(&self) -> &[f64] {
        &self.ratios
    }

    /// Whether any material is coarse-grained (ℓ > 1).
    pub fn any_coarse_grained(&self) -> bool {
        self.ratios.iter().any(|&l| l != 1.0)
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
        self.original[a * self.count + b] = *parameters;
        self.original[b * self.count + a] = *parameters;
        self.build(a, b);
        self.build(b, a);
        Ok(())
    }

    /// The law between particles of materials `a` and `b`.
    #[inline(always)]
    pub fn get(&self, a: usize, b: usize) -> &PairLaw {
        &self.laws[a * self.count + b]
    }

    /// The law between a particle of material `particle` and a wall of material `wall`.
    #[inline(always)]
    pub fn wall(&self, particle: usize, wall: usize) -> &PairLaw {
        &self.wall_laws[particle * self.count + wall]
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
    fn ratio_one_is_the_table_without_coarse_graining_bit_for_bit() {
        let a = ContactParameters::seed();
        let b = ContactParameters {
            stiffness: 80.0,
            friction: 0.1,
            ..a
        };
        let plain = PairTable::mixed(&[a, b]);
        let one = PairTable::coarse_grained(&[a, b], &[1.0, 1.0]);
        let between = PairLaw::mixed_parameters(&a, &b);
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert_eq!(
                one.get(i, j),
                &PairLaw::new(if i == j { [&a, &b][i] } else { &between })
            );
            assert_eq!(one.get(i, j), plain.get(i, j));
            assert_eq!(one.wall(i, j), plain.get(i, j));
        }
        assert!(!one.any_coarse_grained());
    }

    #[test]
    fn coarse_springs_scale_by_the_ratio_and_keep_restitution_and_overlaps() {
        // docs/coarse_graining.md §2: k_c = ℓ k, so with m_c = ℓ³ m the contact time is ℓ t_c,
        // the damping ratio (and e) are kept, and a binary impact at speed v reaches
        // δ_max,c = ℓ δ_max: the same overlap relative to the diameter.
        let p = ContactParameters::seed();
        let m = 1500.0 * std::f64::consts::PI / 6.0 * 250e-6_f64.powi(3);
        let original = PairLaw::new(&p);
        for l in [2.0_f64, 3.0, 4.0] {
            let table = PairTable::coarse_grained(&[p], &[l]);
            let law = table.get(0, 0);
            let mc = l.powi(3) * m;
            assert_eq!(law.stiffness, l * p.stiffness);
            assert_eq!(law.tangential_stiffness, l * p.stiffness * p.tangential_stiffness_ratio);
            assert_eq!((law.friction, law.restitution), (p.friction, p.restitution));
            assert!((law.contact_time(mc / 2.0) / (l * original.contact_time(m / 2.0)) - 1.0).abs() < 1e-12);
            let eta = law.damping_per_sqrt_mass * (mc / 2.0).sqrt();
            let eta0 = original.damping_per_sqrt_mass * (m / 2.0).sqrt();
            assert!((eta / (l * l * eta0) - 1.0).abs() < 1e-12, "η_c = ℓ² η");
            // Undamped peak overlap v sqrt(m*/k) relative to the diameter: the same.
            let relative = |mass: f64, k: f64, d: f64| (mass / 2.0 / k).sqrt() / d;
            assert!((relative(mc, law.stiffness, l * 250e-6) / relative(m, p.stiffness, 250e-6) - 1.0).abs() < 1e-12);
            // A wall contact scales by the particle's ratio, whatever the wall's material.
            assert_eq!(table.wall(0, 0).stiffness, l * p.stiffness);
        }
    }

    #[test]
    fn pairs_of_different_ratios_scale_as_springs_in_series() {
        let p = ContactParameters::seed();
        let table = PairTable::coarse_grained(&[p, p], &[1.0, 3.0]);
        assert_eq!(table.get(0, 1).stiffness, 1.5 * p.stiffness);
        assert_eq!(table.get(1, 0).stiffness, 1.5 * p.stiffness);
        assert_eq!(table.wall(1, 0).stiffness, 3.0 * p.stiffness);
        assert_eq!(table.wall(0, 1).stiffness, p.stiffness);
        // An explicit law is the original particles' and is scaled the same way.
        let mut set = table.clone();
        let explicit = ContactParameters { stiffness: 10.0, ..p };
        set.set(0, 1, &explicit).unwrap();
        assert_eq!(set.get(1, 0).stiffness, 15.0);
        assert_eq!(set.wall(1, 0).stiffness, 30.0);
    }

    #[test]
    fn a_ratio_below_one_or_not_finite_is_refused_by_name() {
        for l in [0.5, 0.0, -2.0, f64::NAN, f64::INFINITY] {
            let m = Material {
                coarse_grain: l,
                ..Material::seed()
            };
            let err = m.validate("materials[1].").unwrap_err().to_string();
            assert!(
                err.contains("materials[1].coarse_grain") && err.contains(">= 1"),
                "{err}"
            );
        }
        assert!(Material {
            coarse_grain: 2.5,
            ..Material::seed()
        }
        .validate("m.")
        .is_ok());
    }

    #[test]
    fn restitution_outside_range_names_field() {
        let mut p = ContactParameters::seed();
        p.restitution = 1.5;
        let err = p.validate("materials[0].").unwrap_err().to_string();
        assert!(err.contains("materials[0].restitution") && err.contains("0 < e <= 1"));
    }
}
