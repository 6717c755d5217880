//! Building a simulation: every setting checked and named in its error, the time step chosen
//! from the shortest contact time, the memory the scene needs checked against the machine,
//! then the first neighbour lists and the initial forces.

use super::*;

impl Simulation {
    /// Validates the input, chooses the time step, builds the neighbour lists and evaluates
    /// the initial forces. The steps, in order: the settings on their own
    /// ([`SimulationConfig::validate`]), the memory the scene needs, the particles, the walls
    /// against the particles, the pair laws, the skin and the thread pool, the time step, the
    /// gas, the domain and its periodic axes, then the first lists and forces.
    pub fn new(input: &ParticleInput, config: SimulationConfig) -> Result<Self> {
        let mut sim = Self::assemble(input, config)?;
        let pool = sim.pool.clone();
        pool.install(|| sim.initialise())?;
        Ok(sim)
    }

    /// Everything [`Self::new`] does before the first lists and forces.
    pub(super) fn assemble(input: &ParticleInput, config: SimulationConfig) -> Result<Self> {
        let particles = Self::read_scene(input, &config)?;
        Self::assemble_part(particles, None, config)
    }

    /// The settings on their own, the memory the scene needs and its particles, checked.
    pub(super) fn read_scene(input: &ParticleInput, config: &SimulationConfig) -> Result<Particles> {
        config.validate()?;
        let gas_cells = config.gas.as_ref().map_or(0, |g| g.grid.cells.iter().product());
        crate::memory::require_fits(input.positions.len(), gas_cells)?;
        Particles::from_input(input, &config.materials)
    }

    /// A simulation of `particles` (its state) in the scene whose particles are `scene`'s —
    /// `particles` themselves in one process, the whole scene's on one rank of several, which may
    /// own none. Every check and every setting derived from particles (the walls' sampling, the
    /// skin, the shortest contact and the time step, the gas's cells, the domain, the runaway
    /// speed) is taken from the whole scene, so that every rank refuses alike and steps alike.
    pub(super) fn assemble_part(
        particles: Particles,
        scene: Option<&Particles>,
        config: SimulationConfig,
    ) -> Result<Self> {
        let whole = scene.unwrap_or(&particles);
        check_wall_sampling(&config.walls, whole)?;
        let contact: Vec<ContactParameters> = config.materials.iter().map(|m| m.contact).collect();
        let ratios: Vec<f64> = config.materials.iter().map(|m| m.coarse_grain).collect();
        let mut laws = PairTable::coarse_grained(&contact, &ratios);
        for (a, b, p) in &config.pair_laws {
            laws.set(*a, *b, p)?;
        }
        let skin = config.skin.unwrap_or(0.2 * whole.max_radius());
        let pool = thread_pool(config.threads)?;
        let (contact_time, critical, detail) = shortest_contact(whole, &config.walls, &laws);
        let time_step = match config.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::FractionOfContactTime(_) if !contact_time.is_finite() => {
                return Err(DemError::invalid(
                    "time_step",
                    "the scene has no contact to take t_c from (a single particle of its material and no walls)",
                    "a fixed time_step for such a scene",
                ));
            }
            TimeStep::FractionOfContactTime(f) => f * contact_time,
        };
        if time_step > critical {
            return Err(DemError::TimeStepTooLarge {
                dt: time_step,
                critical,
                contact_time,
                recommended: contact_time / 20.0,
                detail,
            });
        }
        let gas = match config.gas {
            None => None,
            Some(g) => Some(gas_coupling(g, &config.walls, whole, config.max_gas_step)?),
        };
        let (domain, periodicity) = domain_of(config.domain, config.periodic, gas.as_ref(), whole, skin)?;
        let placement = WallPlacement {
            now: config.walls.iter().map(|w| w.motion.pose(0.0)).collect(),
            any_moving: config.walls.iter().any(|w| !w.motion.is_static()),
            ..Default::default()
        };
        let runaway_speed = 0.5 * whole.radius.iter().cloned().fold(f64::INFINITY, f64::min) / time_step;
        let mut neighbors = NeighborList::new(skin);
        neighbors.set_periodicity(periodicity);
        let sim = Simulation {
            particles,
            neighbors,
            wall_loads: vec![WallLoad::default(); config.walls.len()],
            walls: config.walls,
            placement,
            laws,
            gravity: Vec3::from(config.gravity),
            time_step,
            contact_time,
            critical_time_step: critical,
            time: 0.0,
            steps: 0,
            max_initial_overlap: config.max_initial_overlap,
            runaway_speed,
            max_speed: 0.0,
            gas,
            workspace: Workspace {
                pairs: PairBuffers::default(),
                wall_results: Vec::new(),
                wall_loads: Vec::new(),
            },
            timers: StageTimers::default(),
            domain,
            lost: Vec::new(),
            pool,
            ranks: None,
        };
        Ok(sim)
    }

    pub(super) fn initialise(&mut self) -> Result<()> {
        self.rebuild_neighbors();
        let d = self.diagnostics_inner();
        if d.max_relative_overlap > self.max_initial_overlap {
            let (ids, what) = self.worst_overlap();
            return Err(DemError::invalid(
                "positions",
                format!(
                    "{what} overlap by {:.3} of the smaller radius at start (ids {ids})",
                    d.max_relative_overlap
                ),
                format!("overlaps <= max_initial_overlap = {}", self.max_initial_overlap),
            ));
        }
        self.workspace.pairs.inputs.fill(&self.particles);
        if self.gas.is_some() {
            self.start_gas();
            self.step_gas()?;
        }
        // The first evaluation sees the dashpot window of contacts about to begin, over the
        // first half step (the only one its forces kick).
        self.max_speed = self.particles.velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
        self.compute_pair_forces(true);
        self.compute_wall_forces(true);
        self.gather_forces(false, false).map(|_| ())
    }
}

