//! N episodes stepped in one call, with autoreset.
//!
//! [`Batch`] holds N rigs in structure-of-arrays form and steps them all with one call that
//! writes observations, rewards, flags and outcome codes into caller-owned buffers: no
//! allocation per step. The per-env work is exactly [`Episode::step`](crate::task::Episode)'s:
//! it calls the same [`controls`], [`judge`], [`observe`], [`potential`], [`terminal_bonus`],
//! [`sample_state`] and [`action_to_deg`], and [`step_in_range`], which is `dynamics::step`
//! bit for bit on an episode's states, so env `i` seeded with `s` reproduces, bit for bit, a
//! single `Episode` seeded with `s` and reset whenever its episode ends. The dynamics of 64
//! envs at a time run as one vectorised loop.
//!
//! Autoreset follows Gymnasium 1.x:
//! - [`Autoreset::NextStep`]: an env whose episode ended in the previous step is reset by this
//!   step; its action is ignored, its reward is 0, its flags are false and its outcome code is
//!   `Running`.
//! - [`Autoreset::SameStep`]: an env whose episode ends in this step is reset within it; the
//!   returned observation is the new episode's first, and the terminal observation, state and
//!   step count go to the `final_*` buffers.
//!
//! Above [`Batch::parallel_threshold`] envs (default [`PARALLEL_THRESHOLD`]) the work is split
//! across rayon's threads; every env is independent, so results do not depend on the split.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

use crate::dynamics::{step_in_range, Model, State};
use crate::error::{Error, Result};
use crate::task::{
    action_to_deg, check_tracker, controls, judge, observe, potential, reward, sample_state,
    start_of_step, terminal_bonus, ActionMode, Outcome, SetpointTracker, TaskConfig, MAX_ANGLE_DEG,
    OBS_DIM,
};

/// Batches at least this large are stepped on several threads by default.
pub const PARALLEL_THRESHOLD: usize = 1024;
/// Smallest number of envs one thread gets.
const MIN_CHUNK: usize = 256;
/// Auto-tuning: every `RETUNE` large steps, `PROBE` of them alternate between threaded and
/// serial stepping, and the faster is kept (the results are identical either way).
const RETUNE: u32 = 4096;
const PROBE: u32 = 8;

/// Chooses between threaded and serial stepping by timing both now and then: on machines
/// whose cores share one physical core (or are busy), threads only add overhead.
#[derive(Clone, Debug, Default)]
struct Tuner {
    calls: u32,
    best_par: u64,
    best_ser: u64,
    use_par: bool,
}

impl Tuner {
    /// Whether this call should run threaded, and whether it is a timed probe.
    fn choose(&mut self) -> (bool, bool) {
        let k = self.calls % RETUNE;
        if k == 0 {
            self.best_par = u64::MAX;
            self.best_ser = u64::MAX;
        }
        if k < PROBE {
            (k % 2 == 0, true)
        } else {
            (self.use_par, false)
        }
    }

    fn record(&mut self, par: bool, probe: bool, ns: u64) {
        if probe {
            let b = if par {
                &mut self.best_par
            } else {
                &mut self.best_ser
            };
            *b = (*b).min(ns);
            if self.calls % RETUNE == PROBE - 1 {
                self.use_par = self.best_par < self.best_ser;
            }
        }
        self.calls = self.calls.wrapping_add(1);
    }
}

/// Gymnasium 1.x's two autoreset conventions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Autoreset {
    /// Reset in the step after the one that ended the episode (Gymnasium's default).
    #[default]
    NextStep,
    /// Reset within the step that ended the episode.
    SameStep,
}

impl Autoreset {
    pub fn name(self) -> &'static str {
        match self {
            Autoreset::NextStep => "next_step",
            Autoreset::SameStep => "same_step",
        }
    }

    /// `"next_step"` or `"same_step"` (Gymnasium's `AutoresetMode` values).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "next_step" => Ok(Autoreset::NextStep),
            "same_step" => Ok(Autoreset::SameStep),
            other => Err(Error::UnknownName {
                field: "autoreset_mode",
                value: other.to_string(),
                allowed: "'next_step' or 'same_step'",
            }),
        }
    }
}

/// Caller-owned output buffers of [`Batch::step`] and [`Batch::reset`]. Lengths: `obs` and
/// `state_deg` are `4 N` (row-major `(N, 4)`), the rest `N`. The optional buffers may be `None`
/// when not wanted; the `final_*` ones are written only for envs whose episode ended in a
/// `SameStep` step (other rows are left as they were).
#[derive(Debug)]
pub struct Outputs<'a> {
    pub obs: &'a mut [f32],
    pub rewards: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// The outcome of this step ([`Outcome`] as `u8`); in `SameStep` mode the ending outcome
    /// of an env that was reset.
    pub outcomes: &'a mut [u8],
    /// The state after the step (after the reset, if any), `(x, y, alpha_deg, beta_deg)`.
    pub state_deg: Option<&'a mut [f64]>,
    /// Steps taken in the current episode.
    pub steps: Option<&'a mut [i64]>,
    /// `SameStep`: the terminal observation.
    pub final_obs: Option<&'a mut [f32]>,
    /// `SameStep`: the terminal state in degrees.
    pub final_state_deg: Option<&'a mut [f64]>,
    /// `SameStep`: the terminal episode's length.
    pub final_steps: Option<&'a mut [i64]>,
}

/// Per-env state of a batch, one slice per field. Split recursively for threads.
struct Lanes<'a> {
    x: &'a mut [f64],
    y: &'a mut [f64],
    alpha: &'a mut [f64],
    beta: &'a mut [f64],
    /// `potential` of the current state, cached (the same value, bit for bit).
    phi: &'a mut [f64],
    steps: &'a mut [u32],
    outcome: &'a mut [Outcome],
    rng: &'a mut [ChaCha8Rng],
    actions: &'a [f64],
    out: Outputs<'a>,
}

fn split_opt<T>(s: Option<&mut [T]>, at: usize) -> (Option<&mut [T]>, Option<&mut [T]>) {
    match s {
        Some(s) => {
            let (a, b) = s.split_at_mut(at);
            (Some(a), Some(b))
        }
        None => (None, None),
    }
}

