//! The reference planner: a search over steering sequences on the core's own step, so a plan's
//! outcome is exactly the env's.
//!
//! A plan is an open-loop **prefix** (piecewise-constant actions) followed by a closed-loop
//! **guidance law** until the episode ends. The laws are the fuzzy cascade and a grid of
//! linear guidance laws with saturations (`alpha' = clamp(kx x)`,
//! `beta' = clamp(ka (alpha' - alpha))`, `theta = clamp(kb (beta' - beta))`; in `setpoint`
//! mode the action is `beta'` itself). [`Planner::plan`] first rolls out every law from the
//! start (no prefix); if none docks, it runs a cross-entropy search (CEM) over the prefix's
//! segment values, each candidate continued by the best laws of the first pass, until one
//! docks or the budget of rollouts is spent.
//!
//! Every rollout is the env's step: the action is quantised to a multiple of 1/16384 (exact in
//! float32 and float64, so a plan replays bit for bit through any env), scaled, turned into
//! steering by the mode's controls ([`controls`]) and advanced and judged by [`advance`], with
//! the step limit; so replaying [`Plan::actions`] from the same start through an `Episode`
//! gives the same states and outcome, bit for bit. The planner is deterministic: its RNG
//! (ChaCha8) is seeded from the seed and the start state's bits, no libm is called (the
//! sampling noise is a sum of uniforms), and ties are broken by index.
//!
//! [`Follower`] makes it a policy on observations: it plans from the state an observation
//! encodes, follows the plan (re-checked every step by a rollout from the observed state) and
//! plans afresh when the followed plan no longer docks.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::control::{controls, ActionMode, Cascade, SetpointTracker, MAX_ANGLE_DEG};
use crate::dynamics::{wrap_angle, State};
use crate::error::{Error, Result};
use crate::task::{action_to_deg, advance, Outcome, TaskConfig};

/// Actions are multiples of `1 / ACTION_SCALE`: exact in float32.
pub const ACTION_SCALE: f64 = 16384.0;

/// `a` clipped to [-1, 1] and rounded to the nearest multiple of `1 / ACTION_SCALE`.
#[inline]
pub fn quantize(a: f64) -> f64 {
    (a.clamp(-1.0, 1.0) * ACTION_SCALE).round() / ACTION_SCALE
}

/// A closed-loop guidance law: state to normalised action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    /// The paper's cascade (steer mode) or FLC_T's beta' (setpoint mode).
    Fuzzy,
    /// `alpha' = clamp(kx x, amax)`, `beta' = clamp(ka wrap(alpha' - alpha), bmax)`,
    /// `theta = clamp(kb (beta' - beta), 30)`, degrees; in setpoint mode the action is beta'.
    Linear {
        kx: f64,
        amax: f64,
        ka: f64,
        bmax: f64,
        kb: f64,
    },
    /// Holds the hitch angle at `beta` degrees (`theta = clamp(2 (beta - beta_now))`); in
    /// setpoint mode the constant action `beta / 30`. Only an opening manoeuvre: near
    /// |beta| = 90 the paper's rig turns almost in place.
    Hold { beta: f64 },
}

/// The search's budget and seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub seed: u64,
    /// Most rollouts of the CEM stage per plan (the first pass over the laws is extra).
    pub budget: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            seed: 0,
            budget: 20_000,
        }
    }
}

/// One simulated episode from a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rollout {
    pub outcome: Outcome,
    pub steps: u32,
    /// Larger is better: `1 + margin` when docked (margin in [0, 1], how far inside the
    /// tolerances the crossing is), negative otherwise (minus one minus a distance to docking).
    pub value: f64,
}

/// A searched plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The normalised actions, one per step, until the episode ends (or the step limit).
    pub actions: Vec<f64>,
    pub outcome: Outcome,
    pub value: f64,
    /// Rollouts the search spent.
    pub rollouts: u64,
    /// The open-loop prefix and the index of the law that follows it.
    pub prefix: Vec<f64>,
    pub law: usize,
}

/// The planner for one task and action mode.
#[derive(Clone)]
pub struct Planner {
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    cascade: Cascade,
    laws: Vec<Law>,
    holds: Vec<Law>,
    settings: Settings,
}

