//! `OnnxPolicy`: an ONNX policy graph (`crate::onnx`) from Python, its actions and its whole
//! fused episodes (`OnnxPolicy.run_episodes`, over `crate::batch`).

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::config::PyTaskConfig;
use super::convert::{py_shape, to_py};
use crate::batch::{try_run_episodes_blocks, PARALLEL_THRESHOLD};
use crate::control::{tracker_for, ActionMode};
use crate::onnx::{OnnxPolicy, MAX_BYTES};
use crate::task::OBS_DIM;

/// A policy graph, observations (n, 4) float32 to actions (n, 1) float32.
#[pyclass(module = "truck_env._core", name = "OnnxPolicy", frozen)]
pub struct PyOnnxPolicy {
    policy: OnnxPolicy,
}

#[pymethods]
impl PyOnnxPolicy {
    /// Reads and compiles the model at `path` (refused over `max_bytes`, before reading).
    /// Every refusal is a `ValueError` of one line naming the file.
    #[new]
    #[pyo3(signature = (path, max_bytes = MAX_BYTES))]
    fn new(py: Python<'_>, path: PathBuf, max_bytes: u64) -> PyResult<Self> {
        let policy = py
            .detach(|| OnnxPolicy::from_path(&path, max_bytes))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyOnnxPolicy { policy })
    }

    /// The model held in `data` (bytes); `name` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (data, name = "<bytes>"))]
    fn from_bytes(py: Python<'_>, data: Vec<u8>, name: &str) -> PyResult<Self> {
        let policy = py
            .detach(|| OnnxPolicy::from_bytes(&data, name))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyOnnxPolicy { policy })
    }

    /// The model's `metadata_props` as a dict.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.policy.metadata() {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Rows per compiled block (64, or the model's fixed batch size).
    #[getter]
    fn block_rows(&self) -> usize {
        self.policy.block_rows()
    }

    /// Actions (n, 1) float32 for observations (n, 4) float32; the GIL released.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f32>>> {
        if obs.shape()[1] != OBS_DIM {
            return Err(PyValueError::new_err(format!(
                "observations must have shape (n, {OBS_DIM}), got {}",
                py_shape(obs.shape())
            )));
        }
        let n = obs.shape()[0];
        let flat: Vec<f32> = match obs.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => obs.as_array().iter().copied().collect(),
        };
        let p = &self.policy;
        let out = py
            .detach(|| {
                let mut out = vec![0.0f32; n];
                p.act_rows(&flat, &mut out).map(|_| out)
            })
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        PyArray1::from_vec(py, out).reshape([n, 1])
    }

    /// Whole episodes of this policy in Rust, one from every case, as
    /// `FuzzyPolicy.run_episodes` (the same tuple; `seeds` as there): each step the running
    /// envs' observations go through the graph in blocks, on the runner's threads for large
    /// batches, the GIL released.
    #[pyo3(signature = (
        config, cases, action_mode, flc_c_fll = None, record_paths = false,
        parallel_threshold = PARALLEL_THRESHOLD, seeds = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn run_episodes<'py>(
        &self,
        py: Python<'py>,
        config: &PyTaskConfig,
        cases: PyReadonlyArray2<'py, f64>,
        action_mode: &str,
        flc_c_fll: Option<&str>,
        record_paths: bool,
        parallel_threshold: usize,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let mode = ActionMode::from_name(action_mode).map_err(to_py)?;
        let flat = super::records::case_rows(&cases)?;
        let tracker = tracker_for(mode, flc_c_fll).map_err(to_py)?;
        let p = &self.policy;
        let cfg = config.cfg;
        let recs = py
            .detach(|| {
                try_run_episodes_blocks(
                    cfg,
                    mode,
                    tracker,
                    |o: &[f32], live: &[bool], a: &mut [f64]| p.act_block(o, live, a),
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
