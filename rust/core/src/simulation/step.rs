//! The time step: [`Simulation::advance`] lists the stages of one step in the order they run
//! (ARCHITECTURE.md); each stage below calls its kernel in [`crate::dem`], [`crate::walls`] or
//! [`crate::gas`] and is timed.

use super::*;
use crate::parallel::GasRanks;

impl Simulation {
    /// One gas step over the next `interval` DEM steps, with the particles as they are now
    /// (explicit on the particle side), and the choice of the interval after it. Over ranks
    /// every rank spreads its own particles to the cells, the cell sums are added over the
    /// ranks, and every rank steps the whole grid alike (the same bits on every rank,
    /// docs/parallel.md §4) and gives its own particles their forces.
    pub(super) fn step_gas(&mut self) -> Result<()> {
        let dt = self.time_step;
        if self.gas.is_none() {
            return Ok(());
        }
        let contacts = self
            .neighbors
            .contact_counts(&self.particles.position, &self.particles.radius);
        let own = self
            .ranks
            .is_some()
            .then(|| self.own_particles_for_gas(Some(&contacts)));
        let steps = self.steps;
        let gas = self.gas.as_mut().expect("a gas");
        let stable = gas.solver.stable_time_step().min(gas.max_step);
        gas.interval = ((stable / dt).floor() as u64).max(1);
        let gas_dt = gas.interval as f64 * dt;
        let stepped = match (&own, &mut self.ranks) {
            (Some(own), Some(layer)) => {
                let mut forces = vec![Vec3::zeros(); own.slots.len()];
                let sums = GasRanks::new(layer.comm.as_ref());
                let stepped = (gas.solver).step_with(&own.view(self.laws.coarse_grain()), gas_dt, &mut forces, &sums);
                layer.bytes_sent += sums.bytes_sent.get();
                gas.held_force.clear();
                gas.held_force.resize(self.particles.len(), Vec3::zeros());
                for (&s, f) in own.slots.iter().zip(forces) {
                    gas.held_force[s] = f;
                }
                stepped
            }
            _ => {
                let view = ParticleView {
                    positions: &self.particles.position,
                    velocities: &self.particles.velocity,
                    radii: &self.particles.radius,
                    contacts: &contacts,
                    material: &self.particles.material,
                    coarse_grain: self.laws.coarse_grain(),
                };
                gas.held_force.resize(view.positions.len(), Vec3::zeros());
                gas.solver.step(&view, gas_dt, &mut gas.held_force)
            }
        };
        stepped.map_err(|e| match e {
            DemError::Unstable { stage, detail, .. } => DemError::Unstable {
                step: steps + 1,
                stage,
                detail,
            },
            other => other,
        })?;
        gas.since = 0;
        if own.is_some() {
            self.gas_forces_of_run();
        }
        Ok(())
    }

    /// The gas's starting void fraction from the particles (over ranks, every rank's own summed
    /// over the ranks).
    pub(super) fn start_gas(&mut self) {
        let own = self.ranks.is_some().then(|| self.own_particles_for_gas(None));
        let Some(gas) = &mut self.gas else { return };
        match (&own, &mut self.ranks) {
            (Some(own), Some(layer)) => {
                let sums = GasRanks::new(layer.comm.as_ref());
                gas.solver.start_with(&own.view(self.laws.coarse_grain()), &sums);
                layer.bytes_sent += sums.bytes_sent.get();
            }
            _ => gas.solver.start(&ParticleView {
                positions: &self.particles.position,
                velocities: &self.particles.velocity,
                radii: &self.particles.radius,
                contacts: &[],
                material: &self.particles.material,
                coarse_grain: self.laws.coarse_grain(),
            }),
        }
    }

