//! `TaskConfig`: the task configuration as Python passes it.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::to_py;
use crate::dynamics::{Model, Params};
use crate::task::{Randomize, ResetRange, TaskConfig, Tolerance};

/// Task configuration as the Python layer passes it (all angles in degrees).
#[pyclass(module = "truck_env._core", name = "TaskConfig", frozen)]
#[derive(Clone)]
pub struct PyTaskConfig {
    pub(super) cfg: TaskConfig,
}

#[pymethods]
impl PyTaskConfig {
    #[new]
    #[pyo3(signature = (
        *, dynamics = "paper", v = 1.0, cab_length = 2.0, trailer_length = 8.0,
        tol_x = 3.0, tol_alpha = 10.0, max_episode_steps = 1000, y_max = 300.0,
        x_limit = 100.0, jackknife = 90.0,
        reset_x = (-80.0, 80.0), reset_y = (100.0, 200.0),
        reset_alpha = (-60.0, 60.0), reset_beta = (-30.0, 30.0),
        randomize_v = None, randomize_cab_length = None, randomize_trailer_length = None,
        obs_noise = (0.0, 0.0, 0.0, 0.0), steer_rate = None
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
        randomize_v: Option<(f64, f64)>,
        randomize_cab_length: Option<(f64, f64)>,
        randomize_trailer_length: Option<(f64, f64)>,
        obs_noise: (f64, f64, f64, f64),
        steer_rate: Option<f64>,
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
            randomize: Randomize {
                v: randomize_v,
                cab_length: randomize_cab_length,
                trailer_length: randomize_trailer_length,
            },
            obs_noise: [obs_noise.0, obs_noise.1, obs_noise.2, obs_noise.3],
            steer_rate_deg: steer_rate,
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
    /// The start box: `(x, y, alpha, beta)`, each `(lo, hi)`, degrees.
    #[getter]
    fn start(&self) -> [(f64, f64); 4] {
        let r = &self.cfg.reset;
        [r.x, r.y, r.alpha_deg, r.beta_deg]
    }
    #[getter]
    fn randomize_v(&self) -> Option<(f64, f64)> {
        self.cfg.randomize.v
    }
    #[getter]
    fn randomize_cab_length(&self) -> Option<(f64, f64)> {
        self.cfg.randomize.cab_length
    }
    #[getter]
    fn randomize_trailer_length(&self) -> Option<(f64, f64)> {
        self.cfg.randomize.trailer_length
    }
    /// Whether any rig parameter is randomised per episode.
    #[getter]
    fn randomized(&self) -> bool {
        self.cfg.randomize.is_on()
    }
    /// The observation noise's sigmas `(x, y, alpha, beta)`, state units.
    #[getter]
    fn obs_noise(&self) -> (f64, f64, f64, f64) {
        let n = self.cfg.obs_noise;
        (n[0], n[1], n[2], n[3])
    }
    /// The steering rate limit, degrees per step (None: unlimited).
    #[getter]
    fn steer_rate(&self) -> Option<f64> {
        self.cfg.steer_rate_deg
    }
}
