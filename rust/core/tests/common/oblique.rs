//! An independent reference for the oblique impact of a sphere on a plane wall with the linear
//! spring–dashpot normal law and a Coulomb-limited tangential spring (no tangential dashpot):
//! the normal motion in closed form, the tangential motion integrated by RK4 in its stick and
//! slip phases, with every switch between them located by bisection, so that the result is
//! accurate to round-off whatever the friction regime. Used by the convergence tests and the
//! `tangential_convergence` benchmark.
//!
//! The model (as demcfd's contact law, docs/method.md §1, docs/contact.md): with the contact starting
//! at t = 0 at approach speed v₀, overlap δ(t) = v₀/ω_d e^{−γt} sin ω_d t (γ = η/2m,
//! ω_d² = k/m − γ²), normal force F_n = k δ + η δ̇ (may turn tensile near the end), limit
//! L(t) = μ max(F_n, 0). The contact point slips at u = v_x − r ω_y; its tangential spring ξ
//! obeys ξ̇ = u while k_t |ξ| < L (stick), and F_t = −k_t ξ; in slip F_t = −s L, ξ = s L/k_t
//! (s the sign of ξ). Both u̇ = F_t/m_t with 1/m_t = 1/m + r²/I = 7/(2m) for a solid sphere.
//! Slip ends when the spring would stretch slower than the limit grows: s k_t u < μ Ḟ_n.
#![allow(dead_code)]

/// The rebound of the reference impact.
#[derive(Debug, Clone, Copy)]
pub struct Rebound {
    /// Tangential velocity of the centre after the impact v_t′ \[m/s\].
    pub tangential_velocity: f64,
    /// ω′ r after the impact (positive: rolling forward) \[m/s\].
    pub surface_spin: f64,
    /// Normal rebound speed \[m/s\].
    pub normal_velocity: f64,
    /// Contact time \[s\].
    pub contact_time: f64,
}

/// The impact: mass m \[kg\], radius r \[m\], k, k_t \[N/m\], η \[N s/m\], μ, approach speed
/// v_n > 0 and tangential speed v_t \[m/s\] (no spin before).
#[derive(Debug, Clone, Copy)]
pub struct ObliqueImpact {
    pub mass: f64,
    pub radius: f64,
    pub stiffness: f64,
    pub tangential_stiffness: f64,
    pub damping: f64,
    pub friction: f64,
    pub normal_speed: f64,
    pub tangential_speed: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Stick,
    Slip(f64),
    /// After the normal force has turned tensile: no friction until the contact ends.
    Free,
}

impl ObliqueImpact {
    fn gamma(&self) -> f64 {
        self.damping / (2.0 * self.mass)
    }

    fn omega_d(&self) -> f64 {
        (self.stiffness / self.mass - self.gamma().powi(2)).sqrt()
    }

    /// (δ, δ̇) at time t of the contact.
    fn normal(&self, t: f64) -> (f64, f64) {
        let (g, w, v0) = (self.gamma(), self.omega_d(), self.normal_speed);
        let e = (-g * t).exp();
        (
            v0 / w * e * (w * t).sin(),
            v0 * e * ((w * t).cos() - g / w * (w * t).sin()),
        )
    }

    fn normal_force(&self, t: f64) -> f64 {
        let (d, dd) = self.normal(t);
        self.stiffness * d + self.damping * dd
    }

    /// dF_n/dt = k δ̇ + η δ̈, with m δ̈ = −F_n.
    fn normal_force_rate(&self, t: f64) -> f64 {
        let (_, dd) = self.normal(t);
        self.stiffness * dd - self.damping * self.normal_force(t) / self.mass
    }

    fn limit(&self, t: f64) -> f64 {
        self.friction * self.normal_force(t).max(0.0)
    }

    fn tangential_mass(&self) -> f64 {
        // 1/m_t = 1/m + r²/I, I = 2/5 m r².
        self.mass / 3.5
    }

