//! `Engine` and `FuzzyPolicy`: the fuzzy engine and the cascade policy from Python, with the
//! policy's whole episodes run in Rust (`FuzzyPolicy.run_episodes`, over `crate::batch`).

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use pyo3::types::PyTuple;

use super::config::PyTaskConfig;
use super::convert::to_py;
use crate::batch::{run_episodes_blocks, PARALLEL_THRESHOLD};
use crate::control::{
    default_flc_c, default_flc_t, tracker_for, ActionMode, FlcC, FlcT, FuzzyObsPolicy, PolicyOutput,
};
use crate::fuzzy::Engine;

/// A Mamdani engine read from FLL.
#[pyclass(module = "truck_env._core", name = "Engine", frozen)]
#[derive(Clone)]
pub struct PyEngine {
    engine: Engine,
}

fn check_columns(engine: &Engine, inputs: &PyReadonlyArray2<'_, f64>) -> PyResult<()> {
    let k = engine.inputs().len();
    if inputs.shape()[1] != k {
        return Err(PyValueError::new_err(format!(
            "inputs must have {k} columns ({}), got {}",
            engine
                .inputs()
                .iter()
                .map(|v| v.name())
                .collect::<Vec<_>>()
                .join(", "),
            inputs.shape()[1]
        )));
    }
    let a = inputs.as_array();
    for (j, col) in a.columns().into_iter().enumerate() {
        if let Some(v) = col.iter().find(|v| v.is_nan()) {
            return Err(PyValueError::new_err(format!(
                "input {} must not be NaN, got {v}",
                engine.inputs()[j].name()
            )));
        }
    }
    Ok(())
}

#[pymethods]
impl PyEngine {
    /// Reads an engine from FLL text; errors give the line number.
    #[staticmethod]
    fn from_fll(text: &str) -> PyResult<Self> {
        Ok(PyEngine {
            engine: Engine::from_fll(text).map_err(to_py)?,
        })
    }

    /// The default FLC_T or FLC_C (`which` = "flc_t" or "flc_c").
    #[staticmethod]
    fn default(which: &str) -> PyResult<Self> {
        let engine = match which {
            "flc_t" => default_flc_t(),
            "flc_c" => default_flc_c(),
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown default controller {other:?}: allowed 'flc_t' or 'flc_c'"
                )))
            }
        };
        Ok(PyEngine { engine })
    }

    fn to_fll(&self) -> String {
        self.engine.to_fll()
    }

    #[getter]
    fn name(&self) -> &str {
        self.engine.name()
    }

    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.engine
            .inputs()
            .iter()
            .map(|v| v.name().to_string())
            .collect()
    }

    #[getter]
    fn input_ranges(&self) -> Vec<(f64, f64)> {
        self.engine.inputs().iter().map(|v| v.range()).collect()
    }

    #[getter]
    fn output_name(&self) -> &str {
        self.engine.output().name()
    }

    #[getter]
    fn output_range(&self) -> (f64, f64) {
        self.engine.output().range()
    }

    #[getter]
    fn rules(&self) -> Vec<String> {
        self.engine
            .rule_texts()
            .into_iter()
            .map(String::from)
            .collect()
    }

    /// Every term's points, inputs first then the output: `(variable, (lo, hi), term,
    /// points)`, 3 points for a Triangle and 4 for a Trapezoid.
    #[allow(clippy::type_complexity)]
    fn term_points(&self) -> Vec<(String, (f64, f64), String, Vec<f64>)> {
        self.engine
            .term_points()
            .into_iter()
            .map(|t| (t.variable, t.range, t.term, t.points))
            .collect()
    }

    /// The same engine with every term's points replaced (in `term_points` order), checked
    /// as a new engine is (`ValueError` naming the term).
    fn with_term_points(&self, points: Vec<Vec<f64>>) -> PyResult<Self> {
        let engine = self.engine.with_term_points(&points).map_err(to_py)?;
        Ok(PyEngine { engine })
    }

    fn __eq__(&self, other: &PyEngine) -> bool {
        self.engine == other.engine
    }

    /// Batched inference: `inputs` of shape (n, k) in the order of `input_names`. Returns
    /// `(values (n,), fired (n,))`.
    #[allow(clippy::type_complexity)]
    fn infer<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
        check_columns(&self.engine, &inputs)?;
        let a = inputs.as_array().as_standard_layout().into_owned();
        let (n, k) = (a.shape()[0], a.shape()[1].max(1));
        let flat = a.as_slice().expect("standard layout");
        let mut values = vec![0.0f64; n];
        let mut fired = vec![false; n];
        let engine = &self.engine;
        py.detach(|| {
            for (i, row) in flat.chunks(k).take(n).enumerate() {
                let r = engine.infer_unchecked(row);
                values[i] = r.value;
                fired[i] = r.fired;
            }
        });
        Ok((
            PyArray1::from_vec(py, values),
            PyArray1::from_vec(py, fired),
        ))
    }

    /// Each rule's firing strength, shape (n, n_rules).
    fn firing_strengths<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        check_columns(&self.engine, &inputs)?;
        let a = inputs.as_array();
        let n = a.shape()[0];
        let m = self.engine.rules().len();
        let mut out = Vec::with_capacity(n * m);
        for row in a.rows() {
            out.extend(self.engine.firing_strengths(&row.to_vec()).map_err(to_py)?);
        }
        let arr = numpy::ndarray::Array2::from_shape_vec((n, m), out)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, arr))
    }
}

