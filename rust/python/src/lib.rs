//! The PyO3 binding of demcfd-core, built by maturin into `demcfd._core`.
//!
//! Only wrapping lives here: arrays in and out, the exceptions (defined in [`errors`] and
//! re-exported by `demcfd.errors`), the GIL
//! released for long calls with Ctrl-C checked between chunks of steps. Users reach this
//! module through the documented Python classes of the `demcfd` package.

use demcfd_core::simulation::diagnostics::Diagnostics;
use demcfd_core::{
    ContactParameters, Domain, LostParticle, Material, ParticleInput, Simulation, SimulationConfig, Stage, TimeStep,
    Vec3,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::Duration;

mod errors;
mod gas;
mod ranks;
mod settings;
mod shapes;

use errors::{invalid, Result};

/// Reads an (N, 3) float64 array; `expected_rows` checks N when given.
fn vectors(field: &str, value: &Bound<'_, PyAny>, expected_rows: Option<usize>) -> Result<Vec<[f64; 3]>> {
    let array: PyReadonlyArray2<'_, f64> = value.extract().map_err(|_| {
        invalid(
            field,
            "not a 2-D float64 array".into(),
            "a float64 array of shape (N, 3)",
        )
    })?;
    let shape = array.shape();
    if shape[1] != 3 || expected_rows.is_some_and(|n| n != shape[0]) {
        let rows = expected_rows.map_or("N".to_string(), |n| n.to_string());
        return Err(invalid(
            field,
            format!("shape {shape:?}"),
            &format!("shape ({rows}, 3)"),
        ));
    }
    let view = array.as_array();
    Ok(view.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

fn scalars(field: &str, value: &Bound<'_, PyAny>, expected: usize) -> Result<Vec<f64>> {
    let array: PyReadonlyArray1<'_, f64> = value
        .extract()
        .map_err(|_| invalid(field, "not a 1-D float64 array".into(), "a float64 array of shape (N,)"))?;
    if array.len() != expected {
        return Err(invalid(
            field,
            format!("length {}", array.len()),
            &format!("length {expected}"),
        ));
    }
    Ok(array.as_array().iter().copied().collect())
}

/// `field` (one vector per slot) of every particle of the run, by stable id (over ranks: a
/// collective, the same array on every rank).
fn vectors_by_id<'py>(py: Python<'py>, sim: &Simulation, field: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    let by_id = sim.vectors_of_run(field);
    let flat: Vec<f64> = by_id.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    Array2::from_shape_vec((by_id.len(), 3), flat)
        .expect("shape")
        .into_pyarray(py)
}

/// A DEM system in the Rust core. Build it through `demcfd.Simulation`.
#[pyclass(name = "DemSystem", module = "demcfd._core")]
struct PyDemSystem {
    sim: Simulation,
}

/// A material from its Python settings, `demcfd.simulation._material_settings`: `density`,
/// `stiffness`, `restitution`, `friction`, `tangential_stiffness_ratio`,
/// `tangential_damping_ratio`, each by name, and optionally `coarse_grain` (default 1).
fn material(spec: &Bound<'_, PyAny>, owner: &str) -> Result<Material> {
    let m = settings::settings(spec, owner, "a material description")?;
    let value = |key: &str| settings::setting::<f64>(m, owner, key);
    let coarse_grain = match m.contains("coarse_grain")? {
        true => value("coarse_grain")?,
        false => 1.0,
    };
    Ok(Material {
        coarse_grain,
        density: value("density")?,
        contact: ContactParameters {
            stiffness: value("stiffness")?,
            restitution: value("restitution")?,
            friction: value("friction")?,
            tangential_stiffness_ratio: value("tangential_stiffness_ratio")?,
            tangential_damping_ratio: value("tangential_damping_ratio")?,
        },
    })
}

/// Checks a material's settings (a dict by name) as the engine will ([`Material::validate`]):
/// the range checks of `demcfd.Material` and `demcfd.ContactLaw`, made when one is
/// constructed, are the engine's, named `name.key`.
#[pyfunction]
fn check_material(spec: &Bound<'_, PyAny>, name: &str) -> Result<()> {
    Ok(material(spec, name)?.validate(&format!("{name}."))?)
}

