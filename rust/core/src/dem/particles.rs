//! Particle state as a structure of arrays (SoA), f64 throughout.
//!
//! Internal storage order changes at every neighbour-list rebuild (particles are sorted into
//! cell order for memory locality); `id` is the stable identity: the index the particle had
//! when the user passed it in.

use crate::dem::material::Material;
use crate::error::{require_finite3, DemError, Result};
use crate::lanes::Vec3;
use crate::state::{damaged, flat, State};

/// What a user gives to create particles (SI units; arrays of equal length).
#[derive(Debug, Clone, Default)]
pub struct ParticleInput {
    /// Centre positions \[m\].
    pub positions: Vec<[f64; 3]>,
    /// Translational velocities \[m/s\] (empty: zero).
    pub velocities: Vec<[f64; 3]>,
    /// Angular velocities \[rad/s\] (empty: zero).
    pub angular_velocities: Vec<[f64; 3]>,
    /// Radii \[m\].
    pub radii: Vec<f64>,
    /// Index into the material list per particle (empty: all 0).
    pub material_index: Vec<u16>,
    /// Particles held still (empty: none): a fixed particle keeps its position whatever the
    /// forces on it (its inverse mass and inertia are 0: an infinitely heavy particle, as a
    /// wall is), takes part in contacts and in the gas's void fraction and drag, and must
    /// start at rest. A porous plug, a rough wall of glued particles.
    pub fixed: Vec<bool>,
}

/// Particle state (what a checkpoint saves) plus per-particle constants.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Stable identity \[-\].
    pub id: Vec<u32>,
    /// Position x \[m\].
    pub position: Vec<Vec3>,
    /// Velocity v \[m/s\]; between the two half kicks of a step it holds v(t + Δt/2).
    pub velocity: Vec<Vec3>,
    /// Angular velocity ω \[rad/s\].
    pub angular_velocity: Vec<Vec3>,
    /// Total force F at the last force evaluation \[N\].
    pub force: Vec<Vec3>,
    /// Total torque T at the last force evaluation \[N m\].
    pub torque: Vec<Vec3>,
    /// Radius r \[m\].
    pub radius: Vec<f64>,
    /// Mass m = ρ 4/3 π r³ \[kg\].
    pub mass: Vec<f64>,
    /// 1/m \[1/kg\].
    pub inverse_mass: Vec<f64>,
    /// 1/I with I = 2/5 m r² \[1/(kg m²)\].
    pub inverse_inertia: Vec<f64>,
    /// Material index \[-\].
    pub material: Vec<u16>,
}

impl Particles {
    /// Writes the particles, in their slot order, into a checkpoint's state.
    pub fn save(&self, s: &mut State) {
        s.put_int("particle_id", self.id.iter().map(|&i| i as u64).collect());
        s.put_int("particle_material", self.material.iter().map(|&i| i as u64).collect());
        s.put("particle_position", flat(&self.position));
        s.put("particle_velocity", flat(&self.velocity));
        s.put("particle_angular_velocity", flat(&self.angular_velocity));
        s.put("particle_force", flat(&self.force));
        s.put("particle_torque", flat(&self.torque));
        s.put("particle_radius", self.radius.clone());
        s.put("particle_mass", self.mass.clone());
        s.put("particle_inverse_mass", self.inverse_mass.clone());
        s.put("particle_inverse_inertia", self.inverse_inertia.clone());
    }

    /// The particles of a checkpoint's state, checked: between 1 and `n_scene` of them (the
    /// rest left the domain), each id of the scene once, every array of their count.
    pub fn read_state(state: &State, n_scene: usize) -> Result<Self> {
        let n = state.integer("particle_id", None)?.len();
        if n == 0 || n > n_scene {
            return Err(DemError::invalid(
                "checkpoint",
                format!("{n} particles where this scene has {n_scene}"),
                "a checkpoint of this scene (1 to the scene's count of particles)",
            ));
        }
        let id = state.small("particle_id", Some(n), n_scene as u64 - 1)?;
        let mut seen = vec![false; n_scene];
        for &i in &id {
            if std::mem::replace(&mut seen[i as usize], true) {
                return Err(damaged("particle_id", format!("id {i} twice")));
            }
        }
        let material = state.small("particle_material", Some(n), u16::MAX as u64)?;
        let vectors = |name: &str| state.vectors(name, Some(n));
        let reals = |name: &str| state.real(name, Some(n)).map(<[f64]>::to_vec);
        Ok(Particles {
            id,
            material: material.iter().map(|&m| m as u16).collect(),
            position: vectors("particle_position")?,
            velocity: vectors("particle_velocity")?,
            angular_velocity: vectors("particle_angular_velocity")?,
            force: vectors("particle_force")?,
            torque: vectors("particle_torque")?,
            radius: reals("particle_radius")?,
            mass: reals("particle_mass")?,
            inverse_mass: reals("particle_inverse_mass")?,
            inverse_inertia: reals("particle_inverse_inertia")?,
        })
    }