impl<'a> Lanes<'a> {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn split_at(self, at: usize) -> (Lanes<'a>, Lanes<'a>) {
        let (x0, x1) = self.x.split_at_mut(at);
        let (y0, y1) = self.y.split_at_mut(at);
        let (a0, a1) = self.alpha.split_at_mut(at);
        let (b0, b1) = self.beta.split_at_mut(at);
        let (p0, p1) = self.phi.split_at_mut(at);
        let (s0, s1) = self.steps.split_at_mut(at);
        let (o0, o1) = self.outcome.split_at_mut(at);
        let (r0, r1) = self.rng.split_at_mut(at);
        let (act0, act1) = self.actions.split_at(at);
        let out = self.out;
        let (obs0, obs1) = out.obs.split_at_mut(at * OBS_DIM);
        let (rw0, rw1) = out.rewards.split_at_mut(at);
        let (te0, te1) = out.terminated.split_at_mut(at);
        let (tr0, tr1) = out.truncated.split_at_mut(at);
        let (oc0, oc1) = out.outcomes.split_at_mut(at);
        let (sd0, sd1) = split_opt(out.state_deg, at * 4);
        let (st0, st1) = split_opt(out.steps, at);
        let (fo0, fo1) = split_opt(out.final_obs, at * OBS_DIM);
        let (fs0, fs1) = split_opt(out.final_state_deg, at * 4);
        let (fn0, fn1) = split_opt(out.final_steps, at);
        (
            Lanes {
                x: x0,
                y: y0,
                alpha: a0,
                beta: b0,
                phi: p0,
                steps: s0,
                outcome: o0,
                rng: r0,
                actions: act0,
                out: Outputs {
                    obs: obs0,
                    rewards: rw0,
                    terminated: te0,
                    truncated: tr0,
                    outcomes: oc0,
                    state_deg: sd0,
                    steps: st0,
                    final_obs: fo0,
                    final_state_deg: fs0,
                    final_steps: fn0,
                },
            },
            Lanes {
                x: x1,
                y: y1,
                alpha: a1,
                beta: b1,
                phi: p1,
                steps: s1,
                outcome: o1,
                rng: r1,
                actions: act1,
                out: Outputs {
                    obs: obs1,
                    rewards: rw1,
                    terminated: te1,
                    truncated: tr1,
                    outcomes: oc1,
                    state_deg: sd1,
                    steps: st1,
                    final_obs: fo1,
                    final_state_deg: fs1,
                    final_steps: fn1,
                },
            },
        )
    }
}

/// What every lane shares.
struct Shared<'a> {
    cfg: &'a TaskConfig,
    mode: ActionMode,
    autoreset: Autoreset,
    tracker: Option<&'a dyn SetpointTracker>,
    /// `cfg.params.small_asin()`, decided once per step.
    small_asin: bool,
}

/// Envs stepped together: one scalar pass for the controls, one vectorised pass that does the
/// whole step of every env as if it were ordinary, and one scalar pass that redoes the few
/// that are not (resets, dock-line crossings, SameStep endings).
const BLOCK: usize = 64;

/// A block's scratch space.
#[derive(Clone, Copy)]
struct Scratch {
    /// Where each step starts (hitch applied), and its steering angle in radians.
    x0: [f64; BLOCK],
    y0: [f64; BLOCK],
    alpha0: [f64; BLOCK],
    beta0: [f64; BLOCK],
    theta: [f64; BLOCK],
    /// Where it ends, before judging.
    x1: [f64; BLOCK],
    y1: [f64; BLOCK],
    alpha1: [f64; BLOCK],
    beta1: [f64; BLOCK],
    /// `potential` and the observation there, and the step's reward and outcome code, all
    /// as if the step were ordinary.
    phi1: [f64; BLOCK],
    obs1: [[f32; BLOCK]; OBS_DIM],
    reward: [f64; BLOCK],
    code: [u32; BLOCK],
    /// What the vectorised pass overwrites and `redo` needs.
    phi_prev: [f64; BLOCK],
    steps_prev: [u32; BLOCK],
    /// NextStep: the env ended in the previous step and is reset in this one (0 or 1).
    reset: [u32; BLOCK],
    /// The vectorised pass got this env wrong; `commit` has `redo` step it (0 or 1).
    special: [u32; BLOCK],
}

impl Scratch {
    /// On the stack (about 8 KB): a step allocates nothing.
    fn new() -> Self {
        Scratch {
            x0: [0.0; BLOCK],
            y0: [0.0; BLOCK],
            alpha0: [0.0; BLOCK],
            beta0: [0.0; BLOCK],
            theta: [0.0; BLOCK],
            x1: [0.0; BLOCK],
            y1: [0.0; BLOCK],
            alpha1: [0.0; BLOCK],
            beta1: [0.0; BLOCK],
            phi1: [0.0; BLOCK],
            obs1: [[0.0; BLOCK]; OBS_DIM],
            reward: [0.0; BLOCK],
            code: [0; BLOCK],
            phi_prev: [0.0; BLOCK],
            steps_prev: [0; BLOCK],
            reset: [0; BLOCK],
            special: [0; BLOCK],
        }
    }
    fn start(&self, k: usize) -> State {
        State {
            x: self.x0[k],
            y: self.y0[k],
            alpha: self.alpha0[k],
            beta: self.beta0[k],
        }
    }
    fn end(&self, k: usize) -> State {
        State {
            x: self.x1[k],
            y: self.y1[k],
            alpha: self.alpha1[k],
            beta: self.beta1[k],
        }
    }
}

/// Which build of the vectorised pass this CPU runs: `"avx2"` (4 lanes) or `"baseline"` (the
/// target's baseline: SSE2, 2 lanes, on x86-64). The results are the same bits either way; the
/// bench prints it beside its figures.
pub fn kernel_isa() -> &'static str {
    if has_avx2() {
        "avx2"
    } else {
        "baseline"
    }
}

