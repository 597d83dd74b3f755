//! The pyo3 module `truck_env._core`. Compiled only with the cargo feature `python`.
//!
//! Thin: argument conversion, errors to `ValueError`, arrays out. All per-step work happens in
//! the pure-Rust modules.

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::control::tracker_for;
use crate::dynamics::{Model, Params, State};
use crate::error::Error;
use crate::task::{
    observe, ActionMode, Episode, Outcome, ResetRange, Snapshot, TaskConfig, Tolerance, OBS_DIM,
};

pub(crate) fn to_py(e: Error) -> PyErr {
    match e {
        Error::EpisodeState(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Task configuration as the Python layer passes it (all angles in degrees).
#[pyclass(module = "truck_env._core", name = "TaskConfig", frozen)]
#[derive(Clone)]
pub struct PyTaskConfig {
    pub cfg: TaskConfig,
}

#[pymethods]
impl PyTaskConfig {
    #[new]
    #[pyo3(signature = (
        *, dynamics = "paper", v = 1.0, cab_length = 2.0, trailer_length = 8.0,
        tol_x = 3.0, tol_alpha = 10.0, max_episode_steps = 1000, y_max = 300.0,
        x_limit = 100.0, jackknife = 90.0,
        reset_x = (-80.0, 80.0), reset_y = (100.0, 200.0),
        reset_alpha = (-60.0, 60.0), reset_beta = (-30.0, 30.0)
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dynamics: &str,
        v: f64,
        cab_length: f64,
        trailer_length: f64,
        tol_x: f64,
        tol_alpha: f64,
        max_episode_steps: i64,
        y_max: f64,
        x_limit: f64,
        jackknife: f64,
        reset_x: (f64, f64),
        reset_y: (f64, f64),
        reset_alpha: (f64, f64),
        reset_beta: (f64, f64),
    ) -> PyResult<Self> {
        if !(1..=u32::MAX as i64).contains(&max_episode_steps) {
            return Err(PyValueError::new_err(format!(
                "invalid max_episode_steps = {max_episode_steps}: allowed an integer in [1, {}]",
                u32::MAX
            )));
        }
        let cfg = TaskConfig {
            params: Params {
                v,
                cab_length,
                trailer_length,
            },
            model: Model::from_name(dynamics).map_err(to_py)?,
            tolerance: Tolerance {
                x: tol_x,
                alpha_deg: tol_alpha,
            },
            x_limit,
            y_max,
            jackknife_deg: jackknife,
            max_steps: max_episode_steps as u32,
            reset: ResetRange {
                x: reset_x,
                y: reset_y,
                alpha_deg: reset_alpha,
                beta_deg: reset_beta,
            },
        };
        cfg.validate().map_err(to_py)?;
        Ok(PyTaskConfig { cfg })
    }

    #[getter]
    fn dynamics(&self) -> &'static str {
        self.cfg.model.name()
    }
    #[getter]
    fn v(&self) -> f64 {
        self.cfg.params.v
    }
    #[getter]
    fn cab_length(&self) -> f64 {
        self.cfg.params.cab_length
    }
    #[getter]
    fn trailer_length(&self) -> f64 {
        self.cfg.params.trailer_length
    }
    #[getter]
    fn tol_x(&self) -> f64 {
        self.cfg.tolerance.x
    }
    #[getter]
    fn tol_alpha(&self) -> f64 {
        self.cfg.tolerance.alpha_deg
    }
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.cfg.max_steps
    }
    #[getter]
    fn y_max(&self) -> f64 {
        self.cfg.y_max
    }
    #[getter]
    fn x_limit(&self) -> f64 {
        self.cfg.x_limit
    }
    #[getter]
    fn jackknife(&self) -> f64 {
        self.cfg.jackknife_deg
    }
}

/// One episode of one rig, stepped from Python.
#[pyclass(module = "truck_env._core", name = "Episode")]
pub struct PyEpisode {
    ep: Episode,
}

#[pymethods]
impl PyEpisode {
    #[new]
    #[pyo3(signature = (config, action_mode = "steer", flc_c_fll = None))]
    fn new(config: &PyTaskConfig, action_mode: &str, flc_c_fll: Option<&str>) -> PyResult<Self> {
        let mode = ActionMode::from_name(action_mode).map_err(to_py)?;
        let tracker = tracker_for(mode, flc_c_fll).map_err(to_py)?;
        let ep = Episode::new(config.cfg, mode, tracker).map_err(to_py)?;
        Ok(PyEpisode { ep })
    }