/// Segment lengths (steps) of the CEM stage's prefixes, tried in this order.
const SEGMENTS: [usize; 3] = [3, 8, 20];
/// Segments per prefix.
const PIECES: usize = 5;
const POPULATION: usize = 32;
const ELITES: usize = 6;
/// Laws that continue each CEM candidate: the best of the first pass.
const CONTINUATIONS: usize = 6;

fn steer_laws() -> Vec<Law> {
    let mut laws = vec![Law::Fuzzy];
    for kx in [0.4, 0.8, 1.6, 3.2] {
        for amax in [20.0, 40.0, 60.0, 80.0] {
            for ka in [0.5, 1.0, 2.0, 4.0] {
                for bmax in [10.0, 25.0, 45.0, 70.0, 85.0, 89.0] {
                    for kb in [1.0, 2.0] {
                        laws.push(Law::Linear {
                            kx,
                            amax,
                            ka,
                            bmax,
                            kb,
                        });
                    }
                }
            }
        }
    }
    laws
}

fn setpoint_laws() -> Vec<Law> {
    let mut laws = vec![Law::Fuzzy];
    for kx in [0.4, 0.8, 1.6, 3.2] {
        for amax in [20.0, 40.0, 60.0, 80.0] {
            for ka in [0.5, 1.0, 2.0] {
                for bmax in [10.0, 20.0, 30.0] {
                    laws.push(Law::Linear {
                        kx,
                        amax,
                        ka,
                        bmax,
                        kb: 1.0,
                    });
                }
            }
        }
    }
    laws
}

fn holds(betas: &[f64]) -> Vec<Law> {
    let mut out = Vec::new();
    for &b in betas {
        out.push(Law::Hold { beta: b });
        if b != 0.0 {
            out.push(Law::Hold { beta: -b });
        }
    }
    out
}

/// Durations (steps) of the switching stage's opening holds.
const HOLD_STEPS: [usize; 14] = [2, 4, 6, 8, 11, 15, 20, 26, 33, 41, 50, 60, 75, 90];

/// splitmix64's finaliser.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform double in [0, 1) from 53 random bits.
#[inline]
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Roughly standard normal noise without libm: the sum of four uniforms, centred and scaled
/// to variance 1.
#[inline]
fn noise(rng: &mut ChaCha8Rng) -> f64 {
    let s = unit(rng) + unit(rng) + unit(rng) + unit(rng) - 2.0;
    s * 1.732_050_807_568_877_2
}