/// Whether the CPU runs the AVX2 build (std caches the detection).
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The vectorised pass over a block's `m` envs: every env's step (exactly `dynamics::step`,
/// see `step_in_range`), judged as if the rear had not crossed the dock line, with its
/// potential, observation, reward and outcome code, into `sc`. It marks in `sc.special` the
/// envs it got wrong (reset by NextStep, crossed the dock line, ended in a
/// SameStep step). With AVX2 (detected at run time) it runs 4 lanes wide, otherwise 2 (SSE2);
/// both round every lane as scalar code does, so the bits are the same on every x86-64 CPU.
fn vector_pass(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2() {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { vector_pass_avx2(sh, sc, m) };
            return;
        }
    }
    vector_pass_any(sh, sc, m);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn vector_pass_avx2(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
    vector_pass_any(sh, sc, m);
}

#[inline(always)]
fn vector_pass_any(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
    // One loop per model and arcsine range, so both are constants inside it.
    match (sh.cfg.model, sh.small_asin) {
        (Model::Paper, true) => vector_pass_model::<true>(Model::Paper, sh, sc, m),
        (Model::Paper, false) => vector_pass_model::<false>(Model::Paper, sh, sc, m),
        (Model::Kinematic, true) => vector_pass_model::<true>(Model::Kinematic, sh, sc, m),
        (Model::Kinematic, false) => vector_pass_model::<false>(Model::Kinematic, sh, sc, m),
    }
}

#[inline(always)]
fn vector_pass_model<const SMALL_ASIN: bool>(
    model: Model,
    sh: &Shared<'_>,
    sc: &mut Scratch,
    m: usize,
) {
    // Copies, so the compiler knows the stores below do not change them (a `&TaskConfig`
    // inside a struct gives no such guarantee, and its fields would be reloaded per env).
    let cfg = &sh.cfg.clone();
    let p = cfg.params;
    let (jackknife_deg, x_limit, y_max, max_steps) =
        (cfg.jackknife_deg, cfg.x_limit, cfg.y_max, cfg.max_steps);
    let same_step = sh.autoreset == Autoreset::SameStep;
    for k in 0..m.min(BLOCK) {
        let n = step_in_range::<SMALL_ASIN>(model, &p, &sc.start(k), sc.theta[k]);
        sc.x1[k] = n.x;
        sc.y1[k] = n.y;
        sc.alpha1[k] = n.alpha;
        sc.beta1[k] = n.beta;
        let phi1 = potential(&n);
        sc.phi1[k] = phi1;
        for (col, o) in sc.obs1.iter_mut().zip(observe(cfg, &n)) {
            col[k] = o;
        }
    }
    // Judging in a loop of its own: fused with the one above, neither vectorises.
    for k in 0..m.min(BLOCK) {
        let n = sc.end(k);
        let phi1 = sc.phi1[k];
        // `judge` without the crossing, then the step limit.
        let crossed = n.y <= 0.0;
        let jackknifed = n.beta.abs().to_degrees() > jackknife_deg;
        let out_of_bounds = (n.x.abs() > x_limit) | (n.y > y_max);
        let count = sc.steps_prev[k] + 1;
        let limit = count >= max_steps;
        // The outcome code and its bonus as selects (a `match` on an enum would be a table).
        let code: u32 = if jackknifed {
            Outcome::Jackknifed as u32
        } else if out_of_bounds {
            Outcome::OutOfBounds as u32
        } else if limit {
            Outcome::Truncated as u32
        } else {
            Outcome::Running as u32
        };
        let bonus = if jackknifed {
            reward::JACKKNIFED
        } else if out_of_bounds {
            reward::OUT_OF_BOUNDS
        } else if limit {
            reward::TRUNCATED
        } else {
            0.0
        };
        sc.code[k] = code;
        sc.reward[k] = phi1 - sc.phi_prev[k] + bonus;
        sc.special[k] = sc.reset[k] | crossed as u32 | (same_step & (code != 0)) as u32;
    }
}

impl Shared<'_> {
    /// Steps every env of `l` serially, a block at a time.
    fn run(&self, l: &mut Lanes<'_>) {
        let mut sc = Scratch::new();
        let n = l.len();
        let mut start = 0;
        while start < n {
            let m = BLOCK.min(n - start);
            self.prepare(l, start, m, &mut sc);
            vector_pass(self, &mut sc, m);
            self.commit(l, start, m, &sc);
            self.write_extras(l, start, m);
            start += m;
        }
    }

    /// The scalar pass before the vectorised one: each env's controls (the tracker is a trait
    /// object) and what the vectorised pass overwrites.
    fn prepare(&self, l: &Lanes<'_>, start: usize, m: usize, sc: &mut Scratch) {
        let next_step = self.autoreset == Autoreset::NextStep;
        for k in 0..m {
            let j = start + k;
            let before = State {
                x: l.x[j],
                y: l.y[j],
                alpha: l.alpha[j],
                beta: l.beta[j],
            };
            let reset = next_step && l.outcome[j].is_done();
            // An env that NextStep resets is stepped too, and the step thrown away.
            let (theta, s0) = if reset {
                (0.0, before)
            } else {
                // Validated by the caller: finite.
                let action_deg = l.actions[j].clamp(-1.0, 1.0) * MAX_ANGLE_DEG;
                let (theta_deg, hitch) = controls(self.mode, self.tracker, &before, action_deg);
                (theta_deg.to_radians(), start_of_step(&before, hitch))
            };
            sc.x0[k] = s0.x;
            sc.y0[k] = s0.y;
            sc.alpha0[k] = s0.alpha;
            sc.beta0[k] = s0.beta;
            sc.theta[k] = theta;
            sc.phi_prev[k] = l.phi[j];
            sc.steps_prev[k] = l.steps[j];
            sc.reset[k] = reset as u32;
        }
    }

    /// The scalar pass after the vectorised one: writes its results to the lanes and outputs,
    /// and redoes the envs it marked (see `redo`).
    fn commit(&self, l: &mut Lanes<'_>, start: usize, m: usize, sc: &Scratch) {
        for k in 0..m {
            let j = start + k;
            let (state, reward, code, obs) = if sc.special[k] == 0 {
                let code = Outcome::ALL[sc.code[k] as usize];
                l.phi[j] = sc.phi1[k];
                l.steps[j] = sc.steps_prev[k] + 1;
                l.outcome[j] = code;
                let obs = std::array::from_fn(|d| sc.obs1[d][k]);
                (sc.end(k), sc.reward[k], code, obs)
            } else {
                let (state, reward, code) = self.redo(l, j, k, sc);
                (state, reward, code, observe(self.cfg, &state))
            };
            l.x[j] = state.x;
            l.y[j] = state.y;
            l.alpha[j] = state.alpha;
            l.beta[j] = state.beta;
            l.out.obs[j * OBS_DIM..(j + 1) * OBS_DIM].copy_from_slice(&obs);
            l.out.rewards[j] = reward;
            l.out.terminated[j] = code.is_terminal();
            l.out.truncated[j] = code == Outcome::Truncated;
            l.out.outcomes[j] = code as u8;
        }
    }

    /// Env `j` (block slot `k`), which the vectorised pass got wrong, stepped exactly as
    /// `Episode::step` and `Episode::reset_random` would: its episode's bookkeeping and the
    /// `final_*` outputs are updated here; returns the state kept, the reward and the outcome.
    fn redo(&self, l: &mut Lanes<'_>, j: usize, k: usize, sc: &Scratch) -> (State, f64, Outcome) {
        if sc.reset[k] != 0 {
            // Ended in the previous step: reset now, ignore the action.
            let s = sample_state(&mut l.rng[j], &self.cfg.reset);
            l.steps[j] = 0;
            l.outcome[j] = Outcome::Running;
            l.phi[j] = potential(&s);
            return (s, 0.0, Outcome::Running);
        }
        let ended = sc.end(k);
        let crossed = ended.y <= 0.0;
        let (next, mut outcome) = judge(self.cfg, &sc.start(k), ended);
        let steps = sc.steps_prev[k] + 1;
        if outcome == Outcome::Running && steps >= self.cfg.max_steps {
            outcome = Outcome::Truncated;
        }
        let phi_next = if crossed {
            potential(&next)
        } else {
            sc.phi1[k]
        };
        let reward = phi_next - sc.phi_prev[k] + terminal_bonus(outcome);
        if self.autoreset == Autoreset::SameStep && outcome.is_done() {
            if let Some(fo) = l.out.final_obs.as_deref_mut() {
                fo[j * OBS_DIM..(j + 1) * OBS_DIM].copy_from_slice(&observe(self.cfg, &next));
            }
            if let Some(fs) = l.out.final_state_deg.as_deref_mut() {
                fs[j * 4..j * 4 + 4].copy_from_slice(&next.to_degrees());
            }
            if let Some(fsn) = l.out.final_steps.as_deref_mut() {
                fsn[j] = steps as i64;
            }
            let s = sample_state(&mut l.rng[j], &self.cfg.reset);
            l.steps[j] = 0;
            l.outcome[j] = Outcome::Running;
            l.phi[j] = potential(&s);
            (s, reward, outcome)
        } else {
            l.steps[j] = steps;
            l.outcome[j] = outcome;
            l.phi[j] = phi_next;
            (next, reward, outcome)
        }
    }

    /// The optional per-env outputs, from the lanes as the step left them.
    fn write_extras(&self, l: &mut Lanes<'_>, start: usize, m: usize) {
        if let Some(sd) = l.out.state_deg.as_deref_mut() {
            for j in start..start + m {
                let s = State {
                    x: l.x[j],
                    y: l.y[j],
                    alpha: l.alpha[j],
                    beta: l.beta[j],
                };
                sd[j * 4..j * 4 + 4].copy_from_slice(&s.to_degrees());
            }
        }
        if let Some(st) = l.out.steps.as_deref_mut() {
            let r = start..start + m;
            for (d, &s) in st[r.clone()].iter_mut().zip(&l.steps[r]) {
                *d = s as i64;
            }
        }
    }

    /// Splits `l` in halves with `rayon::join` down to `chunk` envs.
    fn run_parallel(&self, mut l: Lanes<'_>, chunk: usize) {
        if l.len() <= chunk {
            self.run(&mut l);
            return;
        }
        let mid = l.len() / 2;
        let (a, b) = l.split_at(mid);
        rayon::join(
            || self.run_parallel(a, chunk),
            || self.run_parallel(b, chunk),
        );
    }
}