    fn seed(&mut self, seed: u64) {
        self.ep.seed(seed);
    }

    fn set_record_path(&mut self, on: bool) {
        self.ep.set_record_path(on);
    }

    /// Starts an episode: from `state = (x, y, alpha_deg, beta_deg)` if given, else drawn from
    /// the reset distribution. Returns the observation.
    #[pyo3(signature = (state = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        state: Option<(f64, f64, f64, f64)>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        match state {
            Some((x, y, a, b)) => {
                self.ep.reset_to(x, y, a, b).map_err(to_py)?;
            }
            None => {
                self.ep.reset_random();
            }
        }
        Ok(self.obs(py))
    }

    /// One step with a normalised action. Returns
    /// `(obs, reward, terminated, truncated, outcome_name)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, &'static str)> {
        let r = self.ep.step(action).map_err(to_py)?;
        Ok((
            self.obs(py),
            r.reward,
            r.terminated(),
            r.truncated(),
            r.outcome.name(),
        ))
    }

    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let o: [f32; OBS_DIM] = observe(self.ep.config(), self.ep.state());
        PyArray1::from_slice(py, &o)
    }

    /// `(x, y, alpha_deg, beta_deg)`.
    fn state(&self) -> (f64, f64, f64, f64) {
        let [x, y, a, b] = self.ep.state().to_degrees();
        (x, y, a, b)
    }

    #[getter]
    fn steps(&self) -> u32 {
        self.ep.steps()
    }

    #[getter]
    fn outcome(&self) -> &'static str {
        self.ep.outcome().name()
    }

    #[getter]
    fn action_mode(&self) -> &'static str {
        self.ep.mode().name()
    }

    /// The rear's path so far, shape (N, 2); empty unless path recording is on.
    fn path<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.ep.path();
        let flat: Vec<f64> = p.iter().flat_map(|&(x, y)| [x, y]).collect();
        numpy::ndarray::Array2::from_shape_vec((p.len(), 2), flat)
            .map(|a| PyArray2::from_owned_array(py, a))
            .expect("path has two columns")
    }

    /// Everything `step` and `reset` depend on, as a picklable tuple.
    #[allow(clippy::type_complexity)]
    fn snapshot<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        (f64, f64, f64, f64),
        u32,
        u8,
        bool,
        Bound<'py, PyBytes>,
        u128,
        Vec<(f64, f64)>,
    ) {
        let s = self.ep.snapshot();
        (
            (s.state.x, s.state.y, s.state.alpha, s.state.beta),
            s.steps,
            s.outcome as u8,
            s.started,
            PyBytes::new(py, &s.rng_seed),
            s.rng_word_pos,
            s.path,
        )
    }

    #[allow(clippy::type_complexity)]
    fn restore(
        &mut self,
        snap: (
            (f64, f64, f64, f64),
            u32,
            u8,
            bool,
            Vec<u8>,
            u128,
            Vec<(f64, f64)>,
        ),
    ) -> PyResult<()> {
        let ((x, y, alpha, beta), steps, code, started, seed, word_pos, path) = snap;
        let outcome = Outcome::from_code(code)
            .ok_or_else(|| to_py(Error::Restore(format!("unknown outcome code {code}"))))?;
        let rng_seed: [u8; 32] = seed
            .as_slice()
            .try_into()
            .map_err(|_| to_py(Error::Restore("the RNG seed must be 32 bytes".into())))?;
        let state = State { x, y, alpha, beta };
        if !state.is_finite() {
            return Err(to_py(Error::Restore("the state is not finite".into())));
        }
        self.ep.restore(&Snapshot {
            state,
            steps,
            outcome,
            started,
            rng_seed,
            rng_word_pos: word_pos,
            path,
        });
        Ok(())
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTaskConfig>()?;
    m.add_class::<PyEpisode>()?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("MAX_ANGLE_DEG", crate::task::MAX_ANGLE_DEG)?;
    m.add("BATCH_KERNEL", crate::batch::kernel_isa())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    crate::python_batch::register(m)?;
    crate::python_fuzzy::register(m)?;
    Ok(())
}