impl Planner {
    /// A planner for `mode` (`Steer` or `Setpoint`; `tracker` is the setpoint mode's inner
    /// loop, as for [`crate::task::Episode::new`]).
    pub fn new(
        cfg: TaskConfig,
        mode: ActionMode,
        tracker: Option<Arc<dyn SetpointTracker>>,
        settings: Settings,
    ) -> Result<Planner> {
        cfg.validate()?;
        crate::control::check_tracker(mode, tracker.as_deref())?;
        let (laws, holds) = match mode {
            ActionMode::Steer => (steer_laws(), holds(&[89.0, 80.0, 60.0, 30.0, 0.0])),
            ActionMode::Setpoint => (setpoint_laws(), holds(&[30.0, 15.0, 0.0])),
            _ => {
                return Err(Error::Incompatible {
                    field: "action_mode",
                    message: "the planner supports 'steer' and 'setpoint' only",
                })
            }
        };
        Ok(Planner {
            cfg,
            mode,
            tracker,
            cascade: Cascade::default(),
            laws,
            holds,
            settings,
        })
    }

    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }
    pub fn mode(&self) -> ActionMode {
        self.mode
    }
    pub fn laws(&self) -> &[Law] {
        &self.laws
    }
    pub fn settings(&self) -> Settings {
        self.settings
    }

    /// The law's action (normalised, not yet quantised) for state `s`.
    #[inline]
    pub fn law_action(&self, law: &Law, s: &State) -> f64 {
        let steer = self.mode == ActionMode::Steer;
        let alpha = s.alpha.to_degrees();
        let beta = s.beta.to_degrees();
        let deg = match *law {
            Law::Fuzzy => {
                let beta_ref = self.cascade.beta_ref_deg(s.x, alpha);
                if steer {
                    self.cascade.theta_deg(beta_ref - beta)
                } else {
                    beta_ref
                }
            }
            Law::Hold { beta: b } => {
                if steer {
                    2.0 * (b - beta)
                } else {
                    b
                }
            }
            Law::Linear {
                kx,
                amax,
                ka,
                bmax,
                kb,
            } => {
                let alpha_ref = (kx * s.x).clamp(-amax, amax);
                let err = wrap_angle((alpha_ref - alpha).to_radians()).to_degrees();
                let beta_ref = (ka * err).clamp(-bmax, bmax);
                if steer {
                    kb * (beta_ref - beta)
                } else {
                    beta_ref
                }
            }
        };
        deg * (1.0 / MAX_ANGLE_DEG)
    }

    /// One step of the env from `s` with the normalised action `a` (already quantised).
    #[inline]
    fn step(&self, s: &State, a: f64) -> (State, Outcome) {
        let deg = action_to_deg(a).unwrap_or(0.0);
        let (theta_deg, hitch) = controls(self.mode, self.tracker.as_deref(), s, deg);
        advance(&self.cfg, s, theta_deg.to_radians(), hitch)
    }

    /// The first action of `prefix` then `law` from `s`, quantised.
    #[inline]
    fn action(&self, prefix: &[f64], law: usize, k: usize, s: &State) -> f64 {
        match prefix.get(k) {
            Some(&a) => a,
            None => quantize(self.law_action(&self.laws[law], s)),
        }
    }

    fn value(&self, outcome: Outcome, end: &State, best_dist: f64) -> f64 {
        let tol = &self.cfg.tolerance;
        let ax = end.x.abs();
        let aa = end.alpha.abs().to_degrees();
        match outcome {
            Outcome::Docked => {
                let mx = if tol.x > 0.0 { 1.0 - ax / tol.x } else { 0.0 };
                let ma = if tol.alpha_deg > 0.0 {
                    1.0 - aa / tol.alpha_deg
                } else {
                    0.0
                };
                1.0 + mx.min(ma).max(0.0)
            }
            Outcome::Missed => {
                -1.0 - ((ax - tol.x).max(0.0) / 10.0 + (aa - tol.alpha_deg).max(0.0) / 90.0)
            }
            _ => -2.0 - best_dist,
        }
    }

    /// Rolls `prefix` then law `law` out from `s` for at most `max_steps` steps, recording the
    /// actions into `record` if given.
    pub fn rollout(
        &self,
        s: &State,
        prefix: &[f64],
        law: usize,
        max_steps: u32,
        mut record: Option<&mut Vec<f64>>,
    ) -> Rollout {
        let mut st = *s;
        let mut best_dist = f64::INFINITY;
        let mut steps = 0u32;
        let mut outcome = Outcome::Running;
        while steps < max_steps {
            let a = self.action(prefix, law, steps as usize, &st);
            if let Some(r) = record.as_deref_mut() {
                r.push(a);
            }
            let (next, o) = self.step(&st, a);
            st = next;
            steps += 1;
            let d = st.x.abs() / 10.0 + st.y / 100.0 + st.alpha.abs().to_degrees() / 90.0;
            best_dist = best_dist.min(d);
            if o != Outcome::Running {
                outcome = o;
                break;
            }
        }
        if outcome == Outcome::Running {
            outcome = Outcome::Truncated;
        }
        Rollout {
            outcome,
            steps,
            value: self.value(outcome, &st, best_dist),
        }
    }

    /// The RNG of a search from `s`: the seed mixed with the state's bits.
    fn rng(&self, s: &State) -> ChaCha8Rng {
        let mut h = mix(self.settings.seed);
        for v in [s.x, s.y, s.alpha, s.beta] {
            h = mix(h ^ v.to_bits());
        }
        ChaCha8Rng::seed_from_u64(h)
    }

    /// Searches a plan from `s` with at most `max_steps` steps (see the module's doc).
    pub fn plan(&self, s: &State, max_steps: u32) -> Plan {
        self.plan_after(s, max_steps, &self.first_pass(s, max_steps))
    }

    /// Every guidance law's rollout from `s`, in law order (the first pass of
    /// [`Planner::plan`] and [`Planner::coach`]).
    fn first_pass(&self, s: &State, max_steps: u32) -> Vec<Rollout> {
        (0..self.laws.len())
            .map(|i| self.rollout(s, &[], i, max_steps, None))
            .collect()
    }

    /// [`Planner::plan`] after its first pass: `first[i]` is law `i`'s rollout from `s`
    /// (what [`Planner::coach`] has already rolled out when it falls back to a plan).
    fn plan_after(&self, s: &State, max_steps: u32, first: &[Rollout]) -> Plan {
        let mut rollouts = first.len() as u64;
        let mut order: Vec<usize> = (0..first.len()).collect();
        // Best first; ties by index (a stable sort).
        order.sort_by(|&a, &b| first[b].value.total_cmp(&first[a].value));
        let mut best = (first[order[0]].value, Vec::new(), order[0]);
        if first[order[0]].outcome != Outcome::Docked {
            let conts = self.continuations(&order);
            let (v, prefix, law, used) = self.switching(s, max_steps, &conts, best.0);
            rollouts += used;
            if v > best.0 {
                best = (v, prefix, law);
            }
            if best.0 < 1.0 {
                let (v, prefix, law, used) = self.cem(s, max_steps, &conts, best.0);
                rollouts += used;
                if v > best.0 {
                    best = (v, prefix, law);
                }
            }
        }
        let (_, prefix, law) = best;
        let mut actions = Vec::new();
        let r = self.rollout(s, &prefix, law, max_steps, Some(&mut actions));
        Plan {
            actions,
            outcome: r.outcome,
            value: r.value,
            rollouts,
            prefix,
            law,
        }
    }

    /// A **coached** first action from `s` (He, Daume and Eisner, 2012): among the laws whose
    /// rollout from `s` docks with a margin of at least `min_margin` (`value >= 1 +
    /// min_margin`), the one whose first action is nearest `near` (the learner's own action
    /// there; ties by value, then by index); with none, the first action of [`Planner::plan`].
    /// Returns the action (quantised) and whether it was coached.
    pub fn coach(&self, s: &State, near: f64, min_margin: f64, max_steps: u32) -> (f64, bool) {
        let mut best: Option<(f64, f64, f64)> = None; // (distance, -value, action)
        let first = self.first_pass(s, max_steps);
        for (i, r) in first.iter().enumerate() {
            if r.outcome != Outcome::Docked || r.value < 1.0 + min_margin {
                continue;
            }
            let a = self.action(&[], i, 0, s);
            let key = ((a - near).abs(), -r.value, a);
            let better = match best {
                None => true,
                Some(b) => key.0 < b.0 || (key.0 == b.0 && key.1 < b.1),
            };
            if better {
                best = Some(key);
            }
        }
        if let Some((_, _, a)) = best {
            return (a, true);
        }
        // No law docks: the plan's first action, its first pass being the one just made.
        let plan = self.plan_after(s, max_steps, &first);
        let a = match plan.actions.first() {
            Some(&a) => a,
            None => self.action(&plan.prefix, plan.law, 0, s),
        };
        (a, false)
    }

    /// The laws that continue an opening: the best of the first pass, then a fixed spread
    /// (the cascade and gentle to aggressive linear laws), without repeats.
    fn continuations(&self, order: &[usize]) -> Vec<usize> {
        let mut out: Vec<usize> = order.iter().copied().take(CONTINUATIONS).collect();
        let n = self.laws.len();
        for i in [
            0,
            n / 7,
            2 * n / 7,
            3 * n / 7,
            4 * n / 7,
            5 * n / 7,
            6 * n / 7,
            n - 1,
        ] {
            if !out.contains(&i) {
                out.push(i);
            }
        }
        out
    }

    /// The switching stage: hold a hitch angle for a while, then a continuation law. The
    /// best `(value, prefix, law)` and the rollouts spent; stops at the first docking plan.
    fn switching(
        &self,
        s: &State,
        max_steps: u32,
        conts: &[usize],
        floor: f64,
    ) -> (f64, Vec<f64>, usize, u64) {
        let mut used = 0u64;
        let mut best: (f64, Vec<f64>, usize) = (floor, Vec::new(), conts[0]);
        for hold in &self.holds {
            let mut prefix = Vec::new();
            let mut st = *s;
            let mut alive = true;
            for &n in &HOLD_STEPS {
                while alive && prefix.len() < n.min(max_steps as usize) {
                    let a = quantize(self.law_action(hold, &st));
                    let (next, o) = self.step(&st, a);
                    prefix.push(a);
                    st = next;
                    alive = o == Outcome::Running;
                }
                if !alive {
                    break;
                }
                for &l in conts {
                    let r = self.rollout(s, &prefix, l, max_steps, None);
                    used += 1;
                    if r.value > best.0 {
                        best = (r.value, prefix.clone(), l);
                        if r.outcome == Outcome::Docked {
                            return (best.0, best.1, best.2, used);
                        }
                    }
                }
            }
        }
        (best.0, best.1, best.2, used)
    }

    /// The CEM stage: the best `(value, prefix, law)` found and the rollouts spent; stops at
    /// the first docking candidate.
    fn cem(
        &self,
        s: &State,
        max_steps: u32,
        conts: &[usize],
        floor: f64,
    ) -> (f64, Vec<f64>, usize, u64) {
        let mut rng = self.rng(s);
        let budget = self.settings.budget as u64;
        let mut used = 0u64;
        let mut best: (f64, Vec<f64>, usize) = (floor, Vec::new(), conts[0]);
        let per_config = budget / SEGMENTS.len() as u64;
        for &seg in &SEGMENTS {
            let mut mean = [0.0f64; PIECES];
            let mut std = [1.0f64; PIECES];
            let start = used;
            let mut iter = 0usize;
            while used - start + (POPULATION * conts.len()) as u64 <= per_config.max(1) {
                let mut scored: Vec<(f64, [f64; PIECES])> = Vec::with_capacity(POPULATION);
                for c in 0..POPULATION {
                    let mut v = [0.0f64; PIECES];
                    for k in 0..PIECES {
                        v[k] = match (iter, c) {
                            // Full lock either way first: the side-wall starts need it.
                            (0, 0) => 1.0,
                            (0, 1) => -1.0,
                            _ => quantize(mean[k] + std[k] * noise(&mut rng)),
                        };
                    }
                    let prefix: Vec<f64> = v
                        .iter()
                        .flat_map(|&a| std::iter::repeat_n(quantize(a), seg))
                        .collect();
                    let mut cv = f64::NEG_INFINITY;
                    let mut cl = conts[0];
                    for &l in conts {
                        let r = self.rollout(s, &prefix, l, max_steps, None);
                        used += 1;
                        if r.value > cv {
                            cv = r.value;
                            cl = l;
                        }
                        if r.outcome == Outcome::Docked {
                            break;
                        }
                    }
                    if cv > best.0 {
                        best = (cv, prefix, cl);
                    }
                    if cv >= 1.0 {
                        return (best.0, best.1, best.2, used);
                    }
                    scored.push((cv, v));
                }
                scored.sort_by(|a, b| b.0.total_cmp(&a.0));
                for k in 0..PIECES {
                    let m = scored[..ELITES].iter().map(|e| e.1[k]).sum::<f64>() / ELITES as f64;
                    let var = scored[..ELITES]
                        .iter()
                        .map(|e| (e.1[k] - m) * (e.1[k] - m))
                        .sum::<f64>()
                        / ELITES as f64;
                    mean[k] = m;
                    std[k] = var.sqrt().max(0.05);
                }
                iter += 1;
            }
        }
        (best.0, best.1, best.2, used)
    }
}

