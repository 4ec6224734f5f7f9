//! Thin PyO3 bindings of mpcflow-core: convert arrays, release the GIL for long calls, map core
//! errors to the Python exception classes of `mpcflow.errors`. No physics here.

use std::panic::{catch_unwind, AssertUnwindSafe};

use mpcflow_core::colloid::ColloidMode;
use mpcflow_core::params::{collisional_d, stress_decay_c, velocity_decay_s};
use mpcflow_core::sim::WallOptions;
use mpcflow_core::stream::{BounceBack, Domain};
use mpcflow_core::{CollisionRule, Drive, Error, Kolmogorov, Params, Simulation};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Raise the `mpcflow.errors` class that matches a core error.
fn to_py(err: Error) -> PyErr {
    let class = match &err {
        Error::InvalidParameter { .. } => "ParameterError",
        Error::InvalidState(_) => "StateError",
        Error::NonFinite { .. } | Error::Unstable { .. } => "NumericalError",
    };
    error_of_class(class, err.to_string())
}

fn error_of_class(class: &str, msg: String) -> PyErr {
    Python::attach(
        |py| match py.import("mpcflow.errors").and_then(|m| m.getattr(class)) {
            Ok(cls) => match cls.cast_into::<PyType>() {
                Ok(t) => PyErr::from_type(t, msg),
                Err(_) => pyo3::exceptions::PyRuntimeError::new_err(msg),
            },
            Err(e) => e,
        },
    )
}

/// Run a core call; a panic (a bug, never expected) becomes an `InternalError` instead of
/// reaching Python as a PanicException.
fn guarded<T>(f: impl FnOnce() -> Result<T, Error>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_py),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            Err(error_of_class(
                "InternalError",
                format!("internal error in the mpcflow engine (please report): {what}"),
            ))
        }
    }
}

/// A real number from Python: ints and floats, not bools or other types.
fn real(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let refused = || {
        to_py(mpcflow_core::error::invalid(
            name,
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| "?".into()),
            "a real number",
        ))
    };
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(refused());
    }
    obj.extract::<f64>().map_err(|_| refused())
}