    /// Advances one time step Δt. The stages, in order:
    ///
    /// 1. half kick and drift (velocity Verlet), predicting v*(t+Δt); moving walls placed at
    ///    t+Δt;
    /// 2. neighbour rebuild with spatial re-sort, when the skin is used up (by the particles,
    ///    or by a particle and a wall moving towards each other), or without the particles
    ///    that have left the domain (removed and recorded, see [`crate::simulation::domain`]);
    /// 3. particle–particle contact forces;
    /// 4. particle–wall contact forces and the loads on the walls (walls only);
    /// 5. gather with gravity, then the second half kick;
    /// 6. a gas step, when one is due (scenes with gas only).
    ///
    /// Within [`Self::step_n`], stage 5 of a step and stage 1 of the next are one sweep over
    /// the particles (the same bits, see [`gather_and_kick`]), except where a gas step comes
    /// between them.
    pub fn step(&mut self) -> Result<()> {
        self.advance(None, false)?;
        self.raise_held_errors()
    }

    /// Advances `n` steps on this simulation's thread pool.
    pub fn step_n(&mut self, n: u64) -> Result<()> {
        self.step_n_checked(n, Duration::MAX, || true).map(|_| ())
    }

    /// Advances up to `n` steps as [`Self::step_n`], in batches of about `check_interval` of
    /// wall time; before each batch after the first, on the calling thread, `go_on` says
    /// whether to continue (a caller's Ctrl-C test). The steps stay fused across batches; when
    /// `go_on` answers false, the batch under way ends on a whole step (the state as after
    /// `step_n`) and the run stops. Returns the number of steps taken.
    pub fn step_n_checked(&mut self, n: u64, check_interval: Duration, mut go_on: impl FnMut() -> bool) -> Result<u64> {
        let pool = self.pool.clone();
        let (mut done, mut batch, mut drifted) = (0, 1, None);
        while done < n {
            let this = batch.min(n - done);
            // Asked before the batch: whether its last step may take the next one's drift.
            // Every rank asks its caller and all go on only if all do (one batch size too):
            // the ranks take the same steps.
            let more = self.all_ranks_agree(done + this < n && go_on());
            let start = Instant::now();
            drifted = pool.install(|| {
                let mut d = drifted;
                for k in 0..this {
                    d = self.advance(d, k + 1 < this || more)?;
                }
                Ok::<_, DemError>(d)
            })?;
            done += this;
            self.raise_held_errors()?;
            if !more {
                break;
            }
            let per_step = self.largest_over_ranks(start.elapsed().as_secs_f64() / this as f64);
            batch = ((check_interval.as_secs_f64() / per_step.max(1e-9)) as u64).clamp(1, 1 << 20);
        }
        Ok(done)
    }

    /// One step (see [`Self::step`]). `drifted`: the bounds of this step's first half kick
    /// and drift when the previous step has taken them already. `more`: another step follows
    /// at once, so that this step may take that one's first half kick and drift with its
    /// gather (unless a gas step comes between); their bounds are then returned.
    fn advance(&mut self, drifted: Option<DriftBounds>, more: bool) -> Result<Option<DriftBounds>> {
        let bounds = match drifted {
            Some(bounds) => bounds,
            None => self.timed(Stage::KickDrift, Self::kick_and_drift),
        };
        let bounds = if self.ranks.is_some() {
            self.exchange_after_drift(bounds)
        } else {
            bounds
        };
        if let Some(e) = self.take_held_error() {
            return Err(e);
        }
        if let Some(slot) = bounds.first_non_finite {
            return Err(self.unstable(slot, "kick and drift"));
        }
        if bounds.remote_non_finite {
            return Err(DemError::Unstable {
                step: self.steps + 1,
                stage: "kick and drift",
                detail: "another rank found a non-finite value (its error names the particle)".into(),
            });
        }
        self.max_speed = bounds.max_speed_squared.sqrt();
        if self.max_speed > self.runaway_speed {
            return Err(self.runaway());
        }
        let wall_travel = self.place_walls((self.steps + 1) as f64 * self.time_step);
        let particle_travel = bounds.max_displacement_squared.sqrt();
        if self
            .domain
            .is_some_and(|d| !d.contains_box(&bounds.lower, &bounds.upper))
        {
            self.timed(Stage::Neighbors, Self::remove_particles_outside_domain)?;
        } else if self.neighbors.needs_rebuild(bounds.max_displacement_squared)
            || particle_travel + wall_travel > self.neighbors.skin()
        {
            self.timed(Stage::Neighbors, Self::rebuild_neighbors);
        }
        self.timed(Stage::PairForces, |s| s.compute_pair_forces(false));
        if !self.walls.is_empty() {
            self.timed(Stage::WallContacts, |s| s.compute_wall_forces(false));
        }
        let gas_due = self.gas.as_ref().is_some_and(|g| g.since + 1 >= g.interval);
        let next = self.timed(Stage::GatherKick, |s| s.gather_forces(true, more && !gas_due))?;
        self.steps += 1;
        self.time = self.steps as f64 * self.time_step;
        if let Some(gas) = &mut self.gas {
            gas.since += 1;
            if gas.since >= gas.interval {
                self.timed(Stage::Gas, Self::step_gas)?;
            }
        }
        Ok(next)
    }

