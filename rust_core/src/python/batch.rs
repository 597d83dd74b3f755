//! `Batch`: the batch core (`crate::batch`) from Python.
//!
//! `Batch.step` borrows numpy arrays the caller owns (no copies, no allocation per step) and
//! releases the GIL while the Rust loop runs.

use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyString, PyTuple};

use super::config::PyTaskConfig;
use super::convert::{not_contiguous, py_shape, rw1, rw2, to_py};
use super::episode::{extras_from, extras_tuple, start_box, ExtrasTuple, StartBox};
use crate::batch::{Autoreset, Batch, BatchSnapshot, KernelIsa, Outputs};
use crate::control::{tracker_for, ActionMode};
use crate::dynamics::State;
use crate::error::Error;
use crate::task::{Outcome, OBS_DIM};

/// How many distinct (equal) string objects of each outcome name an `outcome_infos` array
/// cycles through. Slot i holds copy `i % NAME_COPIES`, so the reference count updates of
/// building and freeing the array are spread over several objects instead of one chain of
/// dependent updates to a single count (at 4096 envs, a fifth to a half less time than one
/// object per name, numpy's freeing of the array included, in timings on the 2-core Xeon).
const NAME_COPIES: usize = 4;

/// N episodes stepped in one call, with autoreset.
#[pyclass(module = "truck_env._core", name = "Batch")]
pub struct PyBatch {
    batch: Batch,
    /// Reused to widen float32 actions without allocating per step.
    scratch: Vec<f64>,
    /// The outcome names (`OUTCOMES`) as Python strings made once: `NAME_COPIES` equal but
    /// distinct string objects per outcome code (code `c`'s at `c * NAME_COPIES..`).
    names: Vec<Py<PyAny>>,
    /// The last two `outcome_infos` name arrays handed out (not `ended_only`): one whose
    /// every other reference is gone is refilled in place instead of making a new one.
    names_cache: [Option<Py<PyArray1<Py<PyAny>>>>; 2],
    names_next: usize,
}