    /// d(u, ξ, J)/dt in `mode` (ξ is not a state in slip: it is s L/k_t).
    fn rate(&self, mode: Mode, t: f64, y: [f64; 3]) -> [f64; 3] {
        let f = match mode {
            Mode::Stick => -self.tangential_stiffness * y[1],
            Mode::Slip(s) => -s * self.friction * self.normal_force(t),
            Mode::Free => 0.0,
        };
        [f / self.tangential_mass(), y[0], f]
    }

    fn rk4(&self, mode: Mode, t: f64, y: [f64; 3], h: f64) -> [f64; 3] {
        let add = |a: [f64; 3], b: [f64; 3], c: f64| [a[0] + c * b[0], a[1] + c * b[1], a[2] + c * b[2]];
        let k1 = self.rate(mode, t, y);
        let k2 = self.rate(mode, t + h / 2.0, add(y, k1, h / 2.0));
        let k3 = self.rate(mode, t + h / 2.0, add(y, k2, h / 2.0));
        let k4 = self.rate(mode, t + h, add(y, k3, h));
        let mut out = y;
        for c in 0..3 {
            out[c] += h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
        }
        match mode {
            Mode::Slip(s) => out[1] = s * self.limit(t + h) / self.tangential_stiffness,
            Mode::Free => out[1] = 0.0,
            Mode::Stick => {}
        }
        out
    }

    /// The switch function of `mode` at (t, y): negative while the mode holds. Slip ends
    /// either in stick or, when the normal force reaches zero, in free flight (the slip force
    /// μ F_n is integrated unclipped, so that its zero is an event, not a kink inside a step).
    fn switch(&self, mode: Mode, t: f64, y: [f64; 3]) -> f64 {
        match mode {
            Mode::Stick => self.tangential_stiffness * y[1].abs() - self.limit(t),
            Mode::Slip(s) => (self.friction * self.normal_force_rate(t) - s * self.tangential_stiffness * y[0])
                .max(-self.normal_force(t)),
            Mode::Free => -1.0,
        }
    }

    /// Integrates the contact with `steps` RK4 steps (switches located to round-off).
    pub fn rebound(&self, steps: usize) -> Rebound {
        self.rebound_until(steps, f64::INFINITY)
    }

    /// [`Self::rebound`] with the contact cut short at time `until` \[s\] after it began (the
    /// state then; for tracing where an integration departs from it).
    pub fn rebound_until(&self, steps: usize, until: f64) -> Rebound {
        let end = (std::f64::consts::PI / self.omega_d()).min(until);
        let h = end / steps as f64;
        let (mut t, mut y, mut mode) = (0.0, [self.tangential_speed, 0.0, 0.0], Mode::Stick);
        let mut guard = 0;
        while t < end {
            let step = h.min(end - t);
            let next = self.rk4(mode, t, y, step);
            if self.switch(mode, t + step, next) < 0.0 || step <= 0.0 {
                t += step;
                y = next;
                continue;
            }
            // Locate the switch within the step.
            let (mut lo, mut hi) = (0.0, step);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if self.switch(mode, t + mid, self.rk4(mode, t, y, mid)) < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            y = self.rk4(mode, t, y, hi);
            t += hi;
            mode = match mode {
                Mode::Stick => Mode::Slip(y[1].signum()),
                Mode::Slip(_) if self.normal_force(t) <= 0.0 => Mode::Free,
                Mode::Slip(_) => Mode::Stick,
                Mode::Free => Mode::Free,
            };
            guard += 1;
            assert!(guard < 10_000, "the reference switches without end");
        }
        let j = y[2];
        let (_, dd) = self.normal(end);
        Rebound {
            tangential_velocity: self.tangential_speed + j / self.mass,
            surface_spin: -2.5 * j / self.mass,
            normal_velocity: -dd,
            contact_time: end,
        }
    }
}

/// Least-squares slope of log(error) against log(Δt) for Δt = t_c/`resolutions` (the order
/// of convergence over the range).
pub fn fitted_order(resolutions: &[f64], errors: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = resolutions
        .iter()
        .zip(errors)
        .map(|(n, e)| ((1.0 / n).ln(), e.ln()))
        .collect();
    let k = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / k,
        pts.iter().map(|p| p.1).sum::<f64>() / k,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}
