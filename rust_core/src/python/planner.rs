//! `Planner`: the reference planner (`crate::planner`) from Python.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rayon::prelude::*;

use super::config::PyTaskConfig;
use super::convert::{py_shape, to_py};
use crate::batch::{run_episodes_with, PARALLEL_THRESHOLD};
use crate::control::{tracker_for, ActionMode};
use crate::dynamics::State;
use crate::fuzzy::Engine;
use crate::infeasible::{self, Limits, Steering, TableSpec, TrackerBound, ValueTable};
use crate::planner::{Follower, Plan, Planner, Settings};
use crate::task::OBS_DIM;

/// The planner for one task and action mode; `act` is its policy on observations.
#[pyclass(module = "truck_env._core", name = "Planner")]
pub struct PyPlanner {
    follower: Follower,
    /// The inner loop's engine (setpoint mode), for the infeasibility bound.
    flc_c: Option<Engine>,
    bound: std::sync::OnceLock<Option<TrackerBound>>,
    table: std::sync::Mutex<Option<std::sync::Arc<ValueTable>>>,
}

/// `(steps, cell_alpha_deg, cell_beta_deg, piece_deg)` of a value table, from Python.
type PySpec = (u32, f64, f64, f64);

/// Coached actions (n, 1) and whether each row was coached (n,).
type CoachTuple<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<bool>>);

type PlanTuple<'py> = (Bound<'py, PyArray1<f64>>, &'static str, f64, u64);

fn plan_tuple<'py>(py: Python<'py>, p: Plan) -> PlanTuple<'py> {
    (
        PyArray1::from_vec(py, p.actions),
        p.outcome.name(),
        p.value,
        p.rollouts,
    )
}

impl PyPlanner {
    fn planner(&self) -> &Planner {
        self.follower.planner()
    }

    fn start(&self, (x, y, a, b): (f64, f64, f64, f64)) -> PyResult<State> {
        self.planner()
            .config()
            .initial_state(x, y, a, b)
            .map_err(to_py)
    }

    /// The steering the mode can produce, for the infeasibility proofs (FLC_C's bound built
    /// on first use).
    fn steering(&self) -> PyResult<Steering<'_>> {
        let Some(engine) = &self.flc_c else {
            return Ok(Steering::Free);
        };
        match self.bound.get_or_init(|| TrackerBound::new(engine)) {
            Some(b) => Ok(Steering::Setpoint(b)),
            None => Err(PyValueError::new_err(
                "FLC_C must have one input and one output for infeasibility proofs",
            )),
        }
    }

    /// The value table `spec` of the setpoint mode's proofs (the last one built is kept);
    /// none without a spec or in steer mode.
    fn table(
        &self,
        py: Python<'_>,
        spec: Option<PySpec>,
    ) -> PyResult<Option<std::sync::Arc<ValueTable>>> {
        let Some((steps, cell_alpha, cell_beta, piece)) = spec else {
            return Ok(None);
        };
        let spec = TableSpec {
            steps,
            cell_alpha,
            cell_beta,
            piece,
        };
        if !spec.is_valid() {
            return Err(PyValueError::new_err(format!(
                "invalid value table {spec:?}: cells of at least 0.001 degrees, at most 2e7 \
                 of them, at most 200 steps"
            )));
        }
        let steering = self.steering()?;
        if matches!(steering, Steering::Free) {
            return Ok(None);
        }
        let kept = self.table.lock().unwrap_or_else(|e| e.into_inner()).clone();
        if let Some(t) = kept.filter(|t| t.spec() == spec) {
            return Ok(Some(t));
        }
        // Built without the lock held: the GIL is released meanwhile.
        let cfg = *self.planner().config();
        let t = std::sync::Arc::new(py.detach(|| ValueTable::new(&cfg, steering, spec)));
        *self.table.lock().unwrap_or_else(|e| e.into_inner()) = Some(t.clone());
        Ok(Some(t))
    }

    fn limit(&self, max_steps: Option<u32>) -> PyResult<u32> {
        match max_steps {
            Some(0) => Err(PyValueError::new_err(
                "invalid max_steps = 0: allowed an integer >= 1",
            )),
            Some(m) => Ok(m),
            None => Ok(self.planner().config().max_steps),
        }
    }
}