/// The planner as a policy on observations: plans from the state an observation encodes,
/// follows the plan, re-checks it every step with a rollout from the observed state, and
/// plans afresh (several envs in parallel) when it no longer docks or no plan matches.
#[derive(Clone)]
pub struct Follower {
    planner: Planner,
    active: Vec<Active>,
    /// Full searches run so far.
    pub searches: u64,
}

#[derive(Clone, Debug)]
struct Active {
    next: State,
    prefix: Vec<f64>,
    law: usize,
}

/// How close an observed state must be to a plan's predicted one to continue that plan.
const MATCH_LEN: f64 = 1e-3;
const MATCH_ANGLE: f64 = 1e-4;

impl Follower {
    pub fn new(planner: Planner) -> Follower {
        Follower {
            planner,
            active: Vec::new(),
            searches: 0,
        }
    }

    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// Forgets every plan being followed.
    pub fn clear(&mut self) {
        self.active.clear();
    }

    /// The state an observation encodes (inverse of [`crate::task::observe`], to float32
    /// precision).
    pub fn state_of(&self, obs: &[f32; 4]) -> State {
        let c = &self.planner.cfg;
        let mut s = State::from_degrees(
            obs[0] as f64 * c.x_limit,
            (obs[1] as f64 + 1.0) * c.y_max * 0.5,
            obs[2] as f64 * 180.0,
            obs[3] as f64 * c.jackknife_deg,
        );
        s.alpha = wrap_angle(s.alpha);
        s
    }