/// The fuzzy baseline acting on batches of normalised observations.
#[pyclass(module = "truck_env._core", name = "FuzzyPolicy", frozen)]
pub struct PyFuzzyPolicy {
    policy: FuzzyObsPolicy,
}

fn output_of(output: &str) -> PyResult<PolicyOutput> {
    PolicyOutput::from_name(output).map_err(|_| {
        PyValueError::new_err(format!(
            "unknown output {output:?}: allowed 'theta' or 'beta'"
        ))
    })
}

#[pymethods]
impl PyFuzzyPolicy {
    #[new]
    #[pyo3(signature = (flc_t, flc_c, x_limit = 100.0, jackknife = 90.0))]
    fn new(flc_t: &PyEngine, flc_c: &PyEngine, x_limit: f64, jackknife: f64) -> PyResult<Self> {
        Ok(PyFuzzyPolicy {
            policy: FuzzyObsPolicy {
                flc_t: FlcT::new(flc_t.engine.clone()).map_err(to_py)?,
                flc_c: FlcC::new(flc_c.engine.clone()).map_err(to_py)?,
                x_limit,
                jackknife,
            },
        })
    }

    /// Normalised actions, shape (n, 1) float32, for observations of shape (n, 4):
    /// `output = "theta"` the cascade's steering (for `steer` mode), `"beta"` FLC_T's beta'
    /// (for `setpoint` and `hitch` modes).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        output: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let output = output_of(output)?;
        let a = obs.as_array();
        if a.shape()[1] != crate::task::OBS_DIM {
            return Err(PyValueError::new_err(format!(
                "observations must have shape (n, {}), got {:?}",
                crate::task::OBS_DIM,
                a.shape()
            )));
        }
        if a.iter().any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err("observations must be finite"));
        }
        let n = a.shape()[0];
        let flat: Vec<f32> = a.iter().copied().collect();
        let mut acts = vec![0.0f64; n];
        let policy = &self.policy;
        // The block form (FLC_T over all rows, then FLC_C): `act`'s bits, row by row.
        py.detach(|| policy.act_block(&flat, &vec![true; n], &mut acts, output));
        let out: Vec<f32> = acts.iter().map(|&v| v as f32).collect();
        let arr = PyArray1::from_vec(py, out);
        arr.reshape([n, 1])
    }

    /// Whole episodes in Rust: one from every case (`cases`, shape (n, 4), degrees) of an env
    /// under `config` in `action_mode` (with its inner FLC_C read from `flc_c_fll`, as
    /// `Batch`), this policy (`output`) acting on every step, exactly as the per-step vector
    /// runner of `truck_env.benchmark` steps it. Returns `(outcomes (n,) uint8, steps (n,)
    /// int64, final (n, 4) float64, path_length (n,) float64, paths)`, `paths` a list of
    /// `(steps + 1, 2)` arrays with `record_paths`, else None. Releases the GIL; large batches
    /// run on threads (`parallel_threshold`, as `Batch`). `seeds` (one per case): case i's env
    /// is seeded with `seeds[i]` (as `Batch.seed`) before its reset, which fixes its
    /// observation noise and randomised rig whatever the batch; None seeds every env with 0.
    #[pyo3(signature = (
        config, cases, action_mode, output, flc_c_fll = None, record_paths = false,
        parallel_threshold = PARALLEL_THRESHOLD, seeds = None
    ))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn run_episodes<'py>(
        &self,
        py: Python<'py>,
        config: &PyTaskConfig,
        cases: PyReadonlyArray2<'py, f64>,
        action_mode: &str,
        output: &str,
        flc_c_fll: Option<&str>,
        record_paths: bool,
        parallel_threshold: usize,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let output = output_of(output)?;
        let mode = ActionMode::from_name(action_mode).map_err(to_py)?;
        let flat = super::records::case_rows(&cases)?;
        let tracker = tracker_for(mode, flc_c_fll).map_err(to_py)?;
        let policy = &self.policy;
        let cfg = config.cfg;
        let recs = py
            .detach(|| {
                run_episodes_blocks(
                    cfg,
                    mode,
                    tracker,
                    |o: &[f32], live: &[bool], a: &mut [f64]| policy.act_block(o, live, a, output),
                    flat,
                    seeds.as_deref(),
                    record_paths,
                    parallel_threshold,
                )
            })
            .map_err(to_py)?;
        super::records::records_tuple(py, &recs, record_paths)
    }
}
