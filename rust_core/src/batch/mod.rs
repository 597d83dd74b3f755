//! N episodes stepped in one call, with autoreset.
//!
//! [`Batch`] holds N rigs in structure-of-arrays form and steps them all with one call that
//! writes observations, rewards, flags and outcome codes into caller-owned buffers: no
//! allocation per step. The per-env work is exactly [`Episode::step`](crate::task::Episode)'s:
//! it calls the same [`controls`](crate::control::controls), [`judge`](crate::task::judge),
//! [`observe`], [`potential`], [`terminal_bonus`](crate::task::terminal_bonus),
//! [`sample_state`] and [`action_to_deg`], and
//! [`step_in_range`](crate::dynamics::step_in_range), which is `dynamics::step`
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
//!
//! With any of the options of [`crate::task::Extras`] on (a randomised rig, observation noise,
//! a steering rate limit: [`TaskConfig::has_options`]), each env also carries its
//! [`Extras`] and the batch steps every env with the scalar code of [`Episode::step`]
//! (`Extras::advance`, no vectorised pass; threads and their tuner as without options), so
//! env `i` is still a single `Episode` seeded alike, bit for bit; without options nothing of
//! this is allocated or run.
//!
//! Modules: `kernel` steps the envs (a block of 64 at a time, the dynamics vectorised), `tuner`
//! picks threaded or serial stepping for large batches, `episodes` runs whole episodes of a
//! Rust-side policy over a batch ([`run_episodes`]); this one holds [`Batch`] itself.

mod episodes;
mod kernel;
mod tuner;

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

use crate::control::{check_tracker, ActionMode, SetpointTracker};
use crate::dynamics::{Params, State};
use crate::error::{Error, Result};
pub use crate::isa::{kernel_isa, KernelIsa};
use crate::task::{
    action_to_deg, observe, potential, sample_state, Extras, ExtrasSnapshot, Outcome, ResetRange,
    TaskConfig, OBS_DIM,
};
pub use episodes::{
    run_episodes, run_episodes_blocks, run_episodes_seeded, run_episodes_with,
    try_run_episodes_blocks, EpisodeRecord,
};
use kernel::{Lanes, Shared};
use tuner::Tuner;

/// Batches at least this large are stepped on several threads by default.
pub const PARALLEL_THRESHOLD: usize = 1024;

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

