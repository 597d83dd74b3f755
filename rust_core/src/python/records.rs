//! `episode_records`: the evaluation runner's per-episode record dicts, built here in one
//! call instead of one Python function call per episode (a 100k-case evaluation spent most of
//! a second there); `records_tuple`: the fused runs' arrays; `step_infos`: the SB3 adapter's
//! info dict per sub-env and step (half of its step at 64 envs when built in Python).

use numpy::{
    PyArray0, PyArray1, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use super::convert::not_contiguous;
use crate::batch::EpisodeRecord;
use crate::task::Outcome;

/// The records of `n` episodes (`truck_env.benchmark.runner`'s format, keys in its order):
/// `case` `i`, `start` (row `i` of `cases`), `outcome` (the name of `codes[i]`), `steps`,
/// `final` (row `i` of `final_state`), `path_length`, `path_ratio` (`path_length /
/// straight[i]`, `None` where `straight[i]` is not positive), `docking_error` (`sqrt(xf^2 +
/// yf^2 + af^2)` of the final state). `straight` is the start's distance from the dock,
/// computed by the caller (Python's `math.hypot`, whose rounding differs from libm's in a few
/// cases in a thousand), so the records are the ones the former Python builder made, bit for
/// bit (`tests/test_evaluate.py` keeps it as the reference).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn episode_records<'py>(
    py: Python<'py>,
    cases: PyReadonlyArray2<'py, f64>,
    codes: PyReadonlyArray1<'py, u8>,
    steps: PyReadonlyArray1<'py, i64>,
    final_state: PyReadonlyArray2<'py, f64>,
    path_length: PyReadonlyArray1<'py, f64>,
    straight: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyList>> {
    let n = cases.shape()[0];
    for (name, shape, want) in [
        ("cases", cases.shape(), [n, 4].as_slice()),
        ("codes", codes.shape(), &[n]),
        ("steps", steps.shape(), &[n]),
        ("final_state", final_state.shape(), &[n, 4]),
        ("path_length", path_length.shape(), &[n]),
        ("straight", straight.shape(), &[n]),
    ] {
        if shape != want {
            return Err(PyValueError::new_err(format!(
                "{name} must have shape {}, got {}",
                super::convert::py_shape(want),
                super::convert::py_shape(shape)
            )));
        }
    }
    let cases = cases.as_slice().map_err(|_| not_contiguous("cases"))?;
    let codes = codes.as_slice().map_err(|_| not_contiguous("codes"))?;
    let steps = steps.as_slice().map_err(|_| not_contiguous("steps"))?;
    let fin = final_state
        .as_slice()
        .map_err(|_| not_contiguous("final_state"))?;
    let length = path_length
        .as_slice()
        .map_err(|_| not_contiguous("path_length"))?;
    let straight = straight
        .as_slice()
        .map_err(|_| not_contiguous("straight"))?;
    let mut names = Vec::with_capacity(Outcome::ALL.len());
    for o in Outcome::ALL {
        names.push(pyo3::types::PyString::intern(py, o.name()));
    }
    let keys = [
        intern!(py, "case"),
        intern!(py, "start"),
        intern!(py, "outcome"),
        intern!(py, "steps"),
        intern!(py, "final"),
        intern!(py, "path_length"),
        intern!(py, "path_ratio"),
        intern!(py, "docking_error"),
    ];
    let out = PyList::empty(py);
    for i in 0..n {
        let code = codes[i];
        let name = Outcome::from_code(code)
            .map(|o| &names[o as usize])
            .ok_or_else(|| PyValueError::new_err(format!("codes[{i}] = {code} is no outcome")))?;
        let f = &fin[4 * i..4 * i + 4];
        let d = PyDict::new(py);
        d.set_item(keys[0], i)?;
        d.set_item(keys[1], PyList::new(py, &cases[4 * i..4 * i + 4])?)?;
        d.set_item(keys[2], name)?;
        d.set_item(keys[3], steps[i])?;
        d.set_item(keys[4], PyList::new(py, f)?)?;
        d.set_item(keys[5], length[i])?;
        if straight[i] > 0.0 {
            d.set_item(keys[6], length[i] / straight[i])?;
        } else {
            d.set_item(keys[6], py.None())?;
        }
        d.set_item(keys[7], (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt())?;
        out.append(d)?;
    }
    Ok(out)
}

/// A numpy scalar of `v` (`numpy.float64`, `numpy.int64`, `numpy.uint8`, `numpy.bool_`...),
/// as indexing an array of `T` gives it.
pub(super) fn np_scalar<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    v: T,
) -> PyResult<Bound<'py, PyAny>> {
    let descr = numpy::dtype::<T>(py);
    let mut v = v;
    // SAFETY: `PyArray_Scalar` copies `size_of::<T>()` bytes from `&mut v`, which is a `T`
    // of the dtype `descr` describes; it borrows `descr` (does not steal it) and returns a new
    // reference or null with an exception set.
    unsafe {
        let ptr = numpy::npyffi::PY_ARRAY_API.PyArray_Scalar(
            py,
            (&mut v as *mut T).cast(),
            descr.as_dtype_ptr(),
            std::ptr::null_mut(),
        );
        Bound::from_owned_ptr_or_err(py, ptr)
    }
}

