//! The contact kernel's per-particle inputs: rows of four lanes written by every half kick and
//! drift, read by the pair and wall stages four contacts at a time.

use crate::dem::particles::Particles;
use crate::determinism::CHUNK;
use crate::lanes::Vec3;
use rayon::prelude::*;
use wide::f64x4;

/// What the contact kernel reads of each particle, as rows of four lanes (32-byte aligned)
/// so that four contacts are loaded with one load per particle and row and transposed into
/// lanes, instead of twelve scalar loads per row.
///
/// Besides the predicted velocities v*, ω* (which the dashpots use), the rows carry the kick
/// Δv = Δt/2 · F/m, Δω = Δt/2 · T/I that the prediction added to the half-step velocities, so
/// that the tangential spring can be advanced with the half-step velocities v* − Δv
/// ([`crate::dem::contact::pair_slip_increment`]). Δv_x and r Δω_x ride in the fourth lanes of the
/// velocity and spin rows (which the kernel subtracts and adds across a pair, as Δv and r Δω
/// must be); the rest fill a fourth row.
#[derive(Debug, Clone, Default)]
pub struct ContactInputs {
    /// (x, y, z, r) \[m\].
    pub position_radius: Vec<f64x4>,
    /// (v*_x, v*_y, v*_z, Δv_x) \[m/s\].
    pub velocity: Vec<f64x4>,
    /// (r ω*_x, r ω*_y, r ω*_z, r Δω_x) \[m/s\].
    pub surface_spin: Vec<f64x4>,
    /// (Δv_y, Δv_z, r Δω_y, r Δω_z) \[m/s\].
    pub kick: Vec<f64x4>,
}

/// Signs that combine the kick rows of a pair as i's row plus this times j's: the Δv lanes
/// differ, the r Δω lanes add.
pub const KICK_ROW_SIGNS: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];

impl ContactInputs {
    /// The four rows of a particle at x \[m\] of radius r \[m\] with predicted velocities
    /// v* \[m/s\] and ω* \[rad/s\] that include the kick Δv \[m/s\], Δω \[rad/s\]:
    /// (x, r), (v*, Δv_x), (r ω*, r Δω_x), (Δv_y, Δv_z, r Δω_y, r Δω_z).
    #[inline(always)]
    pub fn rows_of(x: Vec3, r: f64, v: Vec3, w: Vec3, dv: Vec3, dw: Vec3) -> [f64x4; 4] {
        let spin = w * r;
        let dspin = dw * r;
        [
            f64x4::new([x.x, x.y, x.z, r]),
            f64x4::new([v.x, v.y, v.z, dv.x]),
            f64x4::new([spin.x, spin.y, spin.z, dspin.x]),
            f64x4::new([dv.y, dv.z, dspin.y, dspin.z]),
        ]
    }

    /// The kick of slot `i`: Δv \[m/s\] and r Δω \[m/s\] (see the type's documentation).
    #[inline(always)]
    pub fn kick_of(&self, i: usize) -> (Vec3, Vec3) {
        let [_, _, _, vx] = self.velocity[i].to_array();
        let [_, _, _, sx] = self.surface_spin[i].to_array();
        let [vy, vz, sy, sz] = self.kick[i].to_array();
        (Vec3::new(vx, vy, vz), Vec3::new(sx, sy, sz))
    }

    /// Moves the position row of slot `i` to `x` \[m\] (radius `r` \[m\]), as a periodic wrap
    /// moves the particle; nothing to do before the rows are first filled.
    pub fn set_position(&mut self, i: usize, x: Vec3, r: f64) {
        if let Some(row) = self.position_radius.get_mut(i) {
            *row = f64x4::new([x.x, x.y, x.z, r]);
        }
    }

    /// Predicted v* of slot `i` \[m/s\].
    #[inline(always)]
    pub fn velocity_of(&self, i: usize) -> Vec3 {
        let [x, y, z, _] = self.velocity[i].to_array();
        Vec3::new(x, y, z)
    }

    /// r ω* of slot `i` \[m/s\].
    #[inline(always)]
    pub fn surface_spin_of(&self, i: usize) -> Vec3 {
        let [x, y, z, _] = self.surface_spin[i].to_array();
        Vec3::new(x, y, z)
    }

    /// Reorders the rows as the particles: new slot k takes old slot `order[k]` (nothing to
    /// do before the rows are first filled).
    pub fn permute(&mut self, order: &[u32]) {
        for rows in [
            &mut self.position_radius,
            &mut self.velocity,
            &mut self.surface_spin,
            &mut self.kick,
        ] {
            if !rows.is_empty() {
                *rows = order.iter().map(|&o| rows[o as usize]).collect();
            }
        }
    }

    /// Sizes the rows for `n` particles (their values are then to be filled).
    pub fn resize(&mut self, n: usize) {
        let zero = f64x4::splat(0.0);
        for rows in [
            &mut self.position_radius,
            &mut self.velocity,
            &mut self.surface_spin,
            &mut self.kick,
        ] {
            rows.resize(n, zero);
        }
    }

    /// Fills the rows from the particles, with their velocities as the predicted ones and no
    /// kick (the state at the start, or restored from a checkpoint). The half kick and drift
    /// writes the rows every step ([`crate::dem::integrate::kick_and_drift`]).
    pub fn fill(&mut self, particles: &Particles) {
        self.resize(particles.len());
        let (velocity, angular_velocity) = (&particles.velocity, &particles.angular_velocity);
        let (x, r) = (&particles.position, &particles.radius);
        self.position_radius
            .par_chunks_mut(CHUNK)
            .zip(self.velocity.par_chunks_mut(CHUNK))
            .zip(self.surface_spin.par_chunks_mut(CHUNK))
            .zip(self.kick.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (((xr, v), s), kick))| {
                for k in 0..xr.len() {
                    let i = c * CHUNK + k;
                    let (v_i, w_i, none) = (velocity[i], angular_velocity[i], Vec3::zeros());
                    [xr[k], v[k], s[k], kick[k]] = Self::rows_of(x[i], r[i], v_i, w_i, none, none);
                }
            });
    }
}

/// The 4 × 4 transpose: lane l of row k becomes lane k of row l.
#[inline(always)]
pub(crate) fn transpose(rows: [f64x4; 4]) -> [f64x4; 4] {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    // SAFETY: with AVX enabled at compile time, f64x4 is a transparent wrapper of __m256d
    // (same size and alignment), and these shuffles only move lanes.
    unsafe {
        use std::arch::x86_64::*;
        let [r0, r1, r2, r3]: [__m256d; 4] = std::mem::transmute(rows);
        let t0 = _mm256_unpacklo_pd(r0, r1);
        let t1 = _mm256_unpackhi_pd(r0, r1);
        let t2 = _mm256_unpacklo_pd(r2, r3);
        let t3 = _mm256_unpackhi_pd(r2, r3);
        std::mem::transmute::<[__m256d; 4], [f64x4; 4]>([
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ])
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    f64x4::transpose(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_moves_lane_l_of_row_k_to_lane_k_of_row_l() {
        let rows: [f64x4; 4] = std::array::from_fn(|k| f64x4::new(std::array::from_fn(|l| (10 * k + l) as f64)));
        let t = transpose(rows);
        for (l, row) in t.iter().enumerate() {
            for (k, &value) in row.as_array().iter().enumerate() {
                assert_eq!(value, (10 * k + l) as f64);
            }
        }
        assert_eq!(transpose(t), rows);
    }
}
