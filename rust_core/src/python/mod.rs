//! The pyo3 module `truck_env._core`, as `truck_env/_core.pyi` describes it. Compiled only
//! with the cargo feature `python`.
//!
//! Thin: argument conversion, errors to `ValueError`, arrays out. All per-step work happens in
//! the pure-Rust modules. One submodule per class of the stub; besides the crate, they import
//! only `convert` and `config` (no cycles):
//! - `convert`: numpy buffers and shapes, crate errors to Python exceptions;
//! - `config`: `TaskConfig`;
//! - `episode`: `Episode`;
//! - `batch`: `Batch`;
//! - `fuzzy`: `Engine` and `FuzzyPolicy`;
//! - `planner`: `Planner`;
//! - `onnx`: `OnnxPolicy` (with the cargo feature `onnx`, which the wheel always has);
//! - `records`: `episode_records` (the evaluation runner's record dicts), `step_infos` (the
//!   SB3 adapter's info dicts).

mod batch;
mod config;
mod convert;
mod episode;
mod fuzzy;
#[cfg(feature = "onnx")]
mod onnx;
mod planner;
mod records;

use pyo3::prelude::*;

use pyo3::types::{PyDict, PyTuple};

use crate::control::MAX_ANGLE_DEG;
use crate::task::{Outcome, ResetRange, Tolerance, OBS_BOUND, OBS_DIM};

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<config::PyTaskConfig>()?;
    m.add_class::<episode::PyEpisode>()?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("MAX_ANGLE_DEG", MAX_ANGLE_DEG)?;
    m.add("OBS_BOUND", OBS_BOUND)?;
    let names = Outcome::ALL.map(Outcome::name);
    m.add("OUTCOMES", PyTuple::new(m.py(), names)?)?;
    let tolerances = PyDict::new(m.py());
    for (name, t) in Tolerance::PRESETS {
        tolerances.set_item(name, (t.x, t.alpha_deg))?;
    }
    m.add("TOLERANCES", tolerances)?;
    let ranges = PyDict::new(m.py());
    for (name, r) in [("random", ResetRange::RANDOM), ("hard", ResetRange::HARD)] {
        ranges.set_item(name, (r.x, r.y, r.alpha_deg, r.beta_deg))?;
    }
    m.add("RESET_RANGES", ranges)?;
    m.add("BATCH_KERNEL", crate::batch::kernel_isa())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<fuzzy::PyEngine>()?;
    m.add_class::<fuzzy::PyFuzzyPolicy>()?;
    m.add_class::<planner::PyPlanner>()?;
    #[cfg(feature = "onnx")]
    {
        m.add_class::<onnx::PyOnnxPolicy>()?;
        m.add("ONNX_MAX_BYTES", crate::onnx::MAX_BYTES)?;
        m.add("ONNX_MODE_KEY", crate::onnx::MODE_KEY)?;
    }
    m.add("PLANNER_ACTION_SCALE", crate::planner::ACTION_SCALE)?;
    m.add_function(wrap_pyfunction!(core_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(records::episode_records, m)?)?;
    m.add_function(wrap_pyfunction!(records::step_infos, m)?)?;
    Ok(())
}

/// `core_seeds(seeds)`: for each seed in `0..2**64`, the core RNG seed that
/// `TruckTrailerEnv().reset(seed=s)` gives its episode (`crate::seeding::core_seed`), as a
/// `uint64` array. A seed outside that range is an `OverflowError` from the conversion.
#[pyfunction]
fn core_seeds<'py>(py: Python<'py>, seeds: Vec<u64>) -> Bound<'py, numpy::PyArray1<u64>> {
    let out: Vec<u64> = seeds.into_iter().map(crate::seeding::core_seed).collect();
    numpy::PyArray1::from_vec(py, out)
}
