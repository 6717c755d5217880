//! Per-contact output: every pair and particle–wall contact of the last force evaluation with
//! its overlap, normal and tangential force and whether it slides — force chains for ParaView,
//! contact statistics from Python.
//!
//! The forces are the ones the step applied (the pair stage keeps each pair's result when
//! [`Simulation::set_contact_recording`] is on; the wall stage keeps every entry's result
//! anyway). The geometry is that of the current state, which is the state those forces were
//! evaluated at (the last step's end): n = (x_i − x_j)/|x_i − x_j| for a pair (towards i),
//! n = −∇φ/|∇φ| for a wall entry (into the particle); F_n = (F·n) n, F_t = F − F_n; the
//! overlap δ = r_i + r_j − |x_i − x_j| (a pair) or r + φ(x) (a wall, φ > 0 inside the
//! solid); a contact slides when |F_t| reaches μ max(F·n, 0) (to 1e-9 relative).

use crate::error::{DemError, Result};
use crate::lanes::Vec3;
use crate::simulation::Simulation;

/// One contact between two particles, or a particle and a wall face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// The particle's stable id (for a pair, the first of the two).
    pub id: u32,
    /// The partner's id (a pair), or the wall's index (a wall contact).
    pub other: u32,
    /// The wall face within its wall ([`crate::walls::Wall::faces`]); 0 for a pair.
    pub face: u16,
    /// Overlap δ \[m\] (negative inside the dashpot's half-step window before touching).
    pub overlap: f64,
    /// The contact point \[m\]: midway into the overlap (a pair), the surface point x − r n
    /// moved δ/2 back (a wall).
    pub point: Vec3,
    /// Unit normal, towards the particle `id` \[-\].
    pub normal: Vec3,
    /// Normal force on the particle `id` \[N\] (F·n) n.
    pub normal_force: Vec3,
    /// Tangential force on the particle `id` \[N\].
    pub tangential_force: Vec3,
    /// Whether the tangential force is at the Coulomb limit μ F_n.
    pub sliding: bool,
}

/// The contacts of the last force evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contacts {
    /// Particle pairs with a non-zero force, in the lists' pair order.
    pub pairs: Vec<ContactRecord>,
    /// Particle–wall entries with a non-zero force, in the lists' order.
    pub walls: Vec<ContactRecord>,
}

/// The record of a contact on the particle `id` at `x` of radius `r` \[m\] with force `force`
/// \[N\], unit `normal` towards it and friction coefficient `friction`.
#[allow(clippy::too_many_arguments)]
fn record(
    id: u32,
    other: u32,
    face: u16,
    overlap: f64,
    x: Vec3,
    r: f64,
    normal: Vec3,
    force: Vec3,
    friction: f64,
) -> ContactRecord {
    let along = force.dot(&normal);
    let normal_force = normal * along;
    let tangential_force = force - normal_force;
    let magnitude = tangential_force.norm();
    ContactRecord {
        id,
        other,
        face,
        overlap,
        point: x - normal * (r - 0.5 * overlap),
        normal,
        normal_force,
        tangential_force,
        sliding: magnitude > 0.0 && magnitude >= friction * along.max(0.0) * (1.0 - 1e-9),
    }
}

impl Simulation {
    /// Keeps (or stops keeping) each pair's force from the next step on, for [`Self::contacts`].
    /// Off by default: the pair stage then stores nothing more than the step needs.
    pub fn set_contact_recording(&mut self, on: bool) {
        self.workspace.pairs.recording = on;
        if !on {
            self.workspace.pairs.record = Vec::new();
        }
    }

    /// Whether pair forces are being kept (see [`Self::set_contact_recording`]).
    pub fn contact_recording(&self) -> bool {
        self.workspace.pairs.recording
    }

    /// Every contact of the last force evaluation (see the module documentation). Needs
    /// contact recording on and a step taken since it was switched on.
    pub fn contacts(&self) -> Result<Contacts> {
        self.refuse_over_ranks("contacts")?;
        let pairs_kept = &self.workspace.pairs.record;
        let lists = &self.neighbors;
        if !self.workspace.pairs.recording || pairs_kept.len() != lists.pair_partner.len() {
            return Err(DemError::invalid(
                "contacts",
                "no pair forces kept",
                "contact recording switched on and a step taken since",
            ));
        }
        let p = &self.particles;
        let mut out = Contacts::default();
        for i in 0..p.len() {
            for q in lists.pair_start[i] as usize..lists.pair_start[i + 1] as usize {
                let result = pairs_kept[q];
                if result.force == Vec3::zeros() {
                    continue;
                }
                let j = lists.pair_partner[q] as usize;
                let d = lists.separation(&p.position, i, q);
                let distance = d.norm();
                let normal = d / distance;
                let overlap = p.radius[i] + p.radius[j] - distance;
                let law = self.laws.get(p.material[i] as usize, p.material[j] as usize);
                out.pairs.push(record(
                    p.id[i],
                    p.id[j],
                    0,
                    overlap,
                    p.position[i],
                    p.radius[i],
                    normal,
                    result.force,
                    law.friction,
                ));
            }
        }
        let walls = self.placed_walls();
        let results = &self.workspace.wall_results;
        for i in 0..p.len() {
            for e in lists.wall_start[i] as usize..lists.wall_start[i + 1] as usize {
                let Some(result) = results.get(e) else { continue };
                if result.force == Vec3::zeros() {
                    continue;
                }
                let (w, face) = (lists.wall_index[e] as usize, lists.wall_face[e]);
                let at = walls[w].evaluate_face(face, &p.position[i]);
                let normal = -at.gradient / at.gradient.norm();
                let overlap = p.radius[i] + at.value;
                let law = self.laws.wall(p.material[i] as usize, self.walls[w].material as usize);
                out.walls.push(record(
                    p.id[i],
                    w as u32,
                    face,
                    overlap,
                    p.position[i],
                    p.radius[i],
                    normal,
                    result.force,
                    law.friction,
                ));
            }
        }
        Ok(out)
    }
}