#[pymethods]
impl PyDemSystem {
    #[new]
    #[pyo3(signature = (
        positions, radii, materials, *, velocities=None, angular_velocities=None, material_index=None,
        pair_laws=Vec::new(), walls=Vec::new(), gravity=[0.0, 0.0, -9.81], time_step=None,
        time_step_fraction=0.05, skin=None, max_initial_overlap=0.05, threads=None, gas=None,
        max_gas_step=1e-4, domain=None, periodic=[false, false, false], fixed=None,
        over_ranks=false, rank_grain=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        positions: &Bound<'_, PyAny>,
        radii: &Bound<'_, PyAny>,
        materials: Vec<Bound<'_, PyAny>>,
        velocities: Option<&Bound<'_, PyAny>>,
        angular_velocities: Option<&Bound<'_, PyAny>>,
        material_index: Option<Vec<u16>>,
        pair_laws: Vec<(usize, usize, Bound<'_, PyAny>)>,
        walls: Vec<Bound<'_, PyAny>>,
        gravity: [f64; 3],
        time_step: Option<f64>,
        time_step_fraction: f64,
        skin: Option<f64>,
        max_initial_overlap: f64,
        threads: Option<usize>,
        gas: Option<&Bound<'_, PyAny>>,
        max_gas_step: f64,
        domain: Option<([f64; 3], [f64; 3])>,
        periodic: [bool; 3],
        fixed: Option<Vec<bool>>,
        over_ranks: bool,
        rank_grain: Option<f64>,
    ) -> Result<Self> {
        let positions = vectors("positions", positions, None)?;
        let n = positions.len();
        let input = ParticleInput {
            radii: scalars("radii", radii, n)?,
            velocities: velocities
                .map(|v| vectors("velocities", v, Some(n)))
                .transpose()?
                .unwrap_or_default(),
            angular_velocities: angular_velocities
                .map(|v| vectors("angular_velocities", v, Some(n)))
                .transpose()?
                .unwrap_or_default(),
            material_index: material_index.unwrap_or_default(),
            fixed: fixed.unwrap_or_default(),
            positions,
        };
        let walls = (walls.iter().enumerate())
            .map(|(k, wall)| shapes::wall_from_py(wall, &format!("walls[{k}]")))
            .collect::<Result<Vec<_>>>()?;
        let config = SimulationConfig {
            materials: (materials.iter().enumerate())
                .map(|(k, m)| material(m, &format!("materials[{k}]")))
                .collect::<Result<Vec<_>>>()?,
            pair_laws: (pair_laws.iter().enumerate())
                .map(|(k, (a, b, m))| Ok((*a, *b, material(m, &format!("pair_laws[{k}]"))?.contact)))
                .collect::<Result<Vec<_>>>()?,
            walls,
            gravity,
            time_step: match time_step {
                Some(dt) => TimeStep::Fixed(dt),
                None => TimeStep::FractionOfContactTime(time_step_fraction),
            },
            skin,
            max_initial_overlap,
            threads,
            gas: gas.map(gas::gas_from_py).transpose()?,
            max_gas_step,
            domain: domain.map(|(lower, upper)| Domain::new(lower, upper)).transpose()?,
            periodic,
        };
        let sim = if over_ranks {
            // Cuts between ranks on multiples of a particle diameter unless told.
            let largest = input.radii.iter().copied().fold(0.0, f64::max);
            let grain = rank_grain.unwrap_or(2.0 * largest);
            if !(grain.is_finite() && grain > 0.0) {
                return Err(invalid("rank_grain", format!("{grain}"), "a length > 0 [m]"));
            }
            Simulation::new_rank(&input, config, ranks::communicator()?, grain)?
        } else {
            Simulation::new(&input, config)?
        };
        Ok(PyDemSystem { sim })
    }

    /// Advances `steps` time steps with the GIL released, checking for Ctrl-C about every
    /// 0.1 s; an interrupt stops at a step boundary and raises KeyboardInterrupt.
    fn step(&mut self, py: Python<'_>, steps: u64) -> Result<()> {
        let sim = &mut self.sim;
        let mut interrupt = None;
        let go_on = || match Python::attach(|py| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                interrupt = Some(e);
                false
            }
        };
        py.detach(|| sim.step_n_checked(steps, Duration::from_millis(100), go_on))?;
        match interrupt {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    }