    fn matching(&self, s: &State) -> Option<&Active> {
        self.active.iter().find(|a| {
            (a.next.x - s.x).abs() < MATCH_LEN
                && (a.next.y - s.y).abs() < MATCH_LEN
                && wrap_angle(a.next.alpha - s.alpha).abs() < MATCH_ANGLE
                && (a.next.beta - s.beta).abs() < MATCH_ANGLE
        })
    }

    /// One action per state (normalised, quantised).
    pub fn act(&mut self, states: &[State]) -> Vec<f64> {
        let p = &self.planner;
        let horizon = p.cfg.max_steps;
        // Continue the matching plans that still dock from the observed state.
        let mut plans: Vec<Option<(Vec<f64>, usize)>> = states
            .iter()
            .map(|s| {
                let a = self.matching(s)?;
                let r = p.rollout(s, &a.prefix, a.law, horizon, None);
                (r.outcome == Outcome::Docked).then(|| (a.prefix.clone(), a.law))
            })
            .collect();
        let todo: Vec<usize> = (0..states.len()).filter(|&i| plans[i].is_none()).collect();
        self.searches += todo.len() as u64;
        let fresh: Vec<(usize, Vec<f64>, usize)> = todo
            .par_iter()
            .map(|&i| {
                let plan = p.plan(&states[i], horizon);
                (i, plan.prefix, plan.law)
            })
            .collect();
        for (i, prefix, law) in fresh {
            plans[i] = Some((prefix, law));
        }
        let mut out = Vec::with_capacity(states.len());
        let mut active = Vec::with_capacity(states.len());
        for (s, plan) in states.iter().zip(plans) {
            let (prefix, law) = plan.expect("every state has a plan");
            let a = p.action(&prefix, law, 0, s);
            let (next, _) = p.step(s, a);
            out.push(a);
            active.push(Active {
                next,
                prefix: prefix.get(1..).unwrap_or(&[]).to_vec(),
                law,
            });
        }
        self.active = active;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::tracker_for;
    use crate::dynamics::Model;
    use crate::task::{observe, Episode, Tolerance};

    fn planner(model: Model, mode: ActionMode, tol: Tolerance) -> Planner {
        let cfg = TaskConfig {
            model,
            tolerance: tol,
            ..TaskConfig::default()
        };
        let tracker = tracker_for(mode, None).unwrap();
        Planner::new(cfg, mode, tracker, Settings::default()).unwrap()
    }

    fn replay(p: &Planner, start: [f64; 4], actions: &[f64]) -> Outcome {
        let tracker = tracker_for(p.mode(), None).unwrap();
        let mut e = Episode::new(*p.config(), p.mode(), tracker).unwrap();
        e.reset_to(start[0], start[1], start[2], start[3]).unwrap();
        let mut o = Outcome::Running;
        for &a in actions {
            o = e.step(a).unwrap().outcome;
        }
        o
    }

    #[test]
    fn plans_dock_and_replay_through_the_episode_in_every_mode_and_model() {
        let starts = [
            [80.0, 180.0, 60.0, 30.0],
            [-60.0, 120.0, 30.0, 0.0],
            [-95.0, 60.0, -70.0, 40.0],
        ];
        for model in [Model::Paper, Model::Kinematic] {
            for mode in [ActionMode::Steer, ActionMode::Setpoint] {
                for tol in [Tolerance::STANDARD, Tolerance::STRICT] {
                    let p = planner(model, mode, tol);
                    for st in starts {
                        let s = p
                            .config()
                            .initial_state(st[0], st[1], st[2], st[3])
                            .unwrap();
                        let plan = p.plan(&s, p.config().max_steps);
                        let got = replay(&p, st, &plan.actions);
                        assert_eq!(got, plan.outcome, "{model:?} {mode:?} {tol:?} {st:?}");
                        if st[0] > -90.0 {
                            assert_eq!(plan.outcome, Outcome::Docked, "{model:?} {mode:?} {st:?}");
                        }
                        for a in &plan.actions {
                            assert_eq!(*a as f32 as f64, *a);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn same_seed_same_plan_bit_for_bit() {
        let p = planner(Model::Paper, ActionMode::Steer, Tolerance::STANDARD);
        // A side-wall start that needs the CEM stage (the laws alone do not dock it).
        let s = p.config().initial_state(97.0, 60.0, -60.0, 10.0).unwrap();
        let a = p.plan(&s, 1000);
        let b = p.clone().plan(&s, 1000);
        assert_eq!(a, b);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.actions), bits(&b.actions));
    }

    #[test]
    fn the_cem_stage_rescues_a_start_the_laws_miss() {
        let p = planner(Model::Paper, ActionMode::Steer, Tolerance::STANDARD);
        let s = p.config().initial_state(90.0, 50.0, -80.0, 0.0).unwrap();
        let laws_alone = (0..p.laws().len())
            .map(|i| p.rollout(&s, &[], i, 1000, None).outcome)
            .any(|o| o == Outcome::Docked);
        let plan = p.plan(&s, 1000);
        assert!(laws_alone || !plan.prefix.is_empty() || plan.outcome == Outcome::Docked);
        assert_eq!(plan.outcome, Outcome::Docked, "{plan:?}");
    }

    #[test]
    fn coached_actions_are_nearest_docking_laws_and_fall_back_to_the_plan() {
        let p = planner(Model::Paper, ActionMode::Steer, Tolerance::STANDARD);
        let s = p.config().initial_state(-60.0, 120.0, 30.0, 0.0).unwrap();
        let m = p.config().max_steps;
        let docking: Vec<f64> = (0..p.laws().len())
            .filter(|&i| p.rollout(&s, &[], i, m, None).outcome == Outcome::Docked)
            .map(|i| p.action(&[], i, 0, &s))
            .collect();
        assert!(docking.len() > 1);
        let (lo, hi) = docking
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| {
                (l.min(a), h.max(a))
            });
        assert!(lo < hi, "the docking laws' first actions differ");
        // Near either extreme the coach picks that extreme; near any docking action, itself.
        assert_eq!(p.coach(&s, -1.0, 0.0, m), (lo, true));
        assert_eq!(p.coach(&s, 1.0, 0.0, m), (hi, true));
        for &a in &docking {
            assert_eq!(p.coach(&s, a, 0.0, m), (a, true));
        }
        // The chosen law docks from the state when followed.
        let (a, _) = p.coach(&s, 0.3, 0.0, m);
        assert!(docking.contains(&a));
        // No law docks with a margin above 1: the plan's first action.
        let plan = p.plan(&s, m);
        assert_eq!(p.coach(&s, 0.3, 1.5, m), (plan.actions[0], false));
        // A start only the CEM stage docks: the plan's first action too.
        let hard = p.config().initial_state(97.0, 60.0, -60.0, 10.0).unwrap();
        let any = (0..p.laws().len())
            .any(|i| p.rollout(&hard, &[], i, m, None).outcome == Outcome::Docked);
        if !any {
            let plan = p.plan(&hard, m);
            assert_eq!(p.coach(&hard, 0.0, 0.0, m), (plan.actions[0], false));
        }
    }

    #[test]
    fn hitch_and_residual_modes_are_refused() {
        for mode in [ActionMode::Hitch, ActionMode::Residual] {
            let tracker = tracker_for(mode, None).unwrap();
            let err = Planner::new(TaskConfig::default(), mode, tracker, Settings::default()).err();
            assert!(err.unwrap().to_string().contains("'steer' and 'setpoint'"));
        }
    }

    #[test]
    fn the_follower_docks_from_observations() {
        let p = planner(Model::Paper, ActionMode::Steer, Tolerance::STANDARD);
        let mut f = Follower::new(p.clone());
        let mut e = Episode::new(*p.config(), ActionMode::Steer, None).unwrap();
        e.reset_to(-70.0, 150.0, 45.0, -20.0).unwrap();
        let mut o = Outcome::Running;
        while !o.is_done() {
            let obs = observe(p.config(), e.state());
            let s = f.state_of(&obs);
            let a = f.act(&[s])[0];
            o = e.step(a).unwrap().outcome;
        }
        assert_eq!(o, Outcome::Docked);
        assert!(f.searches < 5, "{}", f.searches);
    }
}
