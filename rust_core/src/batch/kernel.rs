//! The batch's kernel: every env of a [`Lanes`] stepped a block of [`BLOCK`] at a time, in
//! three passes (the controls, the vectorised dynamics, the commit that redoes the envs the
//! vectorised pass got wrong), serially or split across rayon's threads.

use rand_chacha::ChaCha8Rng;

use super::{Autoreset, Outputs};
use crate::control::{controls, ActionMode, SetpointTracker, MAX_ANGLE_DEG};
use crate::dynamics::{step_in_range, Model, State};
use crate::isa::KernelIsa;
use crate::task::{
    judge, observe, potential, reward, sample_state, start_of_step, terminal_bonus, Extras,
    Outcome, TaskConfig, OBS_DIM,
};

/// Per-env state of a batch, one slice per field. Split recursively for threads.
pub(super) struct Lanes<'a> {
    pub(super) x: &'a mut [f64],
    pub(super) y: &'a mut [f64],
    pub(super) alpha: &'a mut [f64],
    pub(super) beta: &'a mut [f64],
    /// `potential` of the current state, cached (the same value, bit for bit).
    pub(super) phi: &'a mut [f64],
    pub(super) steps: &'a mut [u32],
    pub(super) outcome: &'a mut [Outcome],
    pub(super) rng: &'a mut [ChaCha8Rng],
    /// Per env when an option is on (then every env takes `run_scalar`), else empty.
    pub(super) extras: &'a mut [Extras],
    pub(super) actions: &'a [f64],
    pub(super) out: Outputs<'a>,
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
    pub(super) fn len(&self) -> usize {
        self.x.len()
    }

    /// Starts env `j`'s next episode from `cfg`'s reset box: its step count, outcome and
    /// cached potential; returns the start.
    #[inline]
    fn restart(&mut self, j: usize, cfg: &TaskConfig) -> State {
        let s = sample_state(&mut self.rng[j], &cfg.reset);
        self.steps[j] = 0;
        self.outcome[j] = Outcome::Running;
        self.phi[j] = potential(&s);
        s
    }

    /// Env `j`'s episode after a step that did not reset it: its step count, outcome and
    /// cached potential.
    #[inline]
    fn keep(&mut self, j: usize, steps: u32, outcome: Outcome, phi: f64) {
        self.steps[j] = steps;
        self.outcome[j] = outcome;
        self.phi[j] = phi;
    }

    /// SAME_STEP, env `j`'s episode ended in this step: its last observation (`obs`, called
    /// only if it is asked for), state and length into the `final_*` outputs asked for.
    #[inline]
    fn write_final(
        &mut self,
        j: usize,
        obs: impl FnOnce() -> [f32; OBS_DIM],
        last: &State,
        steps: u32,
    ) {
        if let Some(fo) = self.out.final_obs.as_deref_mut() {
            fo[j * OBS_DIM..(j + 1) * OBS_DIM].copy_from_slice(&obs());
        }
        if let Some(fs) = self.out.final_state_deg.as_deref_mut() {
            fs[j * 4..j * 4 + 4].copy_from_slice(&last.to_degrees());
        }
        if let Some(fsn) = self.out.final_steps.as_deref_mut() {
            fsn[j] = steps as i64;
        }
    }

    /// Env `j`'s state after the step and the step's outputs.
    #[inline]
    fn store(&mut self, j: usize, s: &State, obs: &[f32; OBS_DIM], reward: f64, code: Outcome) {
        self.x[j] = s.x;
        self.y[j] = s.y;
        self.alpha[j] = s.alpha;
        self.beta[j] = s.beta;
        self.out.obs[j * OBS_DIM..(j + 1) * OBS_DIM].copy_from_slice(obs);
        self.out.rewards[j] = reward;
        self.out.terminated[j] = code.is_terminal();
        self.out.truncated[j] = code == Outcome::Truncated;
        self.out.outcomes[j] = code as u8;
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
        let (e0, e1) = if self.extras.is_empty() {
            (Default::default(), Default::default())
        } else {
            self.extras.split_at_mut(at)
        };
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
                extras: e0,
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
                extras: e1,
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
pub(super) struct Shared<'a> {
    pub(super) cfg: &'a TaskConfig,
    pub(super) mode: ActionMode,
    pub(super) autoreset: Autoreset,
    pub(super) tracker: Option<&'a dyn SetpointTracker>,
    /// `cfg.params.small_asin()`, decided once per step.
    pub(super) small_asin: bool,
    /// The build of the kernel to run (one the CPU has: `Batch::set_kernel` checks).
    pub(super) isa: KernelIsa,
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

/// The vectorised pass over a block's `m` envs: every env's step (exactly `dynamics::step`,
/// see `step_in_range`), judged as if the rear had not crossed the dock line, with its
/// potential, observation, reward and outcome code, into `sc`. It marks in `sc.special` the
/// envs it got wrong (reset by NextStep, crossed the dock line, ended in a
/// SameStep step). With AVX2 (detected at run time) it runs 4 lanes wide, otherwise 2 (SSE2);
/// both round every lane as scalar code does, so the bits are the same on every x86-64 CPU.
/// (The step runs `vector_pass_any` inside `Shared::run_blocks_avx2`; this is the pass alone,
/// for the test that the two builds agree.)
#[cfg(test)]
fn vector_pass(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        match sh.isa {
            // SAFETY: `Shared::isa` is a build the CPU supports (the tests set it so).
            KernelIsa::Avx512 => return unsafe { vector_pass_avx512(sh, sc, m) },
            KernelIsa::Avx2 => return unsafe { vector_pass_avx2(sh, sc, m) },
            KernelIsa::Baseline => {}
        }
    }
    vector_pass_any(sh, sc, m);
}