/// The SB3 adapter's infos of a step (or a reset): one fresh dict per row, `{"x", "y",
/// "alpha", "beta"}` from row `i` of `state` (degrees), `"steps": steps[i]`, `"outcome":
/// "running"` (left out without `outcome_name`), `"outcome_code": 0`, `"is_success": False`
/// and, with `time_limit`, `"TimeLimit.truncated": False`, keys in that order, the values as
/// `TruckTrailerEnv`'s info holds them (`numpy.float64`, `numpy.int64`, `str`, `numpy.uint8`,
/// a 0-d bool array, read-only and shared by the call's dicts; `TimeLimit.truncated` a Python
/// bool, as SB3 sets it); the caller
/// replaces the dicts of the sub-envs whose episode ended. The same dicts as the single env's
/// infos in a `DummyVecEnv` (`tests/test_sb3_vec.py`).
#[pyfunction]
#[pyo3(signature = (state, steps, time_limit, outcome_name = true))]
pub fn step_infos<'py>(
    py: Python<'py>,
    state: PyReadonlyArray2<'py, f64>,
    steps: PyReadonlyArray1<'py, i64>,
    time_limit: bool,
    outcome_name: bool,
) -> PyResult<Bound<'py, PyList>> {
    let n = steps.len();
    if state.shape() != [n, 4] {
        return Err(PyValueError::new_err(format!(
            "state must have shape {}, got {}",
            super::convert::py_shape(&[n, 4]),
            super::convert::py_shape(state.shape())
        )));
    }
    let st = state.as_slice().map_err(|_| not_contiguous("state"))?;
    let steps = steps.as_slice().map_err(|_| not_contiguous("steps"))?;
    let keys = [
        intern!(py, "x"),
        intern!(py, "y"),
        intern!(py, "alpha"),
        intern!(py, "beta"),
    ];
    let (k_steps, k_outcome, k_code, k_success, k_trunc) = (
        intern!(py, "steps"),
        intern!(py, "outcome"),
        intern!(py, "outcome_code"),
        intern!(py, "is_success"),
        intern!(py, "TimeLimit.truncated"),
    );
    // Each dict a copy of a template holding every key (CPython copies a small dict's table
    // in one go), then its five varying values set in place: no resize of a growing dict,
    // which made the dicts built key by key no faster than the Python comprehension.
    let template = PyDict::new(py);
    for k in keys {
        template.set_item(k, 0.0)?;
    }
    template.set_item(k_steps, 0)?;
    if outcome_name {
        template.set_item(
            k_outcome,
            pyo3::types::PyString::intern(py, Outcome::Running.name()),
        )?;
    }
    template.set_item(k_code, np_scalar(py, Outcome::Running as u8)?)?;
    // One read-only 0-d False for every dict of the call (a fresh array per dict was a third
    // of the adapter's step at 64 envs).
    let no_success = PyArray0::<bool>::zeros(py, [], false);
    // SAFETY: a new array no other code sees yet; clearing the writeable flag is how
    // numpy's `setflags(write=False)` makes it read-only.
    unsafe {
        (*no_success.as_array_ptr()).flags &= !numpy::npyffi::flags::NPY_ARRAY_WRITEABLE;
    }
    template.set_item(k_success, no_success)?;
    if time_limit {
        template.set_item(k_trunc, false)?;
    }
    let mut dicts = Vec::with_capacity(n);
    for (row, &s) in st.chunks_exact(4).zip(steps) {
        let d = template.copy()?;
        for (k, &v) in keys.iter().zip(row) {
            d.set_item(k, np_scalar(py, v)?)?;
        }
        d.set_item(k_steps, np_scalar(py, s)?)?;
        dicts.push(d);
    }
    PyList::new(py, dicts)
}

/// The fused runs' return value, `(outcomes (n,) uint8, steps (n,) int64, final (n, 4)
/// float64, path_length (n,) float64, paths)`: `paths` a list of `(steps + 1, 2)` arrays with
/// `record_paths`, else None.
pub(super) fn records_tuple<'py>(
    py: Python<'py>,
    recs: &[EpisodeRecord],
    record_paths: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let n = recs.len();
    let codes: Vec<u8> = recs.iter().map(|r| r.outcome as u8).collect();
    let steps: Vec<i64> = recs.iter().map(|r| r.steps as i64).collect();
    let length: Vec<f64> = recs.iter().map(|r| r.path_length).collect();
    let fin: Vec<f64> = recs.iter().flat_map(|r| r.final_deg).collect();
    let fin = PyArray1::from_vec(py, fin).reshape([n, 4])?;
    let paths = if record_paths {
        let list = PyList::empty(py);
        for r in recs {
            let flat: Vec<f64> = r.path.iter().flat_map(|&(x, y)| [x, y]).collect();
            list.append(PyArray1::from_vec(py, flat).reshape([r.path.len(), 2])?)?;
        }
        list.into_any()
    } else {
        py.None().into_bound(py)
    };
    PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, codes).into_any(),
            PyArray1::from_vec(py, steps).into_any(),
            fin.into_any(),
            PyArray1::from_vec(py, length).into_any(),
            paths,
        ],
    )
}

/// The fused runs' `cases` argument: `(n, 4)` rows of degrees, C-contiguous, as one slice.
pub(super) fn case_rows<'a>(cases: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    if cases.shape()[1] != 4 {
        return Err(PyValueError::new_err(format!(
            "cases must have shape (n, 4), got {}",
            super::convert::py_shape(cases.shape())
        )));
    }
    cases.as_slice().map_err(|_| not_contiguous("cases"))
}