fn rows_to_array(py: Python<'_>, flat: Vec<f64>) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = flat.len() / 3;
    Array2::from_shape_vec((n, 3), flat)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// MPCD parameters (cell size lc, mean particles per cell n, time step dt, mass m, thermal energy
/// kbt) and the transport coefficients derived from them.
#[pyclass(name = "Params", module = "mpcflow._core", frozen, eq)]
#[derive(Clone, PartialEq)]
struct PyParams {
    inner: Params,
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (lc = None, n = None, dt = None, m = None, kbt = None))]
    fn new(
        lc: Option<&Bound<'_, PyAny>>,
        n: Option<&Bound<'_, PyAny>>,
        dt: Option<&Bound<'_, PyAny>>,
        m: Option<&Bound<'_, PyAny>>,
        kbt: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let d = Params::default();
        let get =
            |name, v: Option<&Bound<'_, PyAny>>, default| v.map_or(Ok(default), |o| real(name, o));
        let (lc, n, dt) = (
            get("lc", lc, d.lc)?,
            get("n", n, d.n)?,
            get("dt", dt, d.dt)?,
        );
        let (m, kbt) = (get("m", m, d.m)?, get("kbt", kbt, d.kbt)?);
        guarded(|| Params::new(lc, n, dt, m, kbt)).map(|inner| Self { inner })
    }
    #[getter]
    fn lc(&self) -> f64 {
        self.inner.lc
    }
    #[getter]
    fn n(&self) -> f64 {
        self.inner.n
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }
    #[getter]
    fn m(&self) -> f64 {
        self.inner.m
    }
    #[getter]
    fn kbt(&self) -> f64 {
        self.inner.kbt
    }
    /// Mass density ρ = n m / lc³.
    #[getter]
    fn density(&self) -> f64 {
        self.inner.density()
    }
    /// Mean free path λ = Δt (kBT/m)^½.
    #[getter]
    fn mean_free_path(&self) -> f64 {
        self.inner.mean_free_path()
    }
    /// Speed of sound (5 kBT / 3m)^½.
    #[getter]
    fn sound_speed(&self) -> f64 {
        self.inner.sound_speed()
    }
    /// Kinematic viscosity ν from kinetic theory (Noguchi & Gompper 2008; paper eq. (4)).
    #[pyo3(signature = (rule = "at+a"))]
    fn kinematic_viscosity(&self, rule: &str) -> PyResult<f64> {
        guarded(|| Ok(self.inner.kinematic_viscosity(CollisionRule::parse(rule)?)))
    }
    /// Dynamic viscosity η = ρ ν.
    #[pyo3(signature = (rule = "at+a"))]
    fn dynamic_viscosity(&self, rule: &str) -> PyResult<f64> {
        guarded(|| Ok(self.inner.dynamic_viscosity(CollisionRule::parse(rule)?)))
    }
    /// Self-diffusion constant D from kinetic theory (paper eq. (5)).
    #[pyo3(signature = (rule = "at+a"))]
    fn self_diffusion(&self, rule: &str) -> PyResult<f64> {
        guarded(|| Ok(self.inner.self_diffusion(CollisionRule::parse(rule)?)))
    }
    /// Schmidt number ν / D.
    #[pyo3(signature = (rule = "at+a"))]
    fn schmidt(&self, rule: &str) -> PyResult<f64> {
        guarded(|| Ok(self.inner.schmidt(CollisionRule::parse(rule)?)))
    }
    /// The occupation factors (c(n), s(n), d(n)) of the transport coefficients.
    #[pyo3(signature = (rule = "at+a"))]
    fn occupation_factors(&self, rule: &str) -> PyResult<(f64, f64, f64)> {
        guarded(|| {
            let r = CollisionRule::parse(rule)?;
            let n = self.inner.n;
            Ok((
                stress_decay_c(n, r),
                velocity_decay_s(n, r),
                collisional_d(n, r),
            ))
        })
    }
    fn __repr__(&self) -> String {
        let p = self.inner;
        format!(
            "Params(lc={}, n={}, dt={}, m={}, kbt={})",
            p.lc, p.n, p.dt, p.m, p.kbt
        )
    }
}

/// An MPCD fluid simulation (the engine's `Simulation`). Built by `mpcflow.Fluid`.
#[pyclass(name = "Simulation", module = "mpcflow._core")]
struct PySimulation {
    sim: Simulation,
}

#[pymethods]
impl PySimulation {
    #[staticmethod]
    #[pyo3(signature = (params, rule, box_len, seed, body_force, kolmogorov, threads))]
    fn periodic_box(
        params: &PyParams,
        rule: &str,
        box_len: [f64; 3],
        seed: u64,
        body_force: [f64; 3],
        kolmogorov: Option<(f64, f64)>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        guarded(|| {
            let rule = CollisionRule::parse(rule)?;
            let drive = Drive {
                body_force,
                kolmogorov: kolmogorov.map(|(amplitude, wavenumber)| Kolmogorov {
                    amplitude,
                    wavenumber,
                }),
            };
            let mut sim = Simulation::periodic_box(params.inner, rule, box_len, drive, seed)?;
            sim.set_threads(threads)?;
            Ok(Self { sim })
        })
    }

    #[staticmethod]
    #[pyo3(signature = (params, rule, radius, length, seed, body_force, bounce, ghosts, threads))]
    #[allow(clippy::too_many_arguments)]
    fn channel(
        params: &PyParams,
        rule: &str,
        radius: f64,
        length: f64,
        seed: u64,
        body_force: f64,
        bounce: &str,
        ghosts: bool,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        guarded(|| {
            let rule = CollisionRule::parse(rule)?;
            let wall = WallOptions {
                bounce: BounceBack::parse(bounce)?,
                ghosts,
            };
            let drive = Drive {
                body_force: [0.0, 0.0, body_force],
                kolmogorov: None,
            };
            let mut sim =
                Simulation::channel(params.inner, rule, radius, length, drive, seed, wall)?;
            sim.set_threads(threads)?;
            Ok(Self { sim })
        })
    }