#[pymethods]
impl PyPlanner {
    #[new]
    #[pyo3(signature = (config, action_mode = "steer", flc_c_fll = None, seed = 0, budget = 20000))]
    fn new(
        config: &PyTaskConfig,
        action_mode: &str,
        flc_c_fll: Option<&str>,
        seed: u64,
        budget: u32,
    ) -> PyResult<Self> {
        let mode = ActionMode::from_name(action_mode).map_err(to_py)?;
        let tracker = tracker_for(mode, flc_c_fll).map_err(to_py)?;
        let planner =
            Planner::new(config.cfg, mode, tracker, Settings { seed, budget }).map_err(to_py)?;
        let flc_c = match mode {
            ActionMode::Steer => None,
            _ => Some(match flc_c_fll {
                Some(text) => Engine::from_fll(text).map_err(to_py)?,
                None => crate::control::default_flc_c(),
            }),
        };
        Ok(PyPlanner {
            follower: Follower::new(planner),
            flc_c,
            bound: std::sync::OnceLock::new(),
            table: std::sync::Mutex::new(None),
        })
    }

    /// Searches a plan from the exact start `(x, y, alpha_deg, beta_deg)` with at most
    /// `max_steps` steps (the config's limit by default). Returns
    /// `(actions, outcome, value, rollouts)`.
    #[pyo3(signature = (state, max_steps = None))]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        state: (f64, f64, f64, f64),
        max_steps: Option<u32>,
    ) -> PyResult<PlanTuple<'py>> {
        let s = self.start(state)?;
        let m = self.limit(max_steps)?;
        let p = self.planner();
        let plan = py.detach(|| p.plan(&s, m));
        Ok(plan_tuple(py, plan))
    }

    /// `plan` for every row of `states` (n, 4), in parallel; a list of its tuples.
    #[pyo3(signature = (states, max_steps = None))]
    fn plan_many<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f64>,
        max_steps: Option<u32>,
    ) -> PyResult<Vec<PlanTuple<'py>>> {
        if states.shape()[1] != 4 {
            return Err(PyValueError::new_err(format!(
                "states must have shape (n, 4), got {}",
                py_shape(states.shape())
            )));
        }
        let a = states.as_array();
        let starts = a
            .rows()
            .into_iter()
            .map(|r| self.start((r[0], r[1], r[2], r[3])))
            .collect::<PyResult<Vec<State>>>()?;
        let m = self.limit(max_steps)?;
        let p = self.planner();
        let plans: Vec<Plan> = py.detach(|| starts.par_iter().map(|s| p.plan(s, m)).collect());
        Ok(plans.into_iter().map(|p| plan_tuple(py, p)).collect())
    }

    /// The policy: actions (n, 1) float32 for observations (n, 4) float32, following the plans
    /// of the previous call's observations where they continue.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let a = obs.as_array();
        if a.shape()[1] != OBS_DIM {
            return Err(PyValueError::new_err(format!(
                "observations must have shape (n, {OBS_DIM}), got {}",
                py_shape(a.shape())
            )));
        }
        if a.iter().any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err("observations must be finite"));
        }
        let n = a.shape()[0];
        let states: Vec<State> = a
            .rows()
            .into_iter()
            .map(|r| self.follower.state_of(&[r[0], r[1], r[2], r[3]]))
            .collect();
        let f = &mut self.follower;
        let out = py.detach(|| f.act(&states));
        let out: Vec<f32> = out.into_iter().map(|v| v as f32).collect();
        PyArray1::from_vec(py, out).reshape([n, 1])
    }

    /// Coached labels (`crate::planner::Planner::coach`): for observations (n, 4) float32
    /// and the learner's actions `near` (n, 1) float32 there, the first action (n, 1) float32
    /// of the docking law (margin at least `min_margin`) nearest the learner's, else of a full
    /// plan, and whether each row was coached, (n,) bool. Rows in parallel; the plans being
    /// followed are untouched.
    #[pyo3(signature = (obs, near, min_margin = 0.0))]
    fn coach<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        near: PyReadonlyArray2<'py, f32>,
        min_margin: f64,
    ) -> PyResult<CoachTuple<'py>> {
        let a = obs.as_array();
        let b = near.as_array();
        if a.shape()[1] != OBS_DIM {
            return Err(PyValueError::new_err(format!(
                "observations must have shape (n, {OBS_DIM}), got {}",
                py_shape(a.shape())
            )));
        }
        let n = a.shape()[0];
        if b.shape() != [n, 1] {
            return Err(PyValueError::new_err(format!(
                "near must have shape ({n}, 1), got {}",
                py_shape(b.shape())
            )));
        }
        if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(
                "observations and near must be finite",
            ));
        }
        if !min_margin.is_finite() {
            return Err(PyValueError::new_err(format!(
                "invalid min_margin = {min_margin}: allowed a finite number"
            )));
        }
        let rows: Vec<(State, f64)> = a
            .rows()
            .into_iter()
            .zip(b.iter())
            .map(|(r, &v)| {
                let s = self.follower.state_of(&[r[0], r[1], r[2], r[3]]);
                (s, (v as f64).clamp(-1.0, 1.0))
            })
            .collect();
        let p = self.planner();
        let m = p.config().max_steps;
        let out: Vec<(f64, bool)> = py.detach(|| {
            rows.par_iter()
                .map(|(s, v)| p.coach(s, *v, min_margin, m))
                .collect()
        });
        let acts: Vec<f32> = out.iter().map(|&(v, _)| v as f32).collect();
        let coached: Vec<bool> = out.iter().map(|&(_, c)| c).collect();
        Ok((
            PyArray1::from_vec(py, acts).reshape([n, 1])?,
            PyArray1::from_vec(py, coached),
        ))
    }

    /// Whole episodes in Rust, one from every case (`cases`, (n, 4), degrees) of an env under
    /// `config` in `action_mode` (inner FLC_C from `flc_c_fll`, as `Batch`), this planner
    /// acting on the running envs each step exactly as `act` does when the per-step vector
    /// runner calls it (the plans it follows carry over, as between `act` calls). Returns
    /// `FuzzyPolicy.run_episodes`'s tuple; `seeds` as there.
    #[pyo3(signature = (
        config, cases, action_mode, flc_c_fll = None, record_paths = false,
        parallel_threshold = PARALLEL_THRESHOLD, seeds = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn run_episodes<'py>(
        &mut self,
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
        let f = &mut self.follower;
        let cfg = config.cfg;
        let recs = py
            .detach(|| {
                let mut states = Vec::new();
                let mut rows = Vec::new();
                let act = |obs: &[f32], live: &[bool], actions: &mut [f64]| {
                    states.clear();
                    rows.clear();
                    for (k, (o, &l)) in obs.chunks_exact(OBS_DIM).zip(live).enumerate() {
                        actions[k] = 0.0;
                        if l {
                            states.push(f.state_of(&[o[0], o[1], o[2], o[3]]));
                            rows.push(k);
                        }
                    }
                    // As `act` hands them to Python: float32 (exact: multiples of 1/16384).
                    for (&k, a) in rows.iter().zip(f.act(&states)) {
                        actions[k] = a as f32 as f64;
                    }
                    Ok(())
                };
                run_episodes_with(
                    cfg,
                    mode,
                    tracker,
                    act,
                    flat,
                    seeds.as_deref(),
                    record_paths,
                    parallel_threshold,
                )
            })
            .map_err(to_py)?;
        super::records::records_tuple(py, &recs, record_paths)
    }

    /// A proof (`crate::infeasible`) that no action sequence of the planner's mode docks from
    /// the exact start (steer: any steering within +-30 degrees; setpoint: FLC_C's steering
    /// for setpoints within +-30 degrees), looking at most `depth` steps ahead and visiting at
    /// most `nodes` nodes; `None` if none is found.
    ///
    /// `table`, `(steps, cell_alpha_deg, cell_beta_deg, piece_deg)`, adds the leaves of a value
    /// table (`crate::infeasible::ValueTable`, setpoint mode only; built once and kept).
    #[pyo3(signature = (state, depth = 8, nodes = 200000, table = None))]
    fn prove_infeasible(
        &self,
        py: Python<'_>,
        state: (f64, f64, f64, f64),
        depth: u32,
        nodes: u64,
        table: Option<PySpec>,
    ) -> PyResult<Option<String>> {
        let s = self.start(state)?;
        let cfg = *self.planner().config();
        let lim = Limits {
            depth,
            nodes,
            ..Limits::default()
        };
        let steering = self.steering()?;
        let table = self.table(py, table)?;
        Ok(py.detach(|| infeasible::prove_with(&cfg, &s, lim, steering, table.as_deref())))
    }

    /// Rechecks an infeasibility proof from the exact start, under the planner's mode (and
    /// the value table `table`, as for `prove_infeasible`).
    #[pyo3(signature = (state, proof, table = None))]
    fn check_infeasible(
        &self,
        py: Python<'_>,
        state: (f64, f64, f64, f64),
        proof: &str,
        table: Option<PySpec>,
    ) -> PyResult<bool> {
        let s = self.start(state)?;
        let cfg = *self.planner().config();
        let steering = self.steering()?;
        let table = self.table(py, table)?;
        Ok(py.detach(|| infeasible::check_with(&cfg, &s, proof, steering, table.as_deref())))
    }

    /// Forgets the plans being followed.
    fn reset(&mut self) {
        self.follower.clear();
    }

    /// Full searches `act` has run.
    #[getter]
    fn searches(&self) -> u64 {
        self.follower.searches
    }
    #[getter]
    fn action_mode(&self) -> &'static str {
        self.planner().mode().name()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.planner().settings().seed
    }
    #[getter]
    fn budget(&self) -> u32 {
        self.planner().settings().budget
    }
    #[getter]
    fn n_laws(&self) -> usize {
        self.planner().laws().len()
    }
}
