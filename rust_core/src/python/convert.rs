//! Conversions at the Python boundary: crate errors to Python exceptions, numpy buffers to
//! slices, shapes to text.

use numpy::{PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::error::Error;

/// `RuntimeError` for [`Error::EpisodeState`] (stepping an episode that is not running),
/// `ValueError` for every other error; the message is the error's.
pub(super) fn to_py(e: Error) -> PyErr {
    match e {
        Error::EpisodeState(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub(super) fn not_contiguous(name: &str) -> PyErr {
    PyValueError::new_err(format!("{name} must be a C-contiguous numpy array"))
}

pub(super) fn rw1<'a, T: numpy::Element>(
    name: &str,
    a: &'a mut Option<PyReadwriteArray1<'_, T>>,
) -> PyResult<Option<&'a mut [T]>> {
    match a {
        Some(a) => Ok(Some(a.as_slice_mut().map_err(|_| not_contiguous(name))?)),
        None => Ok(None),
    }
}

pub(super) fn rw2<'a, T: numpy::Element>(
    name: &str,
    a: &'a mut Option<PyReadwriteArray2<'_, T>>,
) -> PyResult<Option<&'a mut [T]>> {
    match a {
        Some(a) => {
            if a.shape()[1] != 4 {
                return Err(PyValueError::new_err(format!(
                    "{name} must have shape (num_envs, 4), got {:?}",
                    a.shape()
                )));
            }
            Ok(Some(a.as_slice_mut().map_err(|_| not_contiguous(name))?))
        }
        None => Ok(None),
    }
}

/// A shape as Python writes it: `(3,)`, `(3, 1)`, `()`.
pub(super) fn py_shape(shape: &[usize]) -> String {
    match shape {
        [d] => format!("({d},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