    /// Per radial bin: (count, Σ v_z, Σ v_z², Σ (v_x² + v_y²)) as a (bins, 4) array.
    fn radial_profile<'py>(
        &self,
        py: Python<'py>,
        bins: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = guarded(|| self.sim.radial_profile(bins))?;
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        Array2::from_shape_vec((rows.len(), 4), flat)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// Momentum the wall took up since the last reset: (bounce, ghosts, steps).
    fn wall_uptake(&self) -> ([f64; 3], [f64; 3], u64) {
        let u = self.sim.wall_uptake();
        (u.bounce, u.ghosts, u.steps)
    }
    fn reset_wall_uptake(&mut self) {
        self.sim.reset_wall_uptake();
    }
    /// "box" or "channel".
    #[getter]
    fn scene(&self) -> &'static str {
        match self.sim.domain() {
            Domain::Box(_) => "box",
            Domain::Channel { .. } => "channel",
        }
    }
    /// Channel radius, length, bounce rule and ghost use (None for the box).
    #[getter]
    fn channel_geometry(&self) -> Option<(f64, f64, &'static str, bool)> {
        match self.sim.domain() {
            Domain::Box(_) => None,
            Domain::Channel { wall, bounce } => Some((
                wall.radius,
                wall.length,
                bounce.name(),
                self.sim.uses_wall_ghosts(),
            )),
        }
    }
    #[getter]
    fn body_force(&self) -> [f64; 3] {
        self.sim.drive().body_force
    }

    /// The whole state as bytes (exact restarts).
    fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        let bytes = py.detach(|| self.sim.to_checkpoint());
        pyo3::types::PyBytes::new(py, &bytes)
    }
    /// Rebuild from `checkpoint()` bytes.
    #[staticmethod]
    #[pyo3(signature = (data, threads = None))]
    fn from_checkpoint(py: Python<'_>, data: &[u8], threads: Option<usize>) -> PyResult<Self> {
        let owned = data.to_vec();
        py.detach(|| {
            guarded(|| {
                let mut sim = Simulation::from_checkpoint(&owned)?;
                sim.set_threads(threads)?;
                Ok(Self { sim })
            })
        })
    }

    /// Put a colloid into the fluid before the first step (fluid inside it is removed).
    fn add_colloid(
        &mut self,
        radius: f64,
        position: [f64; 3],
        mode: &str,
        force: [f64; 3],
    ) -> PyResult<()> {
        guarded(|| {
            let mode = ColloidMode::parse(mode)?;
            self.sim.add_colloid(radius, position, mode, force)
        })
    }
    /// The colloid's state as a dict, or None.
    fn colloid_state<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        let Some(c) = self.sim.colloid() else {
            return Ok(None);
        };
        let d = pyo3::types::PyDict::new(py);
        d.set_item("radius", c.radius)?;
        d.set_item("mass", c.mass)?;
        d.set_item("inertia", c.inertia)?;
        d.set_item("mode", c.mode.name())?;
        d.set_item("position", c.position)?;
        d.set_item("velocity", c.velocity)?;
        d.set_item("omega", c.omega)?;
        d.set_item("force", c.force)?;
        Ok(Some(d))
    }
    fn set_colloid_motion(&mut self, velocity: [f64; 3], omega: [f64; 3]) -> PyResult<()> {
        guarded(|| self.sim.set_colloid_motion(velocity, omega))
    }
    /// What the colloid received since the last reset, as a dict.
    fn colloid_record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let r = self.sim.colloid_record();
        let d = pyo3::types::PyDict::new(py);
        d.set_item("stream_momentum", r.stream_momentum)?;
        d.set_item("collide_momentum", r.collide_momentum)?;
        d.set_item("angular", r.angular)?;
        d.set_item("constraint_momentum", r.constraint_momentum)?;
        d.set_item("constraint_angular", r.constraint_angular)?;
        d.set_item("radial", r.radial)?;
        d.set_item("azimuthal", r.azimuthal)?;
        d.set_item("displacement", r.displacement)?;
        d.set_item("wall_contact", r.wall_contact)?;
        d.set_item("reach_misses", r.reach_misses)?;
        d.set_item("steps", r.steps)?;
        Ok(d)
    }
    fn reset_colloid_record(&mut self) {
        self.sim.reset_colloid_record();
    }

    /// Advance `steps` steps with the GIL released.
    fn run(&mut self, py: Python<'_>, steps: u64) -> PyResult<()> {
        let sim = &mut self.sim;
        py.detach(|| guarded(|| sim.run(steps)))
    }
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, self.sim.positions_by_id())
    }
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_to_array(py, self.sim.velocities_by_id())
    }
    fn set_velocities(&mut self, v: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let view = v.as_array();
        let flat: Vec<f64> = if view.shape()[1] == 3 {
            view.iter().copied().collect()
        } else {
            return Err(to_py(mpcflow_core::error::invalid(
                "velocities",
                format!("array of shape {:?}", view.shape()),
                format!("shape ({}, 3)", self.sim.particle_count()),
            )));
        };
        guarded(|| self.sim.set_velocities_by_id(&flat))
    }
    fn momentum(&self) -> [f64; 3] {
        self.sim.momentum()
    }
    fn temperature(&self) -> f64 {
        self.sim.kinetic_temperature()
    }
    fn shear_mode(&self, k: f64) -> (f64, f64) {
        let [s, c] = self.sim.shear_mode(k);
        (s, c)
    }
    /// Wall seconds spent per pass so far: {stream_and_bin, sort, collide, colloid_stream,
    /// colloid_collide, steps} (the colloid parts are included in their passes).
    fn timings(&self) -> std::collections::HashMap<&'static str, f64> {
        let t = self.sim.timings();
        std::collections::HashMap::from([
            ("stream_and_bin", t.stream_and_bin),
            ("sort", t.sort),
            ("collide", t.collide),
            ("colloid_stream", t.colloid_stream),
            ("colloid_collide", t.colloid_collide),
            ("steps", t.steps as f64),
        ])
    }
    fn reset_timings(&mut self) {
        self.sim.reset_timings();
    }
    #[getter]
    fn steps_done(&self) -> u64 {
        self.sim.steps_done()
    }
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }
    #[getter]
    fn particle_count(&self) -> usize {
        self.sim.particle_count()
    }
    #[getter]
    fn cell_count(&self) -> usize {
        self.sim.cell_count()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.sim.seed()
    }
    #[getter]
    fn rule(&self) -> &'static str {
        self.sim.rule().name()
    }
    #[getter]
    fn box_len(&self) -> Option<[f64; 3]> {
        match self.sim.domain() {
            Domain::Box(b) => Some(b.len),
            Domain::Channel { .. } => None,
        }
    }
    #[getter]
    fn params(&self) -> PyParams {
        PyParams {
            inner: *self.sim.params(),
        }
    }
}

/// The vector unit the engine uses for its streaming, batched random numbers and filters: 2 for
/// AVX-512, 1 for AVX2, 0 for scalar code (`MPCFLOW_SIMD=N` caps it at N). Results are the same
/// bits at every level.
#[pyfunction]
fn simd_level() -> u8 {
    mpcflow_core::simd::simd_level()
}

/// The AES instructions of the random-number generator: 2 for VAES (two blocks per
/// instruction), 1 for AES-NI, 0 for the portable software rounds (also under `MPCFLOW_SIMD=0`).
/// Results are the same bits at every level.
#[pyfunction]
fn aes_level() -> u8 {
    mpcflow_core::simd::aes_level()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(aes_level, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