/// A serialisable snapshot of a batch: everything `step` and `reset` depend on.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchSnapshot {
    /// Per env, radians.
    pub states: Vec<State>,
    pub steps: Vec<u32>,
    pub outcomes: Vec<Outcome>,
    pub started: bool,
    pub rng_seeds: Vec<[u8; 32]>,
    pub rng_word_pos: Vec<u128>,
}

/// N rigs under one configuration and action mode, each with its own reset RNG.
#[derive(Clone)]
pub struct Batch {
    cfg: TaskConfig,
    mode: ActionMode,
    autoreset: Autoreset,
    tracker: Option<Arc<dyn SetpointTracker>>,
    x: Vec<f64>,
    y: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    /// `potential` of each current state (recomputed, never stored in snapshots).
    phi: Vec<f64>,
    steps: Vec<u32>,
    outcome: Vec<Outcome>,
    rng: Vec<ChaCha8Rng>,
    started: bool,
    parallel_threshold: usize,
    autotune: bool,
    tuner: Tuner,
}

impl std::fmt::Debug for Batch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Batch")
            .field("num_envs", &self.len())
            .field("cfg", &self.cfg)
            .field("mode", &self.mode)
            .field("autoreset", &self.autoreset)
            .finish()
    }
}

fn check_len(what: &'static str, got: usize, want: usize) -> Result<()> {
    if got == want {
        Ok(())
    } else {
        Err(Error::InvalidParam {
            field: what,
            value: got as f64,
            allowed: format!("a length of exactly {want}"),
        })
    }
}