impl SimulationConfig {
    /// Checks the settings on their own (before any particle is read), naming the field of
    /// each refusal: materials, gravity, walls, the initial overlap allowed, the skin, the
    /// thread count, the time step and the gas step.
    pub fn validate(&self) -> Result<()> {
        if self.materials.is_empty() {
            return Err(DemError::invalid("materials", "empty list", "at least one material"));
        }
        if self.materials.len() > u16::MAX as usize {
            return Err(DemError::invalid("materials", "too many", "< 65536 materials"));
        }
        for (k, m) in self.materials.iter().enumerate() {
            m.validate(&format!("materials[{k}]."))?;
        }
        require_finite3("gravity", self.gravity)?;
        for (k, w) in self.walls.iter().enumerate() {
            if w.material as usize >= self.materials.len() {
                return Err(DemError::invalid(
                    format!("walls[{k}].material"),
                    format!("got {}", w.material),
                    format!("0..{}", self.materials.len()),
                ));
            }
            w.validate(&format!("walls[{k}]"))?;
        }
        if self.walls.len() > u16::MAX as usize {
            return Err(DemError::invalid("walls", "too many", "< 65536 walls"));
        }
        let m = self.max_initial_overlap;
        if !(m.is_finite() && (0.0..=1.0).contains(&m)) {
            return Err(DemError::invalid(
                "max_initial_overlap",
                format!("got {m}"),
                "0 <= fraction <= 1",
            ));
        }
        if let Some(s) = self.skin {
            require_positive("skin", s)?;
        }
        if let Some(t) = self.threads {
            let most = crate::memory::max_threads();
            if t == 0 || t > most {
                return Err(DemError::invalid(
                    "threads",
                    format!("got {t}"),
                    format!("1 to {most} (4 per core, at least 64)"),
                ));
            }
        }
        match self.time_step {
            TimeStep::Fixed(dt) => require_positive("time_step", dt)?,
            TimeStep::FractionOfContactTime(f) => {
                if !(f.is_finite() && f > 0.0 && f <= 0.2) {
                    return Err(DemError::invalid(
                        "time_step_fraction",
                        format!("got {f}"),
                        "0 < fraction <= 0.2 of t_c",
                    ));
                }
            }
        }
        if self.gas.is_some() {
            require_positive("max_gas_step", self.max_gas_step)?;
        }
        Ok(())
    }
}

/// Refuses a sampled wall whose spacing is coarser than the smallest particle diameter.
fn check_wall_sampling(walls: &[Wall], particles: &Particles) -> Result<()> {
    let smallest_radius = particles.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    for (k, w) in walls.iter().enumerate() {
        if let Some(h) = w.shape.coarsest_sample_spacing() {
            if h > 2.0 * smallest_radius {
                return Err(DemError::invalid(
                    format!("walls[{k}].shape.spacing"),
                    format!(
                        "sampled SDF spacing {h:.3e} m is coarser than the smallest particle diameter {:.3e} m",
                        2.0 * smallest_radius
                    ),
                    "spacing <= the smallest particle diameter",
                ));
            }
        }
    }
    Ok(())
}

/// The simulation's thread pool: `threads` workers (checked by [`SimulationConfig::validate`]),
/// or rayon's default.
fn thread_pool(threads: Option<usize>) -> Result<std::sync::Arc<rayon::ThreadPool>> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t);
    }
    let pool = b
        .build()
        .map_err(|e| DemError::invalid("threads", e.to_string(), "a thread count the system allows"))?;
    Ok(std::sync::Arc::new(pool))
}

/// The gas of the scene coupled to `particles`: cells at least a particle radius wide, the
/// walls as its immersed boundary when it has one.
fn gas_coupling(g: GasConfig, walls: &[Wall], particles: &Particles, max_step: f64) -> Result<GasCoupling> {
    let r_max = particles.max_radius();
    if g.grid.spacing < r_max {
        return Err(DemError::invalid(
            "gas.cell_size",
            format!(
                "{:.3e} m is smaller than the largest particle radius {r_max:.3e} m",
                g.grid.spacing
            ),
            "cell size >= the particle radius (the cloud-in-cell void fraction needs cells at least a radius wide; 2 diameters or more recommended)",
        ));
    }
    let immersed = g.immersed_walls;
    let mut solver = GasSolver::new(g)?;
    if immersed {
        solver.set_walls(walls.to_vec());
    }
    Ok(GasCoupling {
        solver,
        held_force: Vec::new(),
        run_ids: Vec::new(),
        run_entry: Vec::new(),
        run_force: Vec::new(),
        interval: 1,
        since: 0,
        max_step,
    })
}