    /// Number of steps from the current time to reach `end_time` \[s\] (rounded to the
    /// nearest step, so that runs to a time land on the same step grid).
    pub fn steps_until(&self, end_time: f64) -> u64 {
        let target = (end_time / self.time_step).round();
        if target <= self.steps as f64 {
            0
        } else {
            target as u64 - self.steps
        }
    }

    fn timed<T>(&mut self, stage: Stage, f: impl FnOnce(&mut Self) -> T) -> T {
        let start = Instant::now();
        let out = f(self);
        self.timers.elapsed[stage as usize] += start.elapsed();
        out
    }

    fn kick_and_drift(&mut self) -> DriftBounds {
        let p = &mut self.particles;
        kick_and_drift(
            KickDrift {
                position: &mut p.position,
                velocity: &mut p.velocity,
                angular_velocity: &mut p.angular_velocity,
                force: &p.force,
                torque: &p.torque,
                inverse_mass: &p.inverse_mass,
                inverse_inertia: &p.inverse_inertia,
                position_at_build: &self.neighbors.position_at_build,
                radius: &p.radius,
                contact_rows: &mut self.workspace.pairs.inputs,
            },
            self.time_step,
        )
    }

    /// Places the moving walls at time `t` \[s\]; returns the largest distance a wall surface
    /// has moved since the last neighbour build \[m\] (0 when no wall moves).
    fn place_walls(&mut self, t: f64) -> f64 {
        if !self.placement.any_moving {
            return 0.0;
        }
        let pl = &mut self.placement;
        let mut travel: f64 = 0.0;
        for (k, w) in self.walls.iter().enumerate() {
            if w.motion.is_static() {
                continue;
            }
            let pose = w.motion.pose(t);
            if let Some(b) = pl.at_build.get(k) {
                let turned = (pose.rotation * b.rotation.inverse()).angle();
                travel = travel.max((pose.translation - b.translation).norm() + turned * pl.extent_at_build[k]);
            }
            pl.now[k] = pose;
        }
        travel
    }