impl Batch {
    /// `num_envs >= 1`. `tracker` is required in `Setpoint` mode (the same error as
    /// `Episode::new`) and ignored otherwise. Every env's RNG starts seeded with 0, like
    /// `Episode::new`'s.
    pub fn new(
        cfg: TaskConfig,
        num_envs: usize,
        mode: ActionMode,
        autoreset: Autoreset,
        tracker: Option<Arc<dyn SetpointTracker>>,
    ) -> Result<Self> {
        cfg.validate()?;
        check_tracker(mode, tracker.as_deref())?;
        if num_envs == 0 {
            return Err(Error::InvalidParam {
                field: "num_envs",
                value: 0.0,
                allowed: "an integer >= 1".into(),
            });
        }
        let n = num_envs;
        Ok(Batch {
            cfg,
            mode,
            autoreset,
            tracker,
            x: vec![0.0; n],
            y: vec![0.0; n],
            alpha: vec![0.0; n],
            beta: vec![0.0; n],
            phi: vec![potential(&State::default()); n],
            steps: vec![0; n],
            outcome: vec![Outcome::Running; n],
            rng: vec![ChaCha8Rng::seed_from_u64(0); n],
            started: false,
            parallel_threshold: PARALLEL_THRESHOLD,
            autotune: true,
            tuner: Tuner::default(),
        })
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }
    pub fn mode(&self) -> ActionMode {
        self.mode
    }
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }
    pub fn started(&self) -> bool {
        self.started
    }
    /// Env `i`'s state (radians).
    pub fn state(&self, i: usize) -> State {
        State {
            x: self.x[i],
            y: self.y[i],
            alpha: self.alpha[i],
            beta: self.beta[i],
        }
    }
    pub fn steps(&self) -> &[u32] {
        &self.steps
    }
    /// The last outcome of each env (`Running` after a reset; in `NextStep` mode an ended env
    /// keeps its outcome until the step that resets it).
    pub fn outcomes(&self) -> &[Outcome] {
        &self.outcome
    }

    /// Batches of at least `n` envs are stepped on several threads (`usize::MAX`: never).
    pub fn set_parallel_threshold(&mut self, n: usize) {
        self.parallel_threshold = n.max(1);
    }
    pub fn parallel_threshold(&self) -> usize {
        self.parallel_threshold
    }

    /// On (the default), batches above the threshold time threaded against serial stepping
    /// every few thousand steps and keep the faster; off, they always run threaded.
    pub fn set_autotune(&mut self, on: bool) {
        self.autotune = on;
        self.tuner = Tuner::default();
    }
    pub fn autotune(&self) -> bool {
        self.autotune
    }

    /// Reseeds env `i`'s reset RNG with `seeds[i]`, exactly as `Episode::seed`.
    pub fn seed(&mut self, seeds: &[u64]) -> Result<()> {
        check_len("seeds", seeds.len(), self.len())?;
        for (r, &s) in self.rng.iter_mut().zip(seeds) {
            *r = ChaCha8Rng::seed_from_u64(s);
        }
        Ok(())
    }

    /// Reseeds one env's reset RNG.
    pub fn seed_one(&mut self, i: usize, seed: u64) {
        self.rng[i] = ChaCha8Rng::seed_from_u64(seed);
    }

    fn begin(&mut self, i: usize, s: State) {
        self.x[i] = s.x;
        self.y[i] = s.y;
        self.alpha[i] = s.alpha;
        self.beta[i] = s.beta;
        self.phi[i] = potential(&s);
        self.steps[i] = 0;
        self.outcome[i] = Outcome::Running;
    }

    /// Starts a new episode in every env, drawn from each env's RNG (as `Episode::reset_random`).
    pub fn reset_random(&mut self) {
        for i in 0..self.len() {
            let s = sample_state(&mut self.rng[i], &self.cfg.reset);
            self.begin(i, s);
        }
        self.started = true;
    }

    /// Starts a new episode in env `i` only, drawn from its RNG.
    pub fn reset_one_random(&mut self, i: usize) -> Result<State> {
        if !self.started {
            return Err(Error::EpisodeState(
                "reset every env before resetting one of them",
            ));
        }
        let s = sample_state(&mut self.rng[i], &self.cfg.reset);
        self.begin(i, s);
        Ok(s)
    }

    /// Starts every env from an exact state: `states_deg` is row-major `(N, 4)`,
    /// `(x, y, alpha_deg, beta_deg)`. All rows are validated before any env changes.
    pub fn reset_to(&mut self, states_deg: &[f64]) -> Result<()> {
        check_len("states", states_deg.len(), 4 * self.len())?;
        let states = states_deg
            .chunks_exact(4)
            .map(|r| self.cfg.initial_state(r[0], r[1], r[2], r[3]))
            .collect::<Result<Vec<State>>>()?;
        for (i, s) in states.into_iter().enumerate() {
            self.begin(i, s);
        }
        self.started = true;
        Ok(())
    }

    /// Writes every env's observation (`4 N`), state in degrees (`4 N`, optional) and step
    /// count (optional).
    pub fn write_obs(
        &self,
        obs: &mut [f32],
        state_deg: Option<&mut [f64]>,
        steps: Option<&mut [i64]>,
    ) -> Result<()> {
        let n = self.len();
        check_len("obs", obs.len(), OBS_DIM * n)?;
        for i in 0..n {
            obs[i * OBS_DIM..(i + 1) * OBS_DIM]
                .copy_from_slice(&observe(&self.cfg, &self.state(i)));
        }
        if let Some(sd) = state_deg {
            check_len("state", sd.len(), 4 * n)?;
            for i in 0..n {
                sd[i * 4..i * 4 + 4].copy_from_slice(&self.state(i).to_degrees());
            }
        }
        if let Some(st) = steps {
            check_len("steps", st.len(), n)?;
            for (d, &s) in st.iter_mut().zip(&self.steps) {
                *d = s as i64;
            }
        }
        Ok(())
    }

    /// One step of every env with normalised actions (one per env, clipped to [-1, 1]).
    /// Checks every length and action first (NaN or infinite is an error, except for an env
    /// that this step resets, whose action is ignored): on error nothing changes.
    pub fn step(&mut self, actions: &[f64], out: Outputs<'_>) -> Result<()> {
        let n = self.len();
        if !self.started {
            return Err(Error::EpisodeState("call reset() before step()"));
        }
        check_len("actions", actions.len(), n)?;
        check_len("obs", out.obs.len(), OBS_DIM * n)?;
        check_len("rewards", out.rewards.len(), n)?;
        check_len("terminated", out.terminated.len(), n)?;
        check_len("truncated", out.truncated.len(), n)?;
        check_len("outcomes", out.outcomes.len(), n)?;
        if let Some(s) = &out.state_deg {
            check_len("state", s.len(), 4 * n)?;
        }
        if let Some(s) = &out.steps {
            check_len("steps", s.len(), n)?;
        }
        if let Some(s) = &out.final_obs {
            check_len("final_obs", s.len(), OBS_DIM * n)?;
        }
        if let Some(s) = &out.final_state_deg {
            check_len("final_state", s.len(), 4 * n)?;
        }
        if let Some(s) = &out.final_steps {
            check_len("final_steps", s.len(), n)?;
        }
        // An env that NextStep resets in this step ignores its action (as Gymnasium's
        // SyncVectorEnv does); every other action must be finite.
        let next_step = self.autoreset == Autoreset::NextStep;
        for (&a, o) in actions.iter().zip(&self.outcome) {
            if !(next_step && o.is_done()) {
                action_to_deg(a)?;
            }
        }
        let shared = Shared {
            cfg: &self.cfg,
            mode: self.mode,
            autoreset: self.autoreset,
            tracker: self.tracker.as_deref(),
            small_asin: self.cfg.params.small_asin(),
        };
        let mut lanes = Lanes {
            x: &mut self.x,
            y: &mut self.y,
            alpha: &mut self.alpha,
            beta: &mut self.beta,
            phi: &mut self.phi,
            steps: &mut self.steps,
            outcome: &mut self.outcome,
            rng: &mut self.rng,
            actions,
            out,
        };
        let threads = rayon::current_num_threads().max(1);
        if n >= self.parallel_threshold && n >= 2 * MIN_CHUNK && threads > 1 {
            let (par, probe) = if self.autotune {
                self.tuner.choose()
            } else {
                (true, false)
            };
            let t0 = probe.then(std::time::Instant::now);
            if par {
                let chunk = n.div_ceil(threads).max(MIN_CHUNK);
                shared.run_parallel(lanes, chunk);
            } else {
                shared.run(&mut lanes);
            }
            if self.autotune {
                let ns = t0.map_or(0, |t| t.elapsed().as_nanos() as u64);
                self.tuner.record(par, probe, ns);
            }
        } else {
            shared.run(&mut lanes);
        }
        Ok(())
    }

    pub fn snapshot(&self) -> BatchSnapshot {
        BatchSnapshot {
            states: (0..self.len()).map(|i| self.state(i)).collect(),
            steps: self.steps.clone(),
            outcomes: self.outcome.clone(),
            started: self.started,
            rng_seeds: self.rng.iter().map(|r| r.get_seed()).collect(),
            rng_word_pos: self.rng.iter().map(|r| r.get_word_pos()).collect(),
        }
    }

    /// Restores a snapshot taken from a batch of the same size.
    pub fn restore(&mut self, snap: &BatchSnapshot) -> Result<()> {
        let n = self.len();
        let ok = snap.states.len() == n
            && snap.steps.len() == n
            && snap.outcomes.len() == n
            && snap.rng_seeds.len() == n
            && snap.rng_word_pos.len() == n;
        if !ok {
            return Err(Error::Restore(format!(
                "the snapshot is not of a batch of {n} envs"
            )));
        }
        if !snap.states.iter().all(State::is_finite) {
            return Err(Error::Restore("a state is not finite".into()));
        }
        for (i, s) in snap.states.iter().enumerate() {
            self.x[i] = s.x;
            self.y[i] = s.y;
            self.alpha[i] = s.alpha;
            self.beta[i] = s.beta;
            self.phi[i] = potential(s);
            let mut r = ChaCha8Rng::from_seed(snap.rng_seeds[i]);
            r.set_word_pos(snap.rng_word_pos[i]);
            self.rng[i] = r;
        }
        self.steps.copy_from_slice(&snap.steps);
        self.outcome.copy_from_slice(&snap.outcomes);
        self.started = snap.started;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::Episode;

    /// A deterministic stand-in for FLC_C.
    struct Lin;
    impl SetpointTracker for Lin {
        fn theta_deg(&self, gamma: f64) -> f64 {
            1.5 * gamma
        }
    }

    fn tracker(mode: ActionMode) -> Option<Arc<dyn SetpointTracker>> {
        match mode {
            ActionMode::Setpoint => Some(Arc::new(Lin)),
            _ => None,
        }
    }

    fn cfg() -> TaskConfig {
        TaskConfig {
            max_steps: 60, // short, so truncation happens too
            ..TaskConfig::default()
        }
    }

    /// Pseudo-random actions, some outside [-1, 1].
    fn action(t: usize, i: usize) -> f64 {
        ((t as f64 * 0.731 + i as f64 * 1.37).sin() * 1.3).clamp(-1.2, 1.2)
    }

    struct Buf {
        obs: Vec<f32>,
        rew: Vec<f64>,
        term: Vec<bool>,
        trunc: Vec<bool>,
        code: Vec<u8>,
        state: Vec<f64>,
        steps: Vec<i64>,
        fobs: Vec<f32>,
        fstate: Vec<f64>,
        fsteps: Vec<i64>,
    }

    impl Buf {
        fn new(n: usize) -> Buf {
            Buf {
                obs: vec![0.0; 4 * n],
                rew: vec![0.0; n],
                term: vec![false; n],
                trunc: vec![false; n],
                code: vec![0; n],
                state: vec![0.0; 4 * n],
                steps: vec![0; n],
                fobs: vec![f32::NAN; 4 * n],
                fstate: vec![f64::NAN; 4 * n],
                fsteps: vec![-1; n],
            }
        }
        fn out(&mut self) -> Outputs<'_> {
            Outputs {
                obs: &mut self.obs,
                rewards: &mut self.rew,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                outcomes: &mut self.code,
                state_deg: Some(&mut self.state),
                steps: Some(&mut self.steps),
                final_obs: Some(&mut self.fobs),
                final_state_deg: Some(&mut self.fstate),
                final_steps: Some(&mut self.fsteps),
            }
        }
    }

    fn obs_of(e: &Episode) -> [f32; 4] {
        observe(e.config(), e.state())
    }

    /// Env i of a batch against a single Episode seeded alike, reset whenever it ends.
    fn check_against_episodes(mode: ActionMode, auto: Autoreset, n: usize, t_max: usize) {
        check_against_episodes_with(cfg(), mode, auto, n, t_max);
    }

    fn check_against_episodes_with(
        c: TaskConfig,
        mode: ActionMode,
        auto: Autoreset,
        n: usize,
        t_max: usize,
    ) {
        let seeds: Vec<u64> = (0..n as u64).map(|i| 1000 + 7 * i).collect();
        let mut b = Batch::new(c, n, mode, auto, tracker(mode)).unwrap();
        b.seed(&seeds).unwrap();
        b.reset_random();
        let mut eps: Vec<Episode> = seeds
            .iter()
            .map(|&s| {
                let mut e = Episode::new(c, mode, tracker(mode)).unwrap();
                e.seed(s);
                e.reset_random();
                e
            })
            .collect();
        let mut buf = Buf::new(n);
        b.write_obs(&mut buf.obs, None, None).unwrap();
        for (i, e) in eps.iter().enumerate() {
            assert_eq!(&buf.obs[4 * i..4 * i + 4], &obs_of(e));
        }
        let mut pending = vec![false; n];
        let mut ends = 0;
        for t in 0..t_max {
            let acts: Vec<f64> = (0..n).map(|i| action(t, i)).collect();
            b.step(&acts, buf.out()).unwrap();
            for (i, e) in eps.iter_mut().enumerate() {
                let o4 = &buf.obs[4 * i..4 * i + 4];
                if auto == Autoreset::NextStep && pending[i] {
                    e.reset_random();
                    pending[i] = false;
                    assert_eq!(o4, &obs_of(e));
                    assert_eq!(buf.rew[i], 0.0);
                    assert!(!buf.term[i] && !buf.trunc[i]);
                    assert_eq!(buf.code[i], 0);
                    assert_eq!(buf.steps[i], 0);
                    continue;
                }
                let r = e.step(acts[i]).unwrap();
                assert_eq!(buf.rew[i].to_bits(), r.reward.to_bits(), "env {i} t {t}");
                assert_eq!(buf.term[i], r.terminated());
                assert_eq!(buf.trunc[i], r.truncated());
                assert_eq!(buf.code[i], r.outcome as u8);
                if r.outcome.is_done() {
                    ends += 1;
                    match auto {
                        Autoreset::NextStep => {
                            pending[i] = true;
                            assert_eq!(o4, &obs_of(e));
                        }
                        Autoreset::SameStep => {
                            assert_eq!(&buf.fobs[4 * i..4 * i + 4], &obs_of(e));
                            assert_eq!(&buf.fstate[4 * i..4 * i + 4], &e.state().to_degrees());
                            assert_eq!(buf.fsteps[i], e.steps() as i64);
                            e.reset_random();
                            assert_eq!(o4, &obs_of(e));
                            assert_eq!(buf.steps[i], 0);
                        }
                    }
                } else {
                    assert_eq!(o4, &obs_of(e), "env {i} t {t}");
                    assert_eq!(&buf.state[4 * i..4 * i + 4], &e.state().to_degrees());
                    assert_eq!(buf.steps[i], e.steps() as i64);
                }
            }
        }
        assert!(ends > n, "too few episode ends to test autoreset: {ends}");
    }

    #[test]
    fn batch_equals_episodes_next_step() {
        for mode in [ActionMode::Steer, ActionMode::Hitch, ActionMode::Setpoint] {
            check_against_episodes(mode, Autoreset::NextStep, 8, 400);
        }
    }

    #[test]
    fn batch_equals_episodes_same_step() {
        for mode in [ActionMode::Steer, ActionMode::Hitch, ActionMode::Setpoint] {
            check_against_episodes(mode, Autoreset::SameStep, 8, 400);
        }
    }

    #[test]
    fn batch_equals_episodes_over_several_blocks_both_models_both_arcsine_paths() {
        // 150 envs: two full blocks and a partial one. A trailer shorter than 2 v takes the
        // general arcsine (`Params::small_asin` is false).
        let short = crate::dynamics::Params {
            v: 1.0,
            cab_length: 2.0,
            trailer_length: 1.5,
        };
        assert!(!short.small_asin());
        for model in [Model::Paper, Model::Kinematic] {
            for params in [crate::dynamics::Params::default(), short] {
                let c = TaskConfig {
                    model,
                    params,
                    ..cfg()
                };
                for auto in [Autoreset::NextStep, Autoreset::SameStep] {
                    for mode in [ActionMode::Steer, ActionMode::Hitch, ActionMode::Setpoint] {
                        check_against_episodes_with(c, mode, auto, 150, 150);
                    }
                }
            }
        }
    }

    /// The vectorised pass compiled for the baseline (SSE2 on x86-64) and the one the CPU
    /// gets at run time (AVX2 here) give the same bits.
    #[test]
    fn vector_pass_is_the_same_at_every_width() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut u = |lo: f64, hi: f64| {
            let v = (rand_core::Rng::next_u64(&mut rng) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * v
        };
        for model in [Model::Paper, Model::Kinematic] {
            for tl in [8.0, 1.5] {
                for auto in [Autoreset::NextStep, Autoreset::SameStep] {
                    let c = TaskConfig {
                        model,
                        params: crate::dynamics::Params {
                            trailer_length: tl,
                            ..Default::default()
                        },
                        ..cfg()
                    };
                    let sh = Shared {
                        cfg: &c,
                        mode: ActionMode::Steer,
                        autoreset: auto,
                        tracker: None,
                        small_asin: c.params.small_asin(),
                    };
                    let mut a = Scratch::new();
                    for k in 0..BLOCK {
                        a.x0[k] = u(-120.0, 120.0);
                        a.y0[k] = u(-1.0, 210.0);
                        a.alpha0[k] = u(-std::f64::consts::PI, std::f64::consts::PI);
                        a.beta0[k] = u(-1.7, 1.7);
                        a.theta[k] = u(-std::f64::consts::FRAC_PI_6, std::f64::consts::FRAC_PI_6);
                        a.phi_prev[k] = u(-3.0, 0.0);
                        a.steps_prev[k] = (u(0.0, 70.0)) as u32;
                        a.reset[k] = (u(0.0, 1.0) < 0.1) as u32;
                    }
                    let mut b = a;
                    vector_pass_any(&sh, &mut a, BLOCK - 3);
                    vector_pass(&sh, &mut b, BLOCK - 3);
                    let bits = |v: &[f64; BLOCK]| v.map(f64::to_bits);
                    assert_eq!(bits(&a.x1), bits(&b.x1));
                    assert_eq!(bits(&a.y1), bits(&b.y1));
                    assert_eq!(bits(&a.alpha1), bits(&b.alpha1));
                    assert_eq!(bits(&a.beta1), bits(&b.beta1));
                    assert_eq!(bits(&a.phi1), bits(&b.phi1));
                    assert_eq!(bits(&a.reward), bits(&b.reward));
                    for d in 0..OBS_DIM {
                        assert_eq!(a.obs1[d].map(f32::to_bits), b.obs1[d].map(f32::to_bits));
                    }
                    assert_eq!(a.code, b.code);
                    assert_eq!(a.special, b.special);
                    // And each lane is the scalar step.
                    for k in 0..BLOCK - 3 {
                        let want = crate::dynamics::step(model, &c.params, &a.start(k), a.theta[k]);
                        assert_eq!(a.end(k), want);
                    }
                    assert!(a.code.iter().any(|&o| o != 0), "no ending to compare");
                    assert!(a.special.iter().any(|&o| o != 0), "nothing special");
                }
            }
        }
    }

    #[test]
    fn batch_equals_episodes_kinematic_threaded() {
        // Large enough to take the threaded path.
        let n = 2048;
        let c = TaskConfig {
            model: crate::dynamics::Model::Kinematic,
            ..cfg()
        };
        let mut b = Batch::new(c, n, ActionMode::Steer, Autoreset::NextStep, None).unwrap();
        let seeds: Vec<u64> = (0..n as u64).collect();
        b.seed(&seeds).unwrap();
        b.reset_random();
        let mut e = Episode::new(c, ActionMode::Steer, None).unwrap();
        let i = 1500;
        e.seed(seeds[i]);
        e.reset_random();
        let mut buf = Buf::new(n);
        let mut pending = false;
        for t in 0..200 {
            let acts: Vec<f64> = (0..n).map(|k| action(t, k)).collect();
            b.step(&acts, buf.out()).unwrap();
            if pending {
                e.reset_random();
                pending = false;
                assert_eq!(buf.rew[i], 0.0);
            } else {
                let r = e.step(acts[i]).unwrap();
                assert_eq!(buf.rew[i].to_bits(), r.reward.to_bits());
                pending = r.outcome.is_done();
            }
            assert_eq!(&buf.obs[4 * i..4 * i + 4], &obs_of(&e));
        }
    }

    #[test]
    fn threaded_equals_unthreaded() {
        for auto in [Autoreset::NextStep, Autoreset::SameStep] {
            for mode in [ActionMode::Steer, ActionMode::Setpoint] {
                let n = 4096;
                let seeds: Vec<u64> = (0..n as u64).map(|i| i * 31 + 5).collect();
                let mut a = Batch::new(cfg(), n, mode, auto, tracker(mode)).unwrap();
                a.seed(&seeds).unwrap();
                a.reset_random();
                let mut b = a.clone();
                a.set_parallel_threshold(usize::MAX);
                b.set_parallel_threshold(1);
                b.set_autotune(false);
                let mut c = a.clone();
                c.set_parallel_threshold(1); // auto-tuned: a mix of both paths
                let mut bc = Buf::new(n);
                let (mut ba, mut bb) = (Buf::new(n), Buf::new(n));
                for t in 0..150 {
                    let acts: Vec<f64> = (0..n).map(|i| action(t, i)).collect();
                    a.step(&acts, ba.out()).unwrap();
                    b.step(&acts, bb.out()).unwrap();
                    c.step(&acts, bc.out()).unwrap();
                    assert_eq!(ba.obs, bb.obs);
                    assert_eq!(ba.obs, bc.obs);
                    assert_eq!(ba.code, bc.code);
                    assert!(ba
                        .rew
                        .iter()
                        .zip(&bb.rew)
                        .all(|(x, y)| x.to_bits() == y.to_bits()));
                    assert_eq!(ba.term, bb.term);
                    assert_eq!(ba.trunc, bb.trunc);
                    assert_eq!(ba.code, bb.code);
                    assert_eq!(ba.steps, bb.steps);
                    assert_eq!(ba.fsteps, bb.fsteps);
                }
                assert_eq!(a.snapshot(), b.snapshot());
            }
        }
    }

    #[test]
    fn errors_change_nothing() {
        let mut b = Batch::new(cfg(), 3, ActionMode::Steer, Autoreset::NextStep, None).unwrap();
        let mut buf = Buf::new(3);
        assert!(matches!(
            b.step(&[0.0; 3], buf.out()),
            Err(Error::EpisodeState(_))
        ));
        b.seed(&[1, 2, 3]).unwrap();
        b.reset_random();
        let snap = b.snapshot();
        assert!(matches!(
            b.step(&[0.0, f64::NAN, 0.0], buf.out()),
            Err(Error::NonFiniteAction(_))
        ));
        assert!(b.step(&[0.0; 2], buf.out()).is_err());
        assert!(b.seed(&[1]).is_err());
        assert!(b.reset_to(&[0.0, 100.0, 0.0, 0.0]).is_err());
        let err = b
            .reset_to(&[
                0.0, 100.0, 0.0, 0.0, 150.0, 100.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.0,
            ])
            .unwrap_err();
        assert!(err.to_string().contains("x = 150"), "{err}");
        assert_eq!(b.snapshot(), snap);
    }

    #[test]
    fn setpoint_needs_a_tracker_like_episode() {
        let e = Episode::new(cfg(), ActionMode::Setpoint, None).unwrap_err();
        let b = Batch::new(cfg(), 4, ActionMode::Setpoint, Autoreset::NextStep, None).unwrap_err();
        assert_eq!(e, b);
        assert!(Batch::new(cfg(), 0, ActionMode::Steer, Autoreset::NextStep, None).is_err());
        assert!(Autoreset::from_name("sometimes").is_err());
        assert_eq!(
            Autoreset::from_name("same_step").unwrap(),
            Autoreset::SameStep
        );
    }

    #[test]
    fn reset_to_and_snapshot_restore() {
        let mut b = Batch::new(cfg(), 2, ActionMode::Steer, Autoreset::SameStep, None).unwrap();
        b.seed(&[4, 5]).unwrap();
        b.reset_to(&[0.0, 10.5, 0.0, 0.0, 10.0, 100.0, 20.0, 5.0])
            .unwrap();
        let mut buf = Buf::new(2);
        let snap = b.snapshot();
        let mut c = b.clone();
        c.seed(&[9, 9]).unwrap();
        c.restore(&snap).unwrap();
        for t in 0..30 {
            let acts = [0.0, action(t, 1)];
            b.step(&acts, buf.out()).unwrap();
            let (r, code) = (buf.rew.clone(), buf.code.clone());
            c.step(&acts, buf.out()).unwrap();
            assert_eq!(r, buf.rew);
            assert_eq!(code, buf.code);
            if t == 10 {
                // Straight back from y = 10.5 docks on the 11th step.
                assert_eq!(buf.code[0], Outcome::Docked as u8);
                assert_eq!(buf.fsteps[0], 11);
                assert_eq!(buf.fstate[1], 0.0);
            }
        }
        assert_eq!(b.snapshot(), c.snapshot());
        let short = Batch::new(cfg(), 1, ActionMode::Steer, Autoreset::SameStep, None)
            .unwrap()
            .snapshot();
        assert!(b.restore(&short).is_err());
    }
}