/// Caller-owned output buffers of [`Batch::step`]. Lengths: `obs` and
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
    /// Per env, the options' state (empty when no option is on).
    pub extras: Vec<ExtrasSnapshot>,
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
    /// Per env when `cfg.has_options()`, else empty.
    extras: Vec<Extras>,
    started: bool,
    parallel_threshold: usize,
    autotune: bool,
    tuner: Tuner,
    /// The build of the kernel that steps ([`KernelIsa::detect`] unless set).
    kernel: KernelIsa,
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
            extras: if cfg.has_options() {
                vec![Extras::new(&cfg, 0); n]
            } else {
                Vec::new()
            },
            started: false,
            parallel_threshold: PARALLEL_THRESHOLD,
            autotune: true,
            tuner: Tuner::default(),
            kernel: KernelIsa::detect(),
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
    /// Env `i`'s rig in its current episode (the configuration's unless randomised).
    pub fn params(&self, i: usize) -> Params {
        self.extras.get(i).map_or(self.cfg.params, |e| e.params)
    }
    /// Env `i`'s steering angle applied in its last step (0 after a reset), when an option
    /// is on (`None` otherwise: it is not kept).
    pub fn last_theta_deg(&self, i: usize) -> Option<f64> {
        self.extras.get(i).map(|e| e.theta_deg)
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

    /// On, steps run the target's baseline build of the kernel (SSE2 on x86-64) even on a
    /// CPU with AVX2 or AVX-512; off, the widest build the CPU has ([`kernel_isa`] says
    /// which). The results are the same bits either way (tested); this is for checking
    /// that, and it is slower.
    pub fn set_baseline_kernel(&mut self, on: bool) {
        self.kernel = if on {
            KernelIsa::Baseline
        } else {
            KernelIsa::detect()
        };
    }

    /// Steps run this build of the kernel; `Error::Incompatible` if the CPU lacks it. The
    /// results are the same bits with every build (tested).
    pub fn set_kernel(&mut self, isa: KernelIsa) -> Result<()> {
        if !isa.supported() {
            return Err(Error::Incompatible {
                field: "kernel",
                message: "needs instructions this CPU does not have",
            });
        }
        self.kernel = isa;
        Ok(())
    }

    /// The build of the kernel that steps.
    pub fn kernel(&self) -> KernelIsa {
        self.kernel
    }

    /// Reseeds env `i`'s reset RNG with `seeds[i]`, exactly as `Episode::seed`.
    pub fn seed(&mut self, seeds: &[u64]) -> Result<()> {
        check_len("seeds", seeds.len(), self.len())?;
        for (i, &s) in seeds.iter().enumerate() {
            self.seed_one(i, s);
        }
        Ok(())
    }

    /// Reseeds one env's reset RNG (and its options' generators).
    pub fn seed_one(&mut self, i: usize, seed: u64) {
        self.rng[i] = ChaCha8Rng::seed_from_u64(seed);
        if let Some(e) = self.extras.get_mut(i) {
            e.seed(seed);
        }
    }

    fn begin(&mut self, i: usize, s: State) {
        self.x[i] = s.x;
        self.y[i] = s.y;
        self.alpha[i] = s.alpha;
        self.beta[i] = s.beta;
        self.phi[i] = potential(&s);
        self.steps[i] = 0;
        self.outcome[i] = Outcome::Running;
        if let Some(e) = self.extras.get_mut(i) {
            e.begin(&self.cfg, &s);
        }
    }

    /// Starts a new episode in every env, drawn from each env's RNG (as `Episode::reset_random`).
    pub fn reset_random(&mut self) {
        let range = self.cfg.reset;
        self.reset_random_from(&range);
    }

    fn reset_random_from(&mut self, range: &ResetRange) {
        for i in 0..self.len() {
            let s = sample_state(&mut self.rng[i], range);
            self.begin(i, s);
        }
        self.started = true;
    }

    /// Starts a new episode in every env drawn from `range` instead of the configured box
    /// (for these episodes only: autoresets draw from the configured one), as
    /// `Episode::reset_random_in`; validated first, nothing changes on error.
    pub fn reset_random_in(&mut self, range: &ResetRange) -> Result<()> {
        self.cfg.validate_start(range)?;
        self.reset_random_from(range);
        Ok(())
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
            let o = match self.extras.get(i) {
                Some(e) => e.obs,
                None => observe(&self.cfg, &self.state(i)),
            };
            obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&o);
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
            isa: self.kernel,
        };
        let lanes = Lanes {
            x: &mut self.x,
            y: &mut self.y,
            alpha: &mut self.alpha,
            beta: &mut self.beta,
            phi: &mut self.phi,
            steps: &mut self.steps,
            outcome: &mut self.outcome,
            rng: &mut self.rng,
            extras: &mut self.extras,
            actions,
            out,
        };
        let tuner = self.autotune.then_some(&mut self.tuner);
        tuner::run(&shared, lanes, self.parallel_threshold, tuner);
        Ok(())
    }

    /// Keeps only the envs `i` with `keep[i]`, in order (their states, steps, outcomes and
    /// RNGs move with them, bit for bit); `keep` must have one entry per env and keep at
    /// least one.
    pub(crate) fn retain(&mut self, keep: &[bool]) {
        debug_assert_eq!(keep.len(), self.len());
        fn filter<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&false));
        }
        filter(&mut self.x, keep);
        filter(&mut self.y, keep);
        filter(&mut self.alpha, keep);
        filter(&mut self.beta, keep);
        filter(&mut self.phi, keep);
        filter(&mut self.steps, keep);
        filter(&mut self.outcome, keep);
        filter(&mut self.rng, keep);
        if !self.extras.is_empty() {
            filter(&mut self.extras, keep);
        }
    }

    pub fn snapshot(&self) -> BatchSnapshot {
        BatchSnapshot {
            states: (0..self.len()).map(|i| self.state(i)).collect(),
            steps: self.steps.clone(),
            outcomes: self.outcome.clone(),
            started: self.started,
            rng_seeds: self.rng.iter().map(|r| r.get_seed()).collect(),
            rng_word_pos: self.rng.iter().map(|r| r.get_word_pos()).collect(),
            extras: self.extras.iter().map(Extras::snapshot).collect(),
        }
    }

    /// Restores a snapshot taken from a batch of the same size.
    pub fn restore(&mut self, snap: &BatchSnapshot) -> Result<()> {
        let n = self.len();
        let ok = snap.states.len() == n
            && snap.steps.len() == n
            && snap.outcomes.len() == n
            && snap.rng_seeds.len() == n
            && snap.rng_word_pos.len() == n
            && snap.extras.len() == self.extras.len();
        if !ok {
            return Err(Error::Restore(format!(
                "the snapshot is not of a batch of {n} envs with these options"
            )));
        }
        if !snap.states.iter().all(State::is_finite) {
            return Err(Error::Restore("a state is not finite".into()));
        }
        let mut extras = self.extras.clone();
        for (i, (e, es)) in extras.iter_mut().zip(&snap.extras).enumerate() {
            e.restore(es, snap.rng_seeds[i])?;
        }
        self.extras = extras;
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
    use crate::dynamics::Model;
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
        e.obs()
    }

    /// Configurations with every option on, alone and together.
    fn option_cfgs() -> Vec<TaskConfig> {
        let r = crate::task::Randomize {
            v: Some((0.8, 1.2)),
            cab_length: Some((1.5, 2.5)),
            trailer_length: Some((6.0, 10.0)),
        };
        vec![
            TaskConfig {
                randomize: r,
                ..cfg()
            },
            TaskConfig {
                obs_noise: [2.0, 0.0, 3.0, 1.5],
                ..cfg()
            },
            TaskConfig {
                steer_rate_deg: Some(4.0),
                ..cfg()
            },
            TaskConfig {
                randomize: r,
                obs_noise: [1.0; 4],
                steer_rate_deg: Some(2.5),
                model: Model::Kinematic,
                reset: crate::task::ResetRange::HARD,
                ..cfg()
            },
        ]
    }

    /// Every build of the kernel the CPU has (baseline, AVX2, AVX-512) gives the baseline's
    /// bits: every output, every step, in every mode, model and autoreset, over several
    /// blocks and a partial one.
    #[test]
    fn every_kernel_build_agrees_with_the_baseline() {
        let isas: Vec<KernelIsa> = KernelIsa::ALL
            .into_iter()
            .filter(|k| k.supported())
            .collect();
        assert_eq!(isas[0], KernelIsa::Baseline);
        assert_eq!(*isas.last().unwrap(), KernelIsa::detect());
        let n = 3 * 64 + 17;
        for model in [Model::Paper, Model::Kinematic] {
            for auto in [Autoreset::NextStep, Autoreset::SameStep] {
                for mode in [ActionMode::Steer, ActionMode::Hitch, ActionMode::Setpoint] {
                    let c = TaskConfig { model, ..cfg() };
                    let seeds: Vec<u64> = (0..n as u64).map(|i| 31 + 3 * i).collect();
                    let mut runs: Vec<(Batch, Buf)> = isas
                        .iter()
                        .map(|&isa| {
                            let mut b = Batch::new(c, n, mode, auto, tracker(mode)).unwrap();
                            b.seed(&seeds).unwrap();
                            b.reset_random();
                            b.set_kernel(isa).unwrap();
                            assert_eq!(b.kernel(), isa);
                            (b, Buf::new(n))
                        })
                        .collect();
                    let mut ends = 0;
                    for t in 0..200 {
                        let acts: Vec<f64> = (0..n).map(|i| action(t, i)).collect();
                        for (b, buf) in runs.iter_mut() {
                            b.step(&acts, buf.out()).unwrap();
                        }
                        let a = &runs[0].1;
                        let f32s = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        let f64s = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        for (isa, (_, b)) in isas.iter().zip(&runs).skip(1) {
                            let at = format!("{isa:?} {model:?} {mode:?} {auto:?} t {t}");
                            assert_eq!(f32s(&a.obs), f32s(&b.obs), "{at}");
                            assert_eq!(f64s(&a.rew), f64s(&b.rew), "{at}");
                            assert_eq!(f64s(&a.state), f64s(&b.state), "{at}");
                            assert_eq!((&a.term, &a.trunc, &a.code), (&b.term, &b.trunc, &b.code));
                            assert_eq!(a.steps, b.steps, "{at}");
                            assert_eq!(f32s(&a.fobs), f32s(&b.fobs), "{at}");
                            assert_eq!(f64s(&a.fstate), f64s(&b.fstate), "{at}");
                            assert_eq!(a.fsteps, b.fsteps, "{at}");
                        }
                        ends += a.code.iter().filter(|&&o| o != 0).count();
                    }
                    assert!(ends > 50, "too few episode ends to compare: {ends}");
                }
            }
        }
    }

    /// `set_baseline_kernel` switches between the baseline and the detected build;
    /// `set_kernel` refuses a build the CPU lacks (with a typed error, no panic).
    #[test]
    fn kernel_selection() {
        let mut b = Batch::new(cfg(), 4, ActionMode::Steer, Autoreset::NextStep, None).unwrap();
        assert_eq!(b.kernel(), KernelIsa::detect());
        assert_eq!(kernel_isa(), KernelIsa::detect().name());
        b.set_baseline_kernel(true);
        assert_eq!(b.kernel(), KernelIsa::Baseline);
        b.set_baseline_kernel(false);
        assert_eq!(b.kernel(), KernelIsa::detect());
        for isa in KernelIsa::ALL {
            match b.set_kernel(isa) {
                Ok(()) => assert!(isa.supported() && b.kernel() == isa),
                Err(e) => {
                    assert!(!isa.supported(), "{isa:?}");
                    assert!(e.to_string().starts_with("kernel "), "{e}");
                }
            }
        }
    }

    #[test]
    fn batch_with_options_equals_episodes() {
        for c in option_cfgs() {
            assert!(c.has_options());
            for auto in [Autoreset::NextStep, Autoreset::SameStep] {
                for mode in [ActionMode::Steer, ActionMode::Hitch, ActionMode::Setpoint] {
                    check_against_episodes_with(c, mode, auto, 12, 300);
                }
            }
        }
    }

    /// Large enough for the threads (and the tuner's mix of threaded and serial steps).
    #[test]
    fn batch_with_options_threaded_equals_episodes() {
        let c = option_cfgs()[3];
        check_against_episodes_with(c, ActionMode::Setpoint, Autoreset::SameStep, 2048, 100);
        check_against_episodes_with(c, ActionMode::Steer, Autoreset::NextStep, 2048, 100);
        // Always threaded, against always serial.
        let n = 2048;
        let mut a = Batch::new(c, n, ActionMode::Steer, Autoreset::SameStep, None).unwrap();
        a.seed(&(0..n as u64).collect::<Vec<_>>()).unwrap();
        a.reset_random();
        let mut b = a.clone();
        a.set_parallel_threshold(usize::MAX);
        b.set_parallel_threshold(1);
        b.set_autotune(false);
        let (mut ba, mut bb) = (Buf::new(n), Buf::new(n));
        for t in 0..80 {
            let acts: Vec<f64> = (0..n).map(|i| action(t, i)).collect();
            a.step(&acts, ba.out()).unwrap();
            b.step(&acts, bb.out()).unwrap();
            assert_eq!(ba.obs, bb.obs);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ba.fobs), bits(&bb.fobs));
        }
        assert_eq!(a.snapshot(), b.snapshot());
    }

    #[test]
    fn options_snapshot_retain_and_start_boxes() {
        let c = option_cfgs()[3];
        let mut b = Batch::new(c, 5, ActionMode::Steer, Autoreset::SameStep, None).unwrap();
        b.seed(&[1, 2, 3, 4, 5]).unwrap();
        b.reset_random();
        let mut buf = Buf::new(5);
        for t in 0..40 {
            let acts: Vec<f64> = (0..5).map(|i| action(t, i)).collect();
            b.step(&acts, buf.out()).unwrap();
        }
        let snap = b.snapshot();
        assert_eq!(snap.extras.len(), 5);
        let mut c2 = Batch::new(c, 5, ActionMode::Steer, Autoreset::SameStep, None).unwrap();
        c2.restore(&snap).unwrap();
        let mut buf2 = Buf::new(5);
        for t in 0..80 {
            let acts: Vec<f64> = (0..5).map(|i| action(t, i)).collect();
            b.step(&acts, buf.out()).unwrap();
            c2.step(&acts, buf2.out()).unwrap();
            assert_eq!(buf.obs, buf2.obs);
            assert_eq!(buf.rew, buf2.rew);
        }
        // A snapshot of a batch without options does not fit one with them.
        let plain = Batch::new(cfg(), 5, ActionMode::Steer, Autoreset::SameStep, None).unwrap();
        assert!(c2.restore(&plain.snapshot()).is_err());
        // Retain keeps each env's options' state with it.
        let mut d = b.clone();
        d.retain(&[false, true, false, true, true]);
        assert_eq!(d.params(0), b.params(1));
        assert_eq!(d.params(2), b.params(4));
        // A start box for one reset, validated.
        let tiny = crate::task::ResetRange {
            x: (1.0, 2.0),
            y: (50.0, 51.0),
            alpha_deg: (0.0, 1.0),
            beta_deg: (-1.0, 0.0),
        };
        b.reset_random_in(&tiny).unwrap();
        for i in 0..5 {
            let [x, y, _, _] = b.state(i).to_degrees();
            assert!((1.0..=2.0).contains(&x) && (50.0..=51.0).contains(&y));
        }
        let bad = crate::task::ResetRange {
            x: (-200.0, 0.0),
            ..tiny
        };
        let before = b.snapshot();
        let e = b.reset_random_in(&bad).unwrap_err().to_string();
        assert!(e.contains("start x"), "{e}");
        assert_eq!(b.snapshot(), before);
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
        assert!(matches!(b, Error::Incompatible { .. }), "{b:?}");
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