    /// The walls at their current poses.
    pub(crate) fn placed_walls(&self) -> Vec<PlacedWall<'_>> {
        place(&self.walls, &self.placement.now)
    }

    /// Removes the particles whose centre has left the domain (recording each, see
    /// [`crate::simulation::domain`]) and rebuilds the lists without them.
    fn remove_particles_outside_domain(&mut self) -> Result<()> {
        let Some(domain) = self.domain else { return Ok(()) };
        let p = &self.particles;
        let (kept, gone): (Vec<u32>, Vec<u32>) =
            (0..p.len() as u32).partition(|&s| domain.contains(&p.position[s as usize]));
        // A ghost past the domain is its owner's to record.
        let gone: Vec<u32> = gone.into_iter().filter(|&s| !self.is_ghost(s as usize)).collect();
        if kept.is_empty() && self.ranks.is_none() {
            return Err(DemError::Unstable {
                step: self.steps + 1,
                stage: "kick and drift",
                detail: format!(
                    "every particle has left the domain {:?}..{:?}",
                    domain.lower.as_slice(),
                    domain.upper.as_slice()
                ),
            });
        }
        let time = (self.steps + 1) as f64 * self.time_step;
        for s in gone.into_iter().map(|s| s as usize) {
            self.lost.push(LostParticle {
                id: p.id[s],
                step: self.steps + 1,
                time,
                position: p.position[s],
                velocity: self.workspace.pairs.inputs.velocity_of(s),
                mass: p.mass[s],
            });
        }
        self.rebuild_neighbors_keeping(Some(&kept));
        Ok(())
    }

    pub(super) fn rebuild_neighbors(&mut self) {
        self.rebuild_neighbors_keeping(None);
    }

    /// Re-sorts the particles into cell order and rebuilds the lists; with `kept` (slots in
    /// ascending order), only those particles remain.
    fn rebuild_neighbors_keeping(&mut self, kept: Option<&[u32]>) {
        if self.ranks.is_some() {
            self.rebuild_on_ranks(kept);
            self.held_force_from_run();
            self.after_build();
            return;
        }
        let periodic = self.neighbors.periodicity;
        if periodic.any() {
            let rows = &mut self.workspace.pairs.inputs;
            let p = &mut self.particles;
            for (i, x) in p.position.iter_mut().enumerate() {
                if periodic.wrap(x) {
                    rows.set_position(i, *x, p.radius[i]);
                }
            }
        }
        let r_max = self.particles.max_radius();
        let order = match kept {
            None => self.neighbors.spatial_order(&self.particles.position, r_max),
            Some(kept) => {
                let x: Vec<Vec3> = kept.iter().map(|&s| self.particles.position[s as usize]).collect();
                let sub = self.neighbors.spatial_order(&x, r_max);
                sub.iter().map(|&k| kept[k as usize]).collect()
            }
        };
        self.particles.permute(&order);
        self.workspace.pairs.inputs.permute(&order);
        if let Some(gas) = self.gas.as_mut().filter(|g| !g.held_force.is_empty()) {
            permute(&mut gas.held_force, &order);
        }
        let placed = place(&self.walls, &self.placement.now);
        self.neighbors.build(&self.particles, &placed, &order);
        self.after_build();
    }

    /// After a list build: the walls' placement at it, and the pairs' dashpots. A moving wall's
    /// extent (how far a turn of it sweeps the particles' reach) is taken from the box of every
    /// rank's particles, so that all ranks see the same wall travel and rebuild at the same
    /// steps (a rank may hold no particle); with no particle anywhere it is 0.
    fn after_build(&mut self) {
        if self.placement.any_moving {
            let (mut lo, mut hi) = self.particles.bounding_box();
            let mut r_max = self.particles.max_radius();
            if let Some(layer) = &self.ranks {
                let local = [-lo.x, -lo.y, -lo.z, hi.x, hi.y, hi.z, r_max];
                let all = crate::parallel::comm::all_max_f64(layer.comm.as_ref(), &local);
                lo = -Vec3::new(all[0], all[1], all[2]);
                hi = Vec3::new(all[3], all[4], all[5]);
                r_max = all[6];
            }
            let reach = r_max + self.neighbors.skin();
            let occupied = (0..3).all(|a| lo[a] <= hi[a]);
            let pl = &mut self.placement;
            pl.at_build = pl.now.clone();
            pl.extent_at_build = pl
                .now
                .iter()
                .map(|pose| {
                    if !occupied {
                        return 0.0;
                    }
                    let far = (0..3).map(|a| {
                        (lo[a] - reach - pose.translation[a])
                            .abs()
                            .max((hi[a] + reach - pose.translation[a]).abs())
                    });
                    far.map(|c| c * c).sum::<f64>().sqrt()
                })
                .collect();
        }
        pair_damping(&self.particles, &self.neighbors, &self.laws, &mut self.workspace.pairs);
    }

    /// The pair stage; `at_start`: the evaluation at t = 0 (see [`pair_forces`]).
    pub(crate) fn compute_pair_forces(&mut self, at_start: bool) {
        pair_forces(
            &self.particles,
            &mut self.neighbors,
            &self.laws,
            self.time_step,
            self.max_speed,
            at_start,
            &mut self.workspace.pairs,
        );
    }

    /// The wall stage; `at_start` as for [`Simulation::compute_pair_forces`].
    pub(super) fn compute_wall_forces(&mut self, at_start: bool) {
        let placed = place(&self.walls, &self.placement.now);
        wall_forces(
            &self.particles,
            &mut self.neighbors,
            WallInputs {
                predicted: &self.workspace.pairs.inputs,
                walls: &placed,
                laws: &self.laws,
                time_step: self.time_step,
                max_speed: self.max_speed,
                at_start,
            },
            &mut self.workspace.wall_results,
            &mut self.workspace.wall_loads,
            &mut self.wall_loads,
        );
    }

    /// The gather and second half kick (when `kick`); with `then_drift`, also the next
    /// step's first half kick and drift, whose bounds are returned.
    pub(super) fn gather_forces(&mut self, kick: bool, then_drift: bool) -> Result<Option<DriftBounds>> {
        let pairs = &mut self.workspace.pairs;
        let (bad, next) = gather_and_kick(
            &mut self.particles,
            &self.neighbors,
            GatherInputs {
                results: &pairs.results,
                sums: &pairs.sums,
                wall_results: &self.workspace.wall_results,
                external: self.gas.as_ref().map(|g| &g.held_force[..]).filter(|f| !f.is_empty()),
                gravity: self.gravity,
                time_step: self.time_step,
                kick,
            },
            NextDrift {
                take: then_drift,
                position_at_build: &self.neighbors.position_at_build,
                contact_rows: &mut pairs.inputs,
            },
        );
        match bad {
            None => Ok(next),
            Some(slot) => {
                let e = self.unstable(slot, "contact forces and kick");
                self.hold_for_ranks(e).map(|()| next)
            }
        }
    }

    /// The error of a run whose fastest particle crosses more than half the smallest radius
    /// in a step (energy running away: contacts are no longer resolved).
    fn runaway(&self) -> DemError {
        let rows = &self.workspace.pairs.inputs;
        let speed2 = |i: usize| rows.velocity_of(i).norm_squared();
        let slot = (0..rows.velocity.len())
            .max_by(|&a, &b| speed2(a).total_cmp(&speed2(b)))
            .unwrap_or(0);
        let v = |i: usize| rows.velocity_of(i);
        let p = &self.particles;
        DemError::Unstable {
            step: self.steps + 1,
            stage: "kick and drift",
            detail: format!(
                "particle id {}: runaway speed {:.3e} m/s crosses {:.2} of the smallest radius per step (limit 0.5; kinetic energy running away, or a time step far too large for the speeds); position {:?}",
                p.id[slot],
                v(slot).norm(),
                v(slot).norm() / (2.0 * self.runaway_speed),
                p.position[slot].as_slice(),
            ),
        }
    }

    fn unstable(&self, slot: usize, stage: &'static str) -> DemError {
        let p = &self.particles;
        DemError::Unstable {
            step: self.steps + 1,
            stage,
            detail: format!(
                "particle id {}: non-finite value; position {:?}, velocity {:?}, angular velocity {:?}, force {:?}",
                p.id[slot],
                p.position[slot].as_slice(),
                p.velocity[slot].as_slice(),
                p.angular_velocity[slot].as_slice(),
                p.force[slot].as_slice(),
            ),
        }
    }
}

/// Each wall at its pose.
pub(super) fn place<'a>(walls: &'a [Wall], poses: &[Pose]) -> Vec<PlacedWall<'a>> {
    walls.iter().zip(poses).map(|(w, p)| PlacedWall::new(w, *p)).collect()
}

fn permute(values: &mut Vec<Vec3>, order: &[u32]) {
    let permuted: Vec<Vec3> = order.iter().map(|&o| values[o as usize]).collect();
    *values = permuted;
}