/// The particles' domain — the given one, else the gas box — and its periodic axes, checked:
/// every particle centre inside it.
fn domain_of(
    given: Option<Domain>,
    axes: [bool; 3],
    gas: Option<&GasCoupling>,
    particles: &Particles,
    skin: f64,
) -> Result<(Option<Domain>, Periodicity)> {
    let mut domain = given.or_else(|| {
        gas.map(|g| Domain {
            lower: g.solver.config.grid.origin,
            upper: g.solver.config.grid.upper(),
            periodic: [false; 3],
        })
    });
    let periodicity = periodicity(
        &axes,
        domain.as_ref(),
        gas.map(|g| &g.solver.config.grid),
        2.0 * particles.max_radius() + skin,
    )?;
    if let Some(d) = &mut domain {
        Domain::new(d.lower.into(), d.upper.into())?;
        d.periodic = axes;
        if let Some(slot) = (0..particles.len()).find(|&s| !d.contains(&particles.position[s])) {
            return Err(DemError::invalid(
                "positions",
                format!(
                    "particle {} at {:?} lies outside the domain {:?}..{:?}{}",
                    particles.id[slot],
                    particles.position[slot].as_slice(),
                    d.lower.as_slice(),
                    d.upper.as_slice(),
                    if given.is_none() { " (the gas box)" } else { "" }
                ),
                "every particle centre inside the domain",
            ));
        }
    }
    Ok((domain, periodicity))
}

/// The periodic axes `axes` of `domain`, checked: a periodic axis needs a domain at least three
/// neighbour cells (`min_cell` = 2 r_max + skin \[m\]) long, and with a gas a grid that is
/// periodic along it and spans the domain there.
fn periodicity(axes: &[bool; 3], domain: Option<&Domain>, grid: Option<&Grid>, min_cell: f64) -> Result<Periodicity> {
    if !axes.iter().any(|&a| a) {
        return Ok(Periodicity::default());
    }
    let Some(d) = domain else {
        return Err(DemError::invalid(
            "periodic",
            format!("{axes:?} without a domain"),
            "periodic axes of a domain (give one, or a gas whose box is the domain)",
        ));
    };
    let name = ["x", "y", "z"];
    for a in (0..3).filter(|&a| axes[a]) {
        let length = d.upper[a] - d.lower[a];
        if length < 3.0 * min_cell {
            return Err(DemError::invalid(
                "periodic",
                format!("the domain is {length} m long along {}", name[a]),
                format!(
                    "at least 3 (2 r_max + skin) = {} m along a periodic axis",
                    3.0 * min_cell
                ),
            ));
        }
        if let Some(g) = grid {
            if !g.periodic(a) || g.origin[a] != d.lower[a] || g.upper()[a] != d.upper[a] {
                return Err(DemError::invalid(
                    "periodic",
                    format!(
                        "particles periodic along {} but the gas is not, or spans another box",
                        name[a]
                    ),
                    "a gas periodic along the particles' periodic axes, over the same extent",
                ));
            }
        }
    }
    Ok(Periodicity {
        axes: *axes,
        lower: d.lower,
        length: d.upper - d.lower,
    })
}

/// The shortest contact time and the stability limit over every contact the scene can have:
/// each pair of particle materials at their smallest masses (a material with one particle has
/// no pair with itself), and each particle material against each wall material.
pub(super) fn shortest_contact(particles: &Particles, walls: &[Wall], laws: &PairTable) -> (f64, f64, String) {
    let mut lightest = vec![f64::INFINITY; laws.len()];
    let mut count = vec![0usize; laws.len()];
    for (m, &mat) in particles.mass.iter().zip(&particles.material) {
        lightest[mat as usize] = lightest[mat as usize].min(*m);
        count[mat as usize] += 1;
    }
    let mut best = (f64::INFINITY, f64::INFINITY, String::new());
    let mut consider = |law: &crate::dem::material::PairLaw, m_eff: f64, what: String| {
        let tc = law.contact_time(m_eff);
        let (crit, mode) = law.critical_time_step(m_eff);
        best.0 = best.0.min(tc);
        if crit < best.1 {
            best.1 = crit;
            best.2 = format!("{mode}, {what}, m* = {m_eff:.4e} kg");
        }
    };
    let used: Vec<usize> = (0..laws.len()).filter(|&a| lightest[a].is_finite()).collect();
    for &a in &used {
        for &b in &used {
            if a == b && count[a] < 2 {
                continue; // a lone particle of a material never touches its own kind
            }
            let m_eff = effective_mass(1.0 / lightest[a], 1.0 / lightest[b]);
            consider(laws.get(a, b), m_eff, format!("particle–particle materials {a}–{b}"));
        }
        for w in walls {
            consider(
                laws.wall(a, w.material as usize),
                lightest[a],
                format!("particle–wall materials {a}–{}", w.material),
            );
        }
    }
    best
}