#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
unsafe fn vector_pass_avx2(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
    vector_pass_any(sh, sc, m);
}

#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
unsafe fn vector_pass_avx512(sh: &Shared<'_>, sc: &mut Scratch, m: usize) {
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
    /// Steps every env of `l` serially, a block at a time (with options on: one env at a
    /// time, `run_scalar`).
    pub(super) fn run(&self, l: &mut Lanes<'_>) {
        if !l.extras.is_empty() {
            self.run_scalar(l);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        {
            match self.isa {
                // SAFETY: `isa` is only ever a build the CPU supports (`Batch::set_kernel`
                // checks `KernelIsa::supported`).
                KernelIsa::Avx512 => return unsafe { self.run_blocks_avx512(l) },
                KernelIsa::Avx2 => return unsafe { self.run_blocks_avx2(l) },
                KernelIsa::Baseline => {}
            }
        }
        self.run_blocks(l);
    }

    /// `run_blocks` built for AVX-512: the vectorised pass 8 lanes wide (about a quarter off
    /// a steer step against AVX2 on a Xeon with AVX-512, `batch` criterion bench).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
    unsafe fn run_blocks_avx512(&self, l: &mut Lanes<'_>) {
        self.run_blocks(l);
    }

    /// `run_blocks` built for AVX2: the scalar passes around the vectorised one are copies,
    /// selects and a few products, which AVX2 widens too (and rounds as scalar code does).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_blocks_avx2(&self, l: &mut Lanes<'_>) {
        self.run_blocks(l);
    }

    /// Every env of `l`, a block at a time: controls, the vectorised pass, the commit.
    #[inline(always)]
    fn run_blocks(&self, l: &mut Lanes<'_>) {
        let mut sc = Scratch::new();
        let n = l.len();
        let mut start = 0;
        while start < n {
            let m = BLOCK.min(n - start);
            self.prepare(l, start, m, &mut sc);
            vector_pass_any(self, &mut sc, m);
            self.commit(l, start, m, &sc);
            self.write_extras(l, start, m);
            start += m;
        }
    }

    /// The step with options on (actions validated by the caller): every env exactly as
    /// `Episode::step` (`Extras::advance`, the step limit, the reward, the noisy observation)
    /// and `Episode::reset_random` with the autoreset, one after the other.
    fn run_scalar(&self, l: &mut Lanes<'_>) {
        let cfg = self.cfg;
        let next_step = self.autoreset == Autoreset::NextStep;
        for j in 0..l.len() {
            let before = State {
                x: l.x[j],
                y: l.y[j],
                alpha: l.alpha[j],
                beta: l.beta[j],
            };
            let (state, reward, code) = if next_step && l.outcome[j].is_done() {
                let s = l.restart(j, cfg);
                l.extras[j].begin(cfg, &s);
                (s, 0.0, Outcome::Running)
            } else {
                let action_deg = l.actions[j].clamp(-1.0, 1.0) * MAX_ANGLE_DEG;
                let ex = &mut l.extras[j];
                let (next, mut outcome, _) =
                    ex.advance(cfg, self.mode, self.tracker, &before, action_deg);
                let steps = l.steps[j] + 1;
                if outcome == Outcome::Running && steps >= cfg.max_steps {
                    outcome = Outcome::Truncated;
                }
                let phi = potential(&next);
                let reward = phi - l.phi[j] + terminal_bonus(outcome);
                let obs = ex.observe_store(cfg, &next);
                if !next_step && outcome.is_done() {
                    l.write_final(j, || obs, &next, steps);
                    let s = l.restart(j, cfg);
                    l.extras[j].begin(cfg, &s);
                    (s, reward, outcome)
                } else {
                    l.keep(j, steps, outcome, phi);
                    (next, reward, outcome)
                }
            };
            let obs = l.extras[j].obs;
            l.store(j, &state, &obs, reward, code);
            if let Some(sd) = l.out.state_deg.as_deref_mut() {
                sd[j * 4..j * 4 + 4].copy_from_slice(&state.to_degrees());
            }
            if let Some(st) = l.out.steps.as_deref_mut() {
                st[j] = l.steps[j] as i64;
            }
        }
    }

    /// The scalar pass before the vectorised one: each env's controls (the tracker is a trait
    /// object) and what the vectorised pass overwrites.
    #[inline(always)]
    fn prepare(&self, l: &Lanes<'_>, start: usize, m: usize, sc: &mut Scratch) {
        if self.mode == ActionMode::Steer {
            self.prepare_steer(l, start, m, sc);
            return;
        }
        if let (ActionMode::Setpoint, Some(tracker)) = (self.mode, self.tracker) {
            self.prepare_setpoint(l, start, m, sc, tracker);
            return;
        }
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

    /// What both fast forms of `prepare` copy: where each env's step starts (no hitch), its
    /// potential and step count, and whether NextStep resets it.
    #[inline(always)]
    fn copy_starts(&self, l: &Lanes<'_>, start: usize, m: usize, sc: &mut Scratch) {
        let next_step = self.autoreset == Autoreset::NextStep;
        let r = start..start + m;
        let (x, y, alpha, beta) = (
            &l.x[r.clone()],
            &l.y[r.clone()],
            &l.alpha[r.clone()],
            &l.beta[r.clone()],
        );
        let (phi, steps, outcome) = (&l.phi[r.clone()], &l.steps[r.clone()], &l.outcome[r]);
        for k in 0..m {
            sc.x0[k] = x[k];
            sc.y0[k] = y[k];
            sc.alpha0[k] = alpha[k];
            sc.beta0[k] = beta[k];
            sc.phi_prev[k] = phi[k];
            sc.steps_prev[k] = steps[k];
            sc.reset[k] = (next_step && outcome[k].is_done()) as u32;
        }
    }

    /// `prepare` in steer mode: the action is the steering angle and the step starts where
    /// the env is (no tracker, no hitch), so the pass is plain copies and one select, without
    /// `controls`' branches. The same values as the general loop, bit for bit.
    #[inline(always)]
    fn prepare_steer(&self, l: &Lanes<'_>, start: usize, m: usize, sc: &mut Scratch) {
        self.copy_starts(l, start, m, sc);
        for (k, &a) in l.actions[start..start + m].iter().enumerate() {
            // An env that NextStep resets is stepped too (steering 0), and the step thrown
            // away; its action may be anything, and is not used.
            let theta = (a.clamp(-1.0, 1.0) * MAX_ANGLE_DEG).to_radians();
            sc.theta[k] = if sc.reset[k] != 0 { 0.0 } else { theta };
        }
    }

    /// `prepare` in setpoint mode: the hitch errors of the whole block, one tracker call for
    /// them all (FLC_C's `infer_block`), then the steering angles, in loops without the
    /// per-env `controls` (its match and trait-object call). The same values as the general
    /// loop, bit for bit: `gamma = beta' - beta` in degrees, theta 0 if not finite, clamped
    /// to the steering limit. An env that NextStep resets gets FLC_C too (it has no side
    /// effects), and steering 0.
    #[inline(always)]
    fn prepare_setpoint(
        &self,
        l: &Lanes<'_>,
        start: usize,
        m: usize,
        sc: &mut Scratch,
        tracker: &dyn SetpointTracker,
    ) {
        self.copy_starts(l, start, m, sc);
        let (beta, actions) = (&l.beta[start..start + m], &l.actions[start..start + m]);
        let mut gamma = [0.0f64; BLOCK];
        for ((g, &a), &b) in gamma.iter_mut().zip(actions).zip(beta) {
            // Validated by the caller: finite.
            *g = a.clamp(-1.0, 1.0) * MAX_ANGLE_DEG - b.to_degrees();
        }
        let mut theta = [0.0f64; BLOCK];
        tracker.theta_deg_block(&gamma[..m], &mut theta[..m]);
        for (k, &t) in theta[..m].iter().enumerate() {
            let t = if t.is_finite() { t } else { 0.0 };
            let t = t.clamp(-MAX_ANGLE_DEG, MAX_ANGLE_DEG).to_radians();
            sc.theta[k] = if sc.reset[k] != 0 { 0.0 } else { t };
        }
    }

    /// The scalar pass after the vectorised one: writes its results to the lanes and outputs
    /// as if every env's step were ordinary (loops without branches), then redoes the envs it
    /// marked (see `redo`), overwriting what was written for them.
    #[inline(always)]
    fn commit(&self, l: &mut Lanes<'_>, start: usize, m: usize, sc: &Scratch) {
        {
            let r = start..start + m;
            let (x, y) = (&mut l.x[r.clone()], &mut l.y[r.clone()]);
            let (alpha, beta) = (&mut l.alpha[r.clone()], &mut l.beta[r.clone()]);
            let (steps, phi) = (&mut l.steps[r.clone()], &mut l.phi[r.clone()]);
            let outcome = &mut l.outcome[r.clone()];
            let out = &mut l.out;
            let rewards = &mut out.rewards[r.clone()];
            let (term, trunc) = (
                &mut out.terminated[r.clone()],
                &mut out.truncated[r.clone()],
            );
            let codes = &mut out.outcomes[r];
            for k in 0..m {
                x[k] = sc.x1[k];
                y[k] = sc.y1[k];
                alpha[k] = sc.alpha1[k];
                beta[k] = sc.beta1[k];
                steps[k] = sc.steps_prev[k] + 1;
                phi[k] = sc.phi1[k];
                rewards[k] = sc.reward[k];
                let c = sc.code[k];
                // The vectorised pass gives Running, Jackknifed, OutOfBounds or Truncated.
                outcome[k] = if c == Outcome::Jackknifed as u32 {
                    Outcome::Jackknifed
                } else if c == Outcome::OutOfBounds as u32 {
                    Outcome::OutOfBounds
                } else if c == Outcome::Truncated as u32 {
                    Outcome::Truncated
                } else {
                    Outcome::Running
                };
                term[k] = (c == Outcome::Jackknifed as u32) | (c == Outcome::OutOfBounds as u32);
                trunc[k] = c == Outcome::Truncated as u32;
                codes[k] = c as u8;
            }
            let obs = &mut out.obs[start * OBS_DIM..(start + m) * OBS_DIM];
            for (k, o) in obs.chunks_exact_mut(OBS_DIM).enumerate() {
                for (d, v) in o.iter_mut().enumerate() {
                    *v = sc.obs1[d][k];
                }
            }
        }
        for k in 0..m {
            if sc.special[k] != 0 {
                let j = start + k;
                let (state, reward, code) = self.redo(l, j, k, sc);
                l.store(j, &state, &observe(self.cfg, &state), reward, code);
            }
        }
    }

    /// Env `j` (block slot `k`), which the vectorised pass got wrong, stepped exactly as
    /// `Episode::step` and `Episode::reset_random` would: its episode's bookkeeping and the
    /// `final_*` outputs are updated here; returns the state kept, the reward and the outcome.
    fn redo(&self, l: &mut Lanes<'_>, j: usize, k: usize, sc: &Scratch) -> (State, f64, Outcome) {
        if sc.reset[k] != 0 {
            // Ended in the previous step: reset now, ignore the action.
            return (l.restart(j, self.cfg), 0.0, Outcome::Running);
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
            l.write_final(j, || observe(self.cfg, &next), &next, steps);
            (l.restart(j, self.cfg), reward, outcome)
        } else {
            l.keep(j, steps, outcome, phi_next);
            (next, reward, outcome)
        }
    }

    /// The optional per-env outputs, from the lanes as the step left them.
    #[inline(always)]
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
    pub(super) fn run_parallel(&self, mut l: Lanes<'_>, chunk: usize) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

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
                        max_steps: 60,
                        ..TaskConfig::default()
                    };
                    let sh = Shared {
                        cfg: &c,
                        mode: ActionMode::Steer,
                        autoreset: auto,
                        tracker: None,
                        small_asin: c.params.small_asin(),
                        isa: KernelIsa::Baseline,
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
                    let start = a;
                    vector_pass_any(&sh, &mut a, BLOCK - 3);
                    // Every build this CPU runs against the generic code.
                    for isa in KernelIsa::ALL.into_iter().filter(|k| k.supported()) {
                        let mut b = start;
                        vector_pass(&Shared { isa, ..sh }, &mut b, BLOCK - 3);
                        let bits = |v: &[f64; BLOCK]| v.map(f64::to_bits);
                        assert_eq!(bits(&a.x1), bits(&b.x1), "{isa:?}");
                        assert_eq!(bits(&a.y1), bits(&b.y1), "{isa:?}");
                        assert_eq!(bits(&a.alpha1), bits(&b.alpha1), "{isa:?}");
                        assert_eq!(bits(&a.beta1), bits(&b.beta1), "{isa:?}");
                        assert_eq!(bits(&a.phi1), bits(&b.phi1), "{isa:?}");
                        assert_eq!(bits(&a.reward), bits(&b.reward), "{isa:?}");
                        for d in 0..OBS_DIM {
                            let f = |v: &[f32; BLOCK]| v.map(f32::to_bits);
                            assert_eq!(f(&a.obs1[d]), f(&b.obs1[d]), "{isa:?}");
                        }
                        assert_eq!(a.code, b.code, "{isa:?}");
                        assert_eq!(a.special, b.special, "{isa:?}");
                    }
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
}