    /// Validates `input` against the material list and builds the state.
    pub fn from_input(input: &ParticleInput, materials: &[Material]) -> Result<Self> {
        let n = input.positions.len();
        if n == 0 {
            return Err(DemError::invalid("positions", "no particles", "at least one particle"));
        }
        if n > u32::MAX as usize {
            return Err(DemError::invalid(
                "positions",
                format!("{n} particles"),
                "< 2^32 particles",
            ));
        }
        let check_len = |field: &str, len: usize, optional: bool| -> Result<()> {
            if len == n || (optional && len == 0) {
                Ok(())
            } else {
                Err(DemError::invalid(
                    field,
                    format!("length {len}"),
                    format!("length {n} (the number of positions)"),
                ))
            }
        };
        check_len("radii", input.radii.len(), false)?;
        check_len("velocities", input.velocities.len(), true)?;
        check_len("angular_velocities", input.angular_velocities.len(), true)?;
        check_len("material_index", input.material_index.len(), true)?;
        check_len("fixed", input.fixed.len(), true)?;

        let mut p = Particles::default();
        for i in 0..n {
            require_finite3(&format!("positions[{i}]"), input.positions[i])?;
            let r = input.radii[i];
            if !(r.is_finite() && r > 0.0) {
                return Err(DemError::invalid(
                    format!("radii[{i}]"),
                    format!("got {r}"),
                    "finite and > 0",
                ));
            }
            let v = input.velocities.get(i).copied().unwrap_or([0.0; 3]);
            require_finite3(&format!("velocities[{i}]"), v)?;
            let w = input.angular_velocities.get(i).copied().unwrap_or([0.0; 3]);
            require_finite3(&format!("angular_velocities[{i}]"), w)?;
            let mi = input.material_index.get(i).copied().unwrap_or(0);
            let Some(material) = materials.get(mi as usize) else {
                return Err(DemError::invalid(
                    format!("material_index[{i}]"),
                    format!("got {mi}"),
                    format!("0..{}", materials.len()),
                ));
            };
            let mass = material.density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
            let fixed = input.fixed.get(i).copied().unwrap_or(false);
            if fixed && (v != [0.0; 3] || w != [0.0; 3]) {
                return Err(DemError::invalid(
                    format!("velocities[{i}]"),
                    format!("particle {i} is fixed but moves ({v:?} m/s, {w:?} rad/s)"),
                    "a fixed particle at rest (zero velocity and angular velocity)",
                ));
            }
            p.id.push(i as u32);
            p.position.push(Vec3::from(input.positions[i]));
            p.velocity.push(Vec3::from(v));
            p.angular_velocity.push(Vec3::from(w));
            p.force.push(Vec3::zeros());
            p.torque.push(Vec3::zeros());
            p.radius.push(r);
            p.mass.push(mass);
            // A fixed particle: infinitely heavy (its mass still weighs in the energies' m g z
            // and in the output).
            p.inverse_mass.push(if fixed { 0.0 } else { 1.0 / mass });
            p.inverse_inertia
                .push(if fixed { 0.0 } else { 1.0 / (0.4 * mass * r * r) });
            p.material.push(mi);
        }
        Ok(p)
    }

    /// Whether the particle in slot `i` is held still (inverse mass 0).
    pub fn is_fixed(&self, i: usize) -> bool {
        self.inverse_mass[i] == 0.0
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there is no particle.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Reorders every array so that new slot `k` holds old slot `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy + Send + Sync>(values: &mut Vec<T>, order: &[u32]) {
            let permuted: Vec<T> = order.iter().map(|&o| values[o as usize]).collect();
            *values = permuted;
        }
        apply(&mut self.id, order);
        apply(&mut self.position, order);
        apply(&mut self.velocity, order);
        apply(&mut self.angular_velocity, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inverse_mass, order);
        apply(&mut self.inverse_inertia, order);
        apply(&mut self.material, order);
    }

    /// The slots in ascending order of stable id (ids have gaps once particles have left
    /// the domain): `slots_by_id()[k]` is the slot of the k-th smallest id.
    pub fn slots_by_id(&self) -> Vec<usize> {
        let span = self.id.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
        let mut slot_of_id = vec![usize::MAX; span];
        for (slot, &id) in self.id.iter().enumerate() {
            slot_of_id[id as usize] = slot;
        }
        slot_of_id.retain(|&s| s != usize::MAX);
        slot_of_id
    }

    /// The ids in ascending order.
    pub fn ids_ascending(&self) -> Vec<u32> {
        self.slots_by_id().iter().map(|&s| self.id[s]).collect()
    }

    /// Values of `field` in ascending order of stable id (`out[k] = field[slots_by_id()[k]]`;
    /// while no particle has left, `out[id] = field[slot]`).
    pub fn by_id<T: Copy>(&self, field: &[T]) -> Vec<T> {
        self.slots_by_id().iter().map(|&s| field[s]).collect()
    }

    /// Lower and upper corners of the particle centres' bounding box \[m\].
    pub fn bounding_box(&self) -> (Vec3, Vec3) {
        self.position.iter().fold(
            (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), x| (lo.inf(x), hi.sup(x)),
        )
    }

    /// Largest radius \[m\].
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }
}
