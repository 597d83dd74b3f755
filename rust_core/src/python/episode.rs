//! `Episode`: one rig stepped from Python.

use numpy::{PyArray0, PyArray1, PyArray2, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString};

use super::config::PyTaskConfig;
use super::convert::to_py;
use super::records::np_scalar;
use crate::control::{tracker_for, ActionMode};
use crate::dynamics::Params;
use crate::dynamics::State;
use crate::error::Error;
use crate::task::{Episode, ExtrasSnapshot, Outcome, ResetRange, Snapshot, OBS_DIM};

/// The options' part of a snapshot as Python holds it: `(v, cab_length, trailer_length,
/// theta_deg, obs, noise_word_pos, params_word_pos)`.
pub(super) type ExtrasTuple = (f64, f64, f64, f64, [f32; OBS_DIM], u128, u128);

pub(super) fn extras_tuple(e: &ExtrasSnapshot) -> ExtrasTuple {
    (
        e.params.v,
        e.params.cab_length,
        e.params.trailer_length,
        e.theta_deg,
        e.obs,
        e.noise_word_pos,
        e.draw_word_pos,
    )
}

pub(super) fn extras_from(t: ExtrasTuple) -> ExtrasSnapshot {
    let (v, cab_length, trailer_length, theta_deg, obs, noise_word_pos, draw_word_pos) = t;
    ExtrasSnapshot {
        params: Params {
            v,
            cab_length,
            trailer_length,
        },
        theta_deg,
        obs,
        noise_word_pos,
        draw_word_pos,
    }
}

/// A start box as Python passes it: `(x, y, alpha, beta)`, each `(lo, hi)`.
pub(super) type StartBox = ((f64, f64), (f64, f64), (f64, f64), (f64, f64));

pub(super) fn start_box((x, y, alpha_deg, beta_deg): StartBox) -> ResetRange {
    ResetRange {
        x,
        y,
        alpha_deg,
        beta_deg,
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
    /// `start` (a box `(x, y, alpha, beta)` of `(lo, hi)`, for this episode only) if given,
    /// else from the configured start box. Returns the observation.
    #[pyo3(signature = (state = None, start = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        state: Option<(f64, f64, f64, f64)>,
        start: Option<StartBox>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        match (state, start) {
            (Some(_), Some(_)) => {
                return Err(pyo3::exceptions::PyValueError::new_err(
                    "reset takes a state or a start box, not both",
                ))
            }
            (Some((x, y, a, b)), None) => {
                self.ep.reset_to(x, y, a, b).map_err(to_py)?;
            }
            (None, Some(b)) => {
                self.ep.reset_random_in(&start_box(b)).map_err(to_py)?;
            }
            (None, None) => {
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

    /// The observation last returned (noisy with the config's `obs_noise`).
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.ep.obs())
    }

    /// The rig of the current episode: `(v, cab_length, trailer_length)` (drawn at its
    /// reset when the config randomises it).
    fn params(&self) -> (f64, f64, f64) {
        let p = self.ep.params();
        (p.v, p.cab_length, p.trailer_length)
    }

    /// The steering angle applied in the last step, degrees (0 after a reset).
    #[getter]
    fn last_theta(&self) -> f64 {
        self.ep.last_theta_deg()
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

    /// `TruckTrailerEnv`'s info of the current step (its docstring's ## Info), made here in
    /// one call (numpy scalars made in Python were a third of a single step): `x`, `y`,
    /// `alpha`, `beta` (`numpy.float64`, degrees), `steps` (`numpy.int64`), `outcome` (the
    /// name, with `outcome_name`), `outcome_code` (`numpy.uint8`), `is_success` (a fresh 0-d
    /// bool array) and, with `rig`, `v`, `cab_length`, `trailer_length` (`numpy.float64`).
    fn info<'py>(
        &self,
        py: Python<'py>,
        outcome_name: bool,
        rig: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let [x, y, a, b] = self.ep.state().to_degrees();
        d.set_item(intern!(py, "x"), np_scalar(py, x)?)?;
        d.set_item(intern!(py, "y"), np_scalar(py, y)?)?;
        d.set_item(intern!(py, "alpha"), np_scalar(py, a)?)?;
        d.set_item(intern!(py, "beta"), np_scalar(py, b)?)?;
        d.set_item(intern!(py, "steps"), np_scalar(py, self.ep.steps() as i64)?)?;
        let outcome = self.ep.outcome();
        if outcome_name {
            d.set_item(intern!(py, "outcome"), PyString::intern(py, outcome.name()))?;
        }
        d.set_item(intern!(py, "outcome_code"), np_scalar(py, outcome as u8)?)?;
        let success = PyArray0::<bool>::zeros(py, [], false);
        if outcome == Outcome::Docked {
            // SAFETY: a new 0-d array that no other code sees yet.
            unsafe { *success.data() = true };
        }
        d.set_item(intern!(py, "is_success"), success)?;
        if rig {
            let p = self.ep.params();
            d.set_item(intern!(py, "v"), np_scalar(py, p.v)?)?;
            d.set_item(intern!(py, "cab_length"), np_scalar(py, p.cab_length)?)?;
            d.set_item(
                intern!(py, "trailer_length"),
                np_scalar(py, p.trailer_length)?,
            )?;
        }
        Ok(d)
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
        ExtrasTuple,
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
            extras_tuple(&s.extras),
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
            ExtrasTuple,
        ),
    ) -> PyResult<()> {
        let ((x, y, alpha, beta), steps, code, started, seed, word_pos, path, extras) = snap;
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
        self.ep
            .restore(&Snapshot {
                state,
                steps,
                outcome,
                started,
                rng_seed,
                rng_word_pos: word_pos,
                path,
                extras: extras_from(extras),
            })
            .map_err(to_py)
    }
}