    /// Number of steps from now to `end_time` \[s\] on the step grid.
    fn steps_until(&self, end_time: f64) -> u64 {
        self.sim.steps_until(end_time)
    }

    /// Positions by particle id, shape (N, 3) \[m\].
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_by_id(py, &self.sim, &self.sim.particles().position)
    }

    /// Velocities by particle id, shape (N, 3) \[m/s\].
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_by_id(py, &self.sim, &self.sim.particles().velocity)
    }

    #[setter]
    fn set_velocities(&mut self, value: &Bound<'_, PyAny>) -> Result<()> {
        let v = vectors("velocities", value, Some(self.sim.particle_count_of_run()))?;
        Ok(self.sim.set_velocities_by_id(&v)?)
    }

    /// Angular velocities by particle id, shape (N, 3) \[rad/s\].
    #[getter]
    fn angular_velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_by_id(py, &self.sim, &self.sim.particles().angular_velocity)
    }

    /// Total forces by particle id, shape (N, 3) \[N\] (contacts and gravity).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_by_id(py, &self.sim, &self.sim.particles().force)
    }

    /// Total torques by particle id, shape (N, 3) \[N m\].
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_by_id(py, &self.sim, &self.sim.particles().torque)
    }

    /// Stable ids of the particles in the simulation, ascending, shape (N,) (the order of
    /// every per-particle array; gaps where particles have left the domain).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        self.sim.ids_of_run().into_pyarray(py)
    }

    /// The particles removed because they left the domain, by step and then id, as a dict of
    /// arrays: id (M,), step (M,), time (M,) \[s\], position (M, 3) \[m\], velocity (M, 3)
    /// \[m/s\], mass (M,) \[kg\].
    fn lost_particles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let lost = &self.sim.lost_of_run();
        let m = lost.len();
        let rows = |f: fn(&LostParticle) -> Vec3| {
            let flat: Vec<f64> = lost
                .iter()
                .flat_map(|l| f(l).iter().copied().collect::<Vec<_>>())
                .collect();
            Array2::from_shape_vec((m, 3), flat)
                .expect("3 per record")
                .into_pyarray(py)
        };
        let out = PyDict::new(py);
        out.set_item("id", lost.iter().map(|l| l.id).collect::<Vec<_>>().into_pyarray(py))?;
        out.set_item("step", lost.iter().map(|l| l.step).collect::<Vec<_>>().into_pyarray(py))?;
        out.set_item("time", lost.iter().map(|l| l.time).collect::<Vec<_>>().into_pyarray(py))?;
        out.set_item("position", rows(|l| l.position))?;
        out.set_item("velocity", rows(|l| l.velocity))?;
        out.set_item("mass", lost.iter().map(|l| l.mass).collect::<Vec<_>>().into_pyarray(py))?;
        Ok(out)
    }

    /// Writes NaN into one value of `field` (tests of the instability checks only).
    fn _inject_nan(&mut self, field: &str, index: usize) -> Result<()> {
        Ok(self.sim.inject_nan(field, index)?)
    }

    /// The box bounding the particle centres, `(lower, upper)` \[m\], or None.
    #[getter]
    fn domain(&self) -> Option<([f64; 3], [f64; 3])> {
        self.sim.domain().map(|d| (d.lower.into(), d.upper.into()))
    }

    /// Radii by particle id, shape (N,) \[m\].
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.sim.scalars_of_run(&self.sim.particles().radius).into_pyarray(py)
    }

    /// Masses by particle id, shape (N,) \[kg\].
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.sim.scalars_of_run(&self.sim.particles().mass).into_pyarray(py)
    }

    /// Whether each particle is held still, by particle id, shape (N,).
    #[getter]
    fn fixed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let p = self.sim.particles();
        self.sim.flags_of_run(|s| p.is_fixed(s)).into_pyarray(py)
    }

    /// Number of particles.
    #[getter]
    fn particle_count(&self) -> usize {
        self.sim.particle_count_of_run()
    }

    /// This process's rank and the number of ranks of the run, `(0, 1)` on one.
    #[getter]
    fn ranks(&self) -> (usize, usize) {
        self.sim.rank_and_size()
    }

    /// Rebalances of the decomposition so far (0 on one rank).
    #[getter]
    fn rebalances(&self) -> u64 {
        self.sim.rebalances()
    }

    /// This rank's traffic so far: particles migrated away, ghosts held now, bytes sent to
    /// its neighbours (zeros on one rank).
    #[getter]
    fn rank_traffic(&self) -> (u64, usize, u64) {
        self.sim.rank_traffic()
    }

    /// Every rank's share of the run, in rank order: a list of dicts (`particles`, `ghosts`,
    /// `migrations`, `bytes_sent`, `seconds` of step stages, and `<stage>_s` for each stage).
    fn ranks_of_run<'py>(&self, py: Python<'py>) -> Result<Vec<Bound<'py, PyDict>>> {
        let mut out = Vec::new();
        for share in self.sim.ranks_of_run() {
            let d = PyDict::new(py);
            d.set_item("particles", share.particles)?;
            d.set_item("ghosts", share.ghosts)?;
            d.set_item("migrations", share.migrations)?;
            d.set_item("bytes_sent", share.bytes_sent)?;
            d.set_item("seconds", share.seconds)?;
            for stage in Stage::ALL {
                d.set_item(format!("{}_s", stage.name()), share.stage_seconds[stage as usize])?;
            }
            out.push(d);
        }
        Ok(out)
    }

    /// Number of walls.
    #[getter]
    fn wall_count(&self) -> usize {
        self.sim.walls().len()
    }

    /// Simulated time \[s\].
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.sim.steps()
    }

    /// Time step \[s\].
    #[getter]
    fn time_step(&self) -> f64 {
        self.sim.time_step()
    }

    /// Shortest contact time of the scene \[s\].
    #[getter]
    fn contact_time(&self) -> f64 {
        self.sim.contact_time()
    }

    /// Stability limit of the time step \[s\].
    #[getter]
    fn critical_time_step(&self) -> f64 {
        self.sim.critical_time_step()
    }

    /// Worker threads.
    #[getter]
    fn threads(&self) -> usize {
        self.sim.threads()
    }

    /// Keeps (or stops keeping) every pair's force from the next step on, for `contacts`.
    fn record_contacts(&mut self, on: bool) {
        self.sim.set_contact_recording(on);
    }

    /// Whether pair forces are kept.
    #[getter]
    fn recording_contacts(&self) -> bool {
        self.sim.contact_recording()
    }

    /// The contacts of the last force evaluation: `{"pairs": {...}, "walls": {...}}`, each a
    /// dict of arrays (`id`, `other`, `face`, `overlap`, `point`, `normal`, `normal_force`,
    /// `tangential_force`, `sliding`).
    fn contacts<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let contacts = self.sim.contacts()?;
        let out = PyDict::new(py);
        for (name, rows) in [("pairs", &contacts.pairs), ("walls", &contacts.walls)] {
            let table = PyDict::new(py);
            let m = rows.len();
            let vectors = |f: &dyn Fn(&demcfd_core::simulation::contact_output::ContactRecord) -> demcfd_core::Vec3| {
                let flat: Vec<f64> = rows
                    .iter()
                    .flat_map(|c| f(c).iter().copied().collect::<Vec<_>>())
                    .collect();
                Array2::from_shape_vec((m, 3), flat).expect("m × 3").into_pyarray(py)
            };
            table.set_item("id", rows.iter().map(|c| c.id).collect::<Vec<_>>().into_pyarray(py))?;
            table.set_item(
                "other",
                rows.iter().map(|c| c.other).collect::<Vec<_>>().into_pyarray(py),
            )?;
            table.set_item("face", rows.iter().map(|c| c.face).collect::<Vec<_>>().into_pyarray(py))?;
            table.set_item(
                "overlap",
                rows.iter().map(|c| c.overlap).collect::<Vec<_>>().into_pyarray(py),
            )?;
            table.set_item("point", vectors(&|c| c.point))?;
            table.set_item("normal", vectors(&|c| c.normal))?;
            table.set_item("normal_force", vectors(&|c| c.normal_force))?;
            table.set_item("tangential_force", vectors(&|c| c.tangential_force))?;
            table.set_item(
                "sliding",
                rows.iter().map(|c| c.sliding).collect::<Vec<_>>().into_pyarray(py),
            )?;
            out.set_item(name, table)?;
        }
        Ok(out)
    }

    /// Energies \[J\], momentum \[kg m/s\], overlaps \[m\] and contact counts, as a dict.
    fn diagnostics<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let d: Diagnostics = py.detach(|| self.sim.diagnostics_of_run());
        let out = PyDict::new(py);
        out.set_item("kinetic_energy", d.kinetic_energy)?;
        out.set_item("rotational_energy", d.rotational_energy)?;
        out.set_item("elastic_energy", d.elastic_energy)?;
        out.set_item("gravitational_energy", d.gravitational_energy)?;
        out.set_item("total_energy", d.total_energy())?;
        out.set_item("momentum", [d.momentum.x, d.momentum.y, d.momentum.z])?;
        out.set_item("max_overlap", d.max_overlap)?;
        out.set_item("max_relative_overlap", d.max_relative_overlap)?;
        out.set_item("pair_contacts", d.pair_contacts)?;
        out.set_item("wall_contacts", d.wall_contacts)?;
        out.set_item("particles_inside_walls", d.particles_inside_walls)?;
        out.set_item("particles_lost", d.particles_lost)?;
        out.set_item("mass_lost", d.mass_lost)?;
        Ok(out)
    }

    /// Seconds spent per stage of the step, and neighbour-list statistics, as a dict.
    fn timers<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for stage in Stage::ALL {
            out.set_item(stage.name(), self.sim.timers().elapsed[stage as usize].as_secs_f64())?;
        }
        Ok(out)
    }

    /// Force of the particles on each wall at the current time, shape (W, 3) \[N\].
    #[getter]
    fn wall_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let loads = self.sim.wall_loads_of_run();
        Array2::from_shape_fn((loads.len(), 3), |(w, a)| loads[w].force[a]).into_pyarray(py)
    }

    /// Torque of the particles on each wall about its reference point d(t), shape (W, 3)
    /// \[N m\].
    #[getter]
    fn wall_torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let loads = self.sim.wall_loads_of_run();
        Array2::from_shape_fn((loads.len(), 3), |(w, a)| loads[w].torque[a]).into_pyarray(py)
    }

    /// Translation d(t) of each wall from its reference placement, shape (W, 3) \[m\].
    #[getter]
    fn wall_translations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let poses = self.sim.wall_poses();
        Array2::from_shape_fn((poses.len(), 3), |(w, a)| poses[w].translation[a]).into_pyarray(py)
    }

    /// Gas fields, cell-centred and flat with x fastest: void fraction, pressure \[Pa\],
    /// velocity (cells, 3) \[m/s\]; None without gas.
    #[allow(clippy::type_complexity)]
    fn gas_fields<'py>(
        &self,
        py: Python<'py>,
    ) -> Option<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let g = self.sim.gas()?;
        let u = g.cell_velocities();
        let vel = Array2::from_shape_fn((u.len(), 3), |(c, a)| u[c][a]);
        let solid = g
            .immersed
            .as_ref()
            .map_or_else(|| vec![0.0; g.pressure.len()], |ibm| ibm.cell_solid().to_vec());
        Some((
            g.open_void_fraction.clone().into_pyarray(py),
            g.pressure.clone().into_pyarray(py),
            vel.into_pyarray(py),
            solid.into_pyarray(py),
        ))
    }

    /// Gas statistics: steps, time \[s\], DEM steps per gas step, last solve.
    fn gas_stats<'py>(&self, py: Python<'py>) -> Result<Option<Bound<'py, PyDict>>> {
        let Some(g) = self.sim.gas() else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("steps", g.steps)?;
        out.set_item("time", g.time)?;
        out.set_item("interval", self.sim.gas_interval())?;
        out.set_item("pressure_iterations", g.last_solve.iterations)?;
        out.set_item("pressure_residual", g.last_solve.relative_residual)?;
        out.set_item("void_fraction_s", g.timers.void_fraction.as_secs_f64())?;
        out.set_item("coupling_s", g.timers.coupling.as_secs_f64())?;
        out.set_item("momentum_s", g.timers.momentum.as_secs_f64())?;
        out.set_item("pressure_s", g.timers.pressure.as_secs_f64())?;
        out.set_item("immersed_boundary_s", g.timers.immersed_boundary.as_secs_f64())?;
        if let Some(ibm) = &g.immersed {
            out.set_item("cells_inside_walls", ibm.excluded_count())?;
            out.set_item("wall_volumes_updated", ibm.last_update_volumes)?;
        }
        Ok(Some(out))
    }

    /// Gas volume flux through the faces of plane `index` normal to `axis` \[m³/s\], shape
    /// (n_b, n_c) of the other two axes (None without gas).
    fn gas_face_flux<'py>(
        &self,
        py: Python<'py>,
        axis: usize,
        index: usize,
    ) -> Result<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(g) = self.sim.gas() else { return Ok(None) };
        if axis > 2 {
            return Err(invalid("axis", format!("{axis}"), "0, 1 or 2"));
        }
        let flux = g.face_flux(axis, index)?;
        let cells = g.config.grid.cells;
        let (b, c) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let (nb, nc) = (cells[b], cells[c]);
        Ok(Some(
            Array2::from_shape_fn((nb, nc), |(i, j)| flux[i + nb * j]).into_pyarray(py),
        ))
    }

    /// Gas force (drag and −V∇p) on each particle by id, shape (N, 3) \[N\] (zeros without gas).
    #[getter]
    fn gas_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let f = self.sim.gas_forces();
        // Over ranks the same branch on every rank (a rank may hold no particle).
        if self.sim.gas().is_none() {
            return Array2::<f64>::zeros((self.sim.particle_count_of_run(), 3)).into_pyarray(py);
        }
        vectors_by_id(py, &self.sim, f)
    }

    /// The dynamic state (checkpoint): a dict of named float64 and uint64 arrays (over ranks
    /// the whole run's, the same on every rank: a collective).
    fn state<'py>(&mut self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let state = self.sim.checkpoint();
        let out = PyDict::new(py);
        for (name, v) in state.reals {
            out.set_item(name, v.into_pyarray(py))?;
        }
        for (name, v) in state.integers {
            out.set_item(name, v.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// Continues from a state of `state()` (float64 and uint64 arrays by name).
    fn restore(&mut self, state: &Bound<'_, PyDict>) -> Result<()> {
        let mut s = demcfd_core::State::default();
        for (key, value) in state.iter() {
            let name: String = key.extract()?;
            if let Ok(a) = value.extract::<PyReadonlyArray1<'_, f64>>() {
                s.reals.push((name, a.as_array().to_vec()));
            } else if let Ok(a) = value.extract::<PyReadonlyArray1<'_, u64>>() {
                s.integers.push((name, a.as_array().to_vec()));
            } else {
                return Err(invalid(
                    "checkpoint",
                    format!("'{name}' is not a one-dimensional float64 or uint64 array"),
                    "a demcfd checkpoint",
                ));
            }
        }
        Ok(self.sim.restore(&s)?)
    }

    /// Neighbour-list statistics: builds, pairs in the list, skin \[m\].
    fn neighbor_stats<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let nl = self.sim.neighbors();
        let out = PyDict::new(py);
        out.set_item("builds", nl.builds)?;
        out.set_item("pairs", nl.pair_count())?;
        out.set_item("wall_entries", nl.wall_index.len())?;
        out.set_item("skin", nl.skin)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.sim)
    }
}

/// The compiled core of demcfd.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::add_classes(m)?;
    m.add_class::<PyDemSystem>()?;
    m.add_function(wrap_pyfunction!(shapes::evaluate_shape, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::check_shape, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::check_motion, m)?)?;
    m.add_function(wrap_pyfunction!(check_material, m)?)?;
    m.add_function(wrap_pyfunction!(gas::check_gas, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::read_stl, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::sample_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::motion_pose, m)?)?;
    m.add_function(wrap_pyfunction!(ranks::mpi_world, m)?)?;
    m.add_function(wrap_pyfunction!(ranks::mpi_finalize, m)?)?;
    m.add_function(wrap_pyfunction!(ranks::mpi_barrier, m)?)?;
    m.add_function(wrap_pyfunction!(ranks::mpi_largest, m)?)?;
    m.add_function(wrap_pyfunction!(ranks::mpi_abort, m)?)?;
    m.add("MPI_BUILD", ranks::MPI_BUILD)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_THREADS", demcfd_core::memory::max_threads())?;
    Ok(())
}