/// Actions as numpy holds them: float64 is stepped in place, float32 widened first.
enum Actions<'a> {
    F64(&'a [f64]),
    F32(&'a [f32]),
}

impl PyBatch {
    /// A name array from `names_cache` that only the cache holds, of `n` slots, still a
    /// writeable, C-contiguous, 1-d object array owning its data (a caller may have changed
    /// its flags or shape while holding it).
    fn reusable_names<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> Option<Bound<'py, PyArray1<Py<PyAny>>>> {
        self.names_cache.iter().flatten().find_map(|a| {
            if a.get_refcnt(py) != 1 {
                return None;
            }
            let a = a.bind(py);
            // SAFETY: a live numpy array object (the cache holds a reference).
            let raw = unsafe { &*a.as_array_ptr() };
            let flags = numpy::npyffi::flags::NPY_ARRAY_WRITEABLE
                | numpy::npyffi::flags::NPY_ARRAY_C_CONTIGUOUS
                | numpy::npyffi::flags::NPY_ARRAY_OWNDATA;
            let ok = raw.flags & flags == flags
                && raw.base.is_null()
                && a.ndim() == 1
                && a.len() == n
                && a.strides() == [std::mem::size_of::<*mut pyo3::ffi::PyObject>() as isize];
            ok.then(|| a.clone())
        })
    }

    /// The step behind both `step` (caller-owned buffers) and `step_alloc` (new arrays), once
    /// each has checked its arguments its own way: float32 actions are widened into the
    /// scratch buffer (no allocation once it is large enough), then every env is stepped with
    /// the GIL released.
    fn step_into(
        &mut self,
        py: Python<'_>,
        actions: Actions<'_>,
        out: Outputs<'_>,
    ) -> PyResult<()> {
        let acts: &[f64] = match actions {
            Actions::F64(a) => a,
            Actions::F32(a) => {
                self.scratch.clear();
                self.scratch.extend(a.iter().map(|&v| v as f64));
                &self.scratch
            }
        };
        let batch = &mut self.batch;
        py.detach(move || batch.step(acts, out)).map_err(to_py)
    }
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (
        config, num_envs, action_mode = "steer", autoreset_mode = "next_step", flc_c_fll = None
    ))]
    fn new(
        py: Python<'_>,
        config: &PyTaskConfig,
        num_envs: usize,
        action_mode: &str,
        autoreset_mode: &str,
        flc_c_fll: Option<&str>,
    ) -> PyResult<Self> {
        let mode = ActionMode::from_name(action_mode).map_err(to_py)?;
        let auto = Autoreset::from_name(autoreset_mode).map_err(to_py)?;
        let batch = Batch::new(
            config.cfg,
            num_envs,
            mode,
            auto,
            tracker_for(mode, flc_c_fll).map_err(to_py)?,
        )
        .map_err(to_py)?;
        let names = Outcome::ALL
            .iter()
            .flat_map(|o| {
                (0..NAME_COPIES).map(move |_| PyString::new(py, o.name()).into_any().unbind())
            })
            .collect();
        Ok(PyBatch {
            batch,
            scratch: Vec::new(),
            names,
            names_cache: [None, None],
            names_next: 0,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }
    #[getter]
    fn action_mode(&self) -> &'static str {
        self.batch.mode().name()
    }
    #[getter]
    fn autoreset_mode(&self) -> &'static str {
        self.batch.autoreset().name()
    }
    #[getter]
    fn config(&self) -> PyTaskConfig {
        PyTaskConfig {
            cfg: *self.batch.config(),
        }
    }
    /// Batches at least this large are stepped on several threads.
    #[getter]
    fn get_parallel_threshold(&self) -> usize {
        self.batch.parallel_threshold()
    }
    #[setter]
    fn set_parallel_threshold(&mut self, n: usize) {
        self.batch.set_parallel_threshold(n);
    }
    /// On (the default): large batches time threaded against serial stepping now and then
    /// and keep the faster. Off: they always run threaded. Results are identical either way.
    #[getter]
    fn get_autotune(&self) -> bool {
        self.batch.autotune()
    }
    #[setter]
    fn set_autotune(&mut self, on: bool) {
        self.batch.set_autotune(on);
    }
    /// The build of the vectorised kernel that steps: `"baseline"` (SSE2), `"avx2"` or
    /// `"avx512"`; by default the widest this CPU has (`BATCH_KERNEL`). Setting one the CPU
    /// lacks raises `ValueError`. Results are the same bits with every build.
    #[getter]
    fn get_kernel(&self) -> &'static str {
        self.batch.kernel().name()
    }
    #[setter]
    fn set_kernel(&mut self, name: &str) -> PyResult<()> {
        let isa = KernelIsa::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "unknown kernel {name:?}: allowed baseline, avx2, avx512"
                ))
            })?;
        self.batch.set_kernel(isa).map_err(to_py)
    }

    /// Reseeds env i's reset RNG with `seeds[i]`, exactly as `Episode.seed`.
    fn seed(&mut self, seeds: Vec<u64>) -> PyResult<()> {
        self.batch.seed(&seeds).map_err(to_py)
    }

    /// Reseeds the reset RNGs of the envs at `indices` only (`seeds[k]` for `indices[k]`).
    fn seed_at(&mut self, indices: Vec<usize>, seeds: Vec<u64>) -> PyResult<()> {
        if indices.len() != seeds.len() {
            return Err(PyValueError::new_err(
                "indices and seeds must have the same length",
            ));
        }
        let n = self.batch.len();
        if let Some(&i) = indices.iter().find(|&&i| i >= n) {
            return Err(PyValueError::new_err(format!(
                "env index {i} out of range for {n} envs"
            )));
        }
        for (&i, &s) in indices.iter().zip(&seeds) {
            self.batch.seed_one(i, s);
        }
        Ok(())
    }

    /// Starts a new episode in every env: from `states` (shape (N, 4), degrees) if given, else
    /// drawn from each env's RNG, from the box `start` (`(x, y, alpha, beta)` of `(lo, hi)`,
    /// for these episodes only) if given, else from the configured box. Writes the
    /// observations (and optionally the states in degrees and the step counts) into the given
    /// arrays.
    #[pyo3(signature = (obs, state = None, steps = None, *, states = None, start = None))]
    fn reset(
        &mut self,
        obs: PyReadwriteArray2<'_, f32>,
        mut state: Option<PyReadwriteArray2<'_, f64>>,
        mut steps: Option<PyReadwriteArray1<'_, i64>>,
        states: Option<PyReadonlyArray2<'_, f64>>,
        start: Option<StartBox>,
    ) -> PyResult<()> {
        match (states, start) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "reset takes states or a start box, not both",
                ))
            }
            (Some(s), None) => {
                let s = s.as_slice().map_err(|_| not_contiguous("states"))?;
                self.batch.reset_to(s).map_err(to_py)?;
            }
            (None, Some(b)) => self.batch.reset_random_in(&start_box(b)).map_err(to_py)?,
            (None, None) => self.batch.reset_random(),
        }
        let mut o = Some(obs);
        let o = rw2("obs", &mut o)?.expect("given");
        let sd = rw2("state", &mut state)?;
        let st = rw1("steps", &mut steps)?;
        self.batch.write_obs(o, sd, st).map_err(to_py)
    }

    /// One step of every env. `actions`: float64 or float32, shape (N,) (or (N, 1)),
    /// normalised. Writes into the given arrays; `final_*` rows are written for envs whose
    /// episode ended in a same-step-autoreset step. Releases the GIL.
    #[pyo3(signature = (
        actions, obs, rewards, terminated, truncated, outcomes,
        state = None, steps = None, final_obs = None, final_state = None, final_steps = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut outcomes: PyReadwriteArray1<'_, u8>,
        mut state: Option<PyReadwriteArray2<'_, f64>>,
        mut steps: Option<PyReadwriteArray1<'_, i64>>,
        mut final_obs: Option<PyReadwriteArray2<'_, f32>>,
        mut final_state: Option<PyReadwriteArray2<'_, f64>>,
        mut final_steps: Option<PyReadwriteArray1<'_, i64>>,
    ) -> PyResult<()> {
        // Actions: float64 borrowed as is, float32 widened by `step_into`.
        let ro64: PyReadonlyArray1<'_, f64>;
        let ro32: PyReadonlyArray1<'_, f32>;
        let acts = if let Ok(a) = actions.cast::<PyArray1<f64>>() {
            ro64 = a.readonly();
            Actions::F64(ro64.as_slice().map_err(|_| not_contiguous("actions"))?)
        } else if let Ok(a) = actions.cast::<PyArray2<f64>>() {
            ro64 = a
                .reshape([a.len()])
                .map_err(|_| PyValueError::new_err("actions must have shape (num_envs,)"))?
                .readonly();
            Actions::F64(ro64.as_slice().map_err(|_| not_contiguous("actions"))?)
        } else {
            let arr = actions
                .cast::<numpy::PyUntypedArray>()
                .map_err(|_| PyValueError::new_err("actions must be a numpy array"))?;
            if arr.ndim() == 0 || arr.ndim() > 2 || (arr.ndim() == 2 && arr.shape()[1] != 1) {
                return Err(PyValueError::new_err(format!(
                    "actions must have shape (num_envs,) or (num_envs, 1), got shape {}",
                    py_shape(arr.shape())
                )));
            }
            let flat = arr.call_method1("reshape", (-1,))?;
            let a32 = flat.cast::<PyArray1<f32>>().map_err(|_| {
                PyValueError::new_err("actions must be a float64 or float32 numpy array")
            })?;
            ro32 = a32.readonly();
            Actions::F32(ro32.as_slice().map_err(|_| not_contiguous("actions"))?)
        };
        let mut o = Some(obs);
        let out = Outputs {
            obs: rw2("obs", &mut o)?.expect("given"),
            rewards: rewards
                .as_slice_mut()
                .map_err(|_| not_contiguous("rewards"))?,
            terminated: terminated
                .as_slice_mut()
                .map_err(|_| not_contiguous("terminated"))?,
            truncated: truncated
                .as_slice_mut()
                .map_err(|_| not_contiguous("truncated"))?,
            outcomes: outcomes
                .as_slice_mut()
                .map_err(|_| not_contiguous("outcomes"))?,
            state_deg: rw2("state", &mut state)?,
            steps: rw1("steps", &mut steps)?,
            final_obs: rw2("final_obs", &mut final_obs)?,
            final_state_deg: rw2("final_state", &mut final_state)?,
            final_steps: rw1("final_steps", &mut final_steps)?,
        };
        self.step_into(py, acts, out)
    }

    /// One step of every env into freshly allocated arrays (the fast path of the Python
    /// adapters). `actions`: a C-contiguous float32 or float64 numpy array of shape (N,) or
    /// (N, 1); anything else raises `TypeError` (convert first). Returns
    /// `(obs, rewards, terminated, truncated, outcomes, state, steps, n_done, final_obs,
    /// final_state, final_steps)`; the `final_*` arrays are `None` in next-step mode and hold
    /// meaningful rows only where an episode ended. Releases the GIL.
    #[allow(clippy::type_complexity)]
    fn step_alloc<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let n = self.batch.len();
        let arr = actions.cast::<numpy::PyUntypedArray>().map_err(|_| {
            PyTypeError::new_err("actions must be a float32 or float64 numpy array")
        })?;
        let shape = arr.shape();
        let shape_ok = match shape {
            [m] => *m == n,
            [m, 1] => *m == n,
            _ => false,
        };
        if !shape_ok {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({n}, 1) or ({n},), got shape {}",
                py_shape(shape)
            )));
        }
        if !arr.is_c_contiguous() {
            return Err(PyTypeError::new_err("actions must be C-contiguous"));
        }
        let ro64;
        let ro32;
        let acts = if let Ok(a) = actions.cast::<PyArrayDyn<f64>>() {
            ro64 = a.readonly();
            Actions::F64(ro64.as_slice().map_err(|_| not_contiguous("actions"))?)
        } else if let Ok(a) = actions.cast::<PyArrayDyn<f32>>() {
            ro32 = a.readonly();
            Actions::F32(ro32.as_slice().map_err(|_| not_contiguous("actions"))?)
        } else {
            return Err(PyTypeError::new_err(
                "actions must be a float32 or float64 numpy array",
            ));
        };
        let same = self.batch.autoreset() == Autoreset::SameStep;
        // SAFETY (uninitialised arrays): `Batch::step` writes every element of these seven
        // arrays (or fails, and then they are dropped unread).
        let (obs, rew, term, trunc, codes, state, steps) = unsafe {
            (
                PyArray2::<f32>::new(py, [n, OBS_DIM], false),
                PyArray1::<f64>::new(py, n, false),
                PyArray1::<bool>::new(py, n, false),
                PyArray1::<bool>::new(py, n, false),
                PyArray1::<u8>::new(py, n, false),
                PyArray2::<f64>::new(py, [n, 4], false),
                PyArray1::<i64>::new(py, n, false),
            )
        };
        let fin = if same {
            Some((
                PyArray2::<f32>::zeros(py, [n, OBS_DIM], false),
                PyArray2::<f64>::zeros(py, [n, 4], false),
                PyArray1::<i64>::zeros(py, n, false),
            ))
        } else {
            None
        };
        // SAFETY: the arrays were just created here, are C-contiguous and no other reference
        // to them exists yet, so these are the only views of their data.
        let n_done = unsafe {
            let (fo, fs, fsn) = match &fin {
                Some((a, b, c)) => (
                    Some(a.as_slice_mut().expect("contiguous")),
                    Some(b.as_slice_mut().expect("contiguous")),
                    Some(c.as_slice_mut().expect("contiguous")),
                ),
                None => (None, None, None),
            };
            let term_s = term.as_slice_mut().expect("contiguous");
            let trunc_s = trunc.as_slice_mut().expect("contiguous");
            let out = Outputs {
                obs: obs.as_slice_mut().expect("contiguous"),
                rewards: rew.as_slice_mut().expect("contiguous"),
                terminated: &mut *term_s,
                truncated: &mut *trunc_s,
                outcomes: codes.as_slice_mut().expect("contiguous"),
                state_deg: Some(state.as_slice_mut().expect("contiguous")),
                steps: Some(steps.as_slice_mut().expect("contiguous")),
                final_obs: fo,
                final_state_deg: fs,
                final_steps: fsn,
            };
            self.step_into(py, acts, out)?;
            term_s
                .iter()
                .zip(trunc_s.iter())
                .filter(|(a, b)| **a || **b)
                .count()
        };
        let none = py.None();
        let (fo, fs, fsn) = match fin {
            Some((a, b, c)) => (a.into_any(), b.into_any(), c.into_any()),
            None => (
                none.bind(py).clone(),
                none.bind(py).clone(),
                none.bind(py).clone(),
            ),
        };
        PyTuple::new(
            py,
            [
                obs.into_any(),
                rew.into_any(),
                term.into_any(),
                trunc.into_any(),
                codes.into_any(),
                state.into_any(),
                steps.into_any(),
                n_done.into_pyobject(py)?.into_any(),
                fo,
                fs,
                fsn,
            ],
        )
    }

    /// The outcome infos of a step's `codes` (outcome codes, as `step` writes them):
    /// `(names, is_success, ended)`. `names` is an object array of the same length that no
    /// other code holds, `OUTCOMES[code]` for each env, or, with `ended_only`, `None` where
    /// the code is 0 (running); `is_success` (code 1, docked) and `ended` (code not 0) are
    /// fresh bool arrays, both `None` when no code is nonzero. All made in one pass.
    ///
    /// Without `ended_only`, `names` is one of the two arrays this method returned last
    /// when every reference to it is gone (its reference count is the batch's own, so no
    /// code can see it change), refilled in place where its slots differ (any object a
    /// caller wrote in is replaced too); otherwise a new array. At 4096 envs this saves
    /// about a fifth of a `steer` vector step: the slots of the episodes that did not end
    /// keep their objects.
    #[pyo3(signature = (codes, ended_only = false))]
    #[allow(clippy::type_complexity)]
    fn outcome_infos<'py>(
        &mut self,
        py: Python<'py>,
        codes: PyReadonlyArray1<'py, u8>,
        ended_only: bool,
    ) -> PyResult<(
        Bound<'py, PyArray1<Py<PyAny>>>,
        Option<Bound<'py, PyArray1<bool>>>,
        Option<Bound<'py, PyArray1<bool>>>,
    )> {
        let codes = codes.as_slice().map_err(|_| not_contiguous("codes"))?;
        let max = codes.iter().copied().max().unwrap_or(0);
        if max as usize >= Outcome::ALL.len() {
            return Err(PyValueError::new_err(format!("unknown outcome code {max}")));
        }
        let n = codes.len();
        let none = py.None();
        let mut table = [none.as_ptr(); Outcome::ALL.len() * NAME_COPIES];
        for (k, name) in self.names.iter().enumerate() {
            if !(ended_only && k < NAME_COPIES) {
                table[k] = name.as_ptr();
            }
        }
        // SAFETY: a new C-contiguous array of `n` object slots, which no other code sees yet;
        // each slot is written once, over the null pointer numpy initialised it with (an
        // object dtype needs init, so `PyArray_NewFromDescr` zeroes it and does not fill in
        // `None`; rust-numpy's `PyArray::from_slice` writes over it alike), with a pointer to
        // an object that `self` or `none` keeps alive and whose count is raised for the new
        // reference, so nothing is leaked or freed twice.
        let reuse = if ended_only {
            None
        } else {
            self.reusable_names(py, n)
        };
        let names = if let Some(array) = reuse {
            // SAFETY: `reusable_names` checked that no other reference to `array` exists, that
            // it is a writeable, C-contiguous, 1-d object array of `n` slots owning its data;
            // each slot holds a valid reference (numpy keeps object arrays so), which is
            // replaced by a new reference to an object `self` or `none` keeps alive, and the
            // old one released after the loop (a release may run arbitrary code).
            unsafe {
                let data = array.data().cast::<*mut pyo3::ffi::PyObject>();
                let mut old = Vec::new();
                for (i, &c) in codes.iter().enumerate() {
                    let obj = table[c as usize * NAME_COPIES + i % NAME_COPIES];
                    let have = data.add(i).read();
                    if have != obj {
                        pyo3::ffi::Py_INCREF(obj);
                        data.add(i).write(obj);
                        old.push(have);
                    }
                }
                for o in old {
                    pyo3::ffi::Py_XDECREF(o);
                }
            }
            array
        } else {
            // SAFETY: see the comment above this block.
            let array = unsafe {
                let array = PyArray1::<Py<PyAny>>::new(py, n, false);
                let data = array.data().cast::<*mut pyo3::ffi::PyObject>();
                for (i, &c) in codes.iter().enumerate() {
                    let obj = table[c as usize * NAME_COPIES + i % NAME_COPIES];
                    pyo3::ffi::Py_INCREF(obj);
                    data.add(i).write(obj);
                }
                array
            };
            if !ended_only {
                self.names_cache[self.names_next] = Some(array.clone().unbind());
                self.names_next ^= 1;
            }
            array
        };
        if max == 0 {
            return Ok((names, None, None));
        }
        // SAFETY (uninitialised arrays): every element is written below.
        let (success, ended) = unsafe {
            let success = PyArray1::<bool>::new(py, n, false);
            let ended = PyArray1::<bool>::new(py, n, false);
            let (s, e) = (
                success.as_slice_mut().expect("contiguous"),
                ended.as_slice_mut().expect("contiguous"),
            );
            for ((s, e), &c) in s.iter_mut().zip(e.iter_mut()).zip(codes) {
                *s = c == Outcome::Docked as u8;
                *e = c != Outcome::Running as u8;
            }
            (success, ended)
        };
        Ok((names, Some(success), Some(ended)))
    }

    /// The states, shape (N, 4): `(x, y, alpha_deg, beta_deg)`.
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.batch.len();
        let mut a = numpy::ndarray::Array2::<f64>::zeros((n, 4));
        for (i, mut row) in a.rows_mut().into_iter().enumerate() {
            let d = self.batch.state(i).to_degrees();
            for k in 0..4 {
                row[k] = d[k];
            }
        }
        PyArray2::from_owned_array(py, a)
    }

    /// Each env's rig in its current episode, shape (N, 3): `(v, cab_length,
    /// trailer_length)` (drawn at its reset when the config randomises it).
    fn params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.batch.len();
        let mut a = numpy::ndarray::Array2::<f64>::zeros((n, 3));
        for (i, mut row) in a.rows_mut().into_iter().enumerate() {
            let p = self.batch.params(i);
            row[0] = p.v;
            row[1] = p.cab_length;
            row[2] = p.trailer_length;
        }
        PyArray2::from_owned_array(py, a)
    }

    /// Writes the last observations (N, 4) into `obs` (noisy with the config's `obs_noise`).
    fn observe(&self, mut obs: PyReadwriteArray2<'_, f32>) -> PyResult<()> {
        if obs.shape()[1] != OBS_DIM {
            return Err(PyValueError::new_err("obs must have shape (num_envs, 4)"));
        }
        let o = obs.as_slice_mut().map_err(|_| not_contiguous("obs"))?;
        self.batch.write_obs(o, None, None).map_err(to_py)
    }

    /// Steps taken in each env's current episode.
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.batch.steps())
    }

    /// Each env's last outcome code (0 running, 1 docked, 2 missed, 3 jackknifed,
    /// 4 out_of_bounds, 5 truncated).
    fn outcomes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        let v: Vec<u8> = self.batch.outcomes().iter().map(|&o| o as u8).collect();
        PyArray1::from_vec(py, v)
    }

    /// Everything `step` and `reset` depend on, as a picklable tuple.
    #[allow(clippy::type_complexity)]
    fn snapshot<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Vec<(f64, f64, f64, f64)>,
        Vec<u32>,
        Vec<u8>,
        bool,
        Bound<'py, PyBytes>,
        Vec<u128>,
        Vec<ExtrasTuple>,
    ) {
        let s = self.batch.snapshot();
        let seeds: Vec<u8> = s.rng_seeds.iter().flatten().copied().collect();
        (
            s.states
                .iter()
                .map(|s| (s.x, s.y, s.alpha, s.beta))
                .collect(),
            s.steps,
            s.outcomes.iter().map(|&o| o as u8).collect(),
            s.started,
            PyBytes::new(py, &seeds),
            s.rng_word_pos,
            s.extras.iter().map(extras_tuple).collect(),
        )
    }

    #[allow(clippy::type_complexity)]
    fn restore(
        &mut self,
        snap: (
            Vec<(f64, f64, f64, f64)>,
            Vec<u32>,
            Vec<u8>,
            bool,
            Vec<u8>,
            Vec<u128>,
            Vec<ExtrasTuple>,
        ),
    ) -> PyResult<()> {
        let (states, steps, codes, started, seeds, word_pos, extras) = snap;
        let outcomes = codes
            .iter()
            .map(|&c| {
                Outcome::from_code(c)
                    .ok_or_else(|| to_py(Error::Restore(format!("unknown outcome code {c}"))))
            })
            .collect::<PyResult<Vec<_>>>()?;
        if seeds.len() % 32 != 0 {
            return Err(to_py(Error::Restore(
                "the RNG seeds must be 32 bytes each".into(),
            )));
        }
        let rng_seeds = seeds
            .chunks_exact(32)
            .map(|c| c.try_into().expect("32 bytes"))
            .collect();
        self.batch
            .restore(&BatchSnapshot {
                states: states
                    .into_iter()
                    .map(|(x, y, alpha, beta)| State { x, y, alpha, beta })
                    .collect(),
                steps,
                outcomes,
                started,
                rng_seeds,
                rng_word_pos: word_pos,
                extras: extras.into_iter().map(extras_from).collect(),
            })
            .map_err(to_py)
    }
}
