//! The docking task: workspace, reset distribution, outcomes, reward and the `Episode` that
//! steps one rig under one action mode.
//!
//! Public units: lengths as the paper's, angles in **degrees**. Actions arrive normalised to
//! [-1, 1] (clipped; NaN and infinities are errors) and are scaled to +-30 degrees.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::dynamics::{step, wrap_angle, Model, Params, State};
use crate::error::{Error, Result};

/// Largest steering angle and largest hitch-angle setpoint, degrees (the paper's Table 1).
pub const MAX_ANGLE_DEG: f64 = 30.0;

/// How an episode ended (or that it has not).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum Outcome {
    #[default]
    Running = 0,
    /// Reached `y <= 0` within the docking tolerances.
    Docked = 1,
    /// Reached `y <= 0` outside them.
    Missed = 2,
    /// `|beta|` exceeded the jackknife limit (90 degrees).
    Jackknifed = 3,
    /// Left the workspace: `|x| > x_limit` or `y > y_max`.
    OutOfBounds = 4,
    /// The step limit was reached first.
    Truncated = 5,
}

impl Outcome {
    pub const ALL: [Outcome; 6] = [
        Outcome::Running,
        Outcome::Docked,
        Outcome::Missed,
        Outcome::Jackknifed,
        Outcome::OutOfBounds,
        Outcome::Truncated,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Running => "running",
            Outcome::Docked => "docked",
            Outcome::Missed => "missed",
            Outcome::Jackknifed => "jackknifed",
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::Truncated => "truncated",
        }
    }

    pub fn from_code(code: u8) -> Option<Outcome> {
        Outcome::ALL.get(code as usize).copied()
    }

    /// Docked, Missed, Jackknifed or OutOfBounds: the MDP reached a terminal state.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            Outcome::Docked | Outcome::Missed | Outcome::Jackknifed | Outcome::OutOfBounds
        )
    }

    pub fn is_done(self) -> bool {
        self != Outcome::Running
    }
}

/// What the action means.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum ActionMode {
    /// The action is the steering angle theta.
    #[default]
    Steer,
    /// The action is the hitch-angle setpoint beta'; the inner loop (FLC_C) turns it into
    /// theta each step.
    Setpoint,
    /// The action is beta', set directly and held through the step with theta = 0: the
    /// paper's "FLC_T alone" run, the trailer treated as a car.
    Hitch,
    /// The action is a correction added to FLC_T's beta' (clamped to +-30 degrees in all);
    /// FLC_C then tracks the sum as in `Setpoint`. A zero action is the fuzzy baseline, so
    /// learning starts from it.
    Residual,
}

impl ActionMode {
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::Steer => "steer",
            ActionMode::Setpoint => "setpoint",
            ActionMode::Hitch => "hitch",
            ActionMode::Residual => "residual",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "steer" => Ok(ActionMode::Steer),
            "setpoint" => Ok(ActionMode::Setpoint),
            "hitch" => Ok(ActionMode::Hitch),
            "residual" => Ok(ActionMode::Residual),
            other => Err(Error::UnknownName {
                field: "action_mode",
                value: other.to_string(),
                allowed: "'steer', 'setpoint', 'hitch' or 'residual'",
            }),
        }
    }
}

/// The inner loop of `setpoint` mode: hitch-angle error gamma (degrees) to steering theta
/// (degrees). FLC_C implements it; so can any user controller.
pub trait SetpointTracker: Send + Sync {
    fn theta_deg(&self, gamma_deg: f64) -> f64;

    /// The reference setpoint beta' (degrees) for a rig at `x` with heading `alpha_deg`, which
    /// `Residual` mode corrects. `None` (the default) for a tracker without one.
    fn reference_deg(&self, _x: f64, _alpha_deg: f64) -> Option<f64> {
        None
    }
}

impl SetpointTracker for crate::control::FlcC {
    #[inline]
    fn theta_deg(&self, gamma_deg: f64) -> f64 {
        crate::control::FlcC::theta_deg(self, gamma_deg)
    }
}

/// The whole cascade as an inner loop: FLC_C tracks, FLC_T gives `Residual` mode its
/// reference.
impl SetpointTracker for crate::control::Cascade {
    #[inline]
    fn theta_deg(&self, gamma_deg: f64) -> f64 {
        crate::control::Cascade::theta_deg(self, gamma_deg)
    }

    #[inline]
    fn reference_deg(&self, x: f64, alpha_deg: f64) -> Option<f64> {
        Some(self.beta_ref_deg(x, alpha_deg))
    }
}

/// Checks that `tracker` can serve `mode`: `Setpoint` needs an inner loop, `Residual` one
/// with a reference (FLC_T).
pub fn check_tracker(mode: ActionMode, tracker: Option<&dyn SetpointTracker>) -> Result<()> {
    match (mode, tracker) {
        (ActionMode::Setpoint, None) => Err(Error::EpisodeState(
            "action_mode 'setpoint' needs an inner controller (FLC_C)",
        )),
        (ActionMode::Residual, t) if t.and_then(|t| t.reference_deg(0.0, 0.0)).is_none() => {
            Err(Error::EpisodeState(
                "action_mode 'residual' needs a reference controller (FLC_T) and FLC_C",
            ))
        }
        _ => Ok(()),
    }
}

/// What a (clipped, scaled) action means for a rig in state `s`: the steering angle theta
/// (degrees) and, in `Hitch` mode, the hitch angle forced before the step (radians).
#[inline(always)]
pub fn controls(
    mode: ActionMode,
    tracker: Option<&dyn SetpointTracker>,
    s: &State,
    action_deg: f64,
) -> (f64, Option<f64>) {
    let track = |beta_ref: f64| {
        let gamma = beta_ref - s.beta.to_degrees();
        let theta = tracker.map_or(0.0, |t| t.theta_deg(gamma));
        let theta = if theta.is_finite() { theta } else { 0.0 };
        (theta.clamp(-MAX_ANGLE_DEG, MAX_ANGLE_DEG), None)
    };
    match mode {
        ActionMode::Steer => (action_deg, None),
        ActionMode::Hitch => (0.0, Some(action_deg.to_radians())),
        ActionMode::Setpoint => track(action_deg),
        ActionMode::Residual => {
            let reference = tracker
                .and_then(|t| t.reference_deg(s.x, s.alpha.to_degrees()))
                .unwrap_or(0.0);
            track((reference + action_deg).clamp(-MAX_ANGLE_DEG, MAX_ANGLE_DEG))
        }
    }
}

/// Docking tolerances at the dock line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    pub x: f64,
    pub alpha_deg: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance::STANDARD
    }
}

impl Tolerance {
    /// `|x| <= 3`, `|alpha| <= 10` degrees.
    pub const STANDARD: Tolerance = Tolerance {
        x: 3.0,
        alpha_deg: 10.0,
    };
    /// `|x| <= 0.5`, `|alpha| <= 2` degrees.
    pub const STRICT: Tolerance = Tolerance {
        x: 0.5,
        alpha_deg: 2.0,
    };

    pub fn preset(name: &str) -> Result<Tolerance> {
        match name {
            "standard" => Ok(Tolerance::STANDARD),
            "strict" => Ok(Tolerance::STRICT),
            other => Err(Error::UnknownName {
                field: "tolerance",
                value: other.to_string(),
                allowed: "'standard' or 'strict'",
            }),
        }
    }
}

/// A box of initial states, drawn uniformly. Angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResetRange {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub alpha_deg: (f64, f64),
    pub beta_deg: (f64, f64),
}

impl Default for ResetRange {
    /// DESIGN.md section 3: x in [-80, 80], y in [100, 200], alpha in [-60, 60],
    /// beta in [-30, 30].
    fn default() -> Self {
        ResetRange {
            x: (-80.0, 80.0),
            y: (100.0, 200.0),
            alpha_deg: (-60.0, 60.0),
            beta_deg: (-30.0, 30.0),
        }
    }
}

impl ResetRange {
    /// The `hard` suite's wider box.
    pub const HARD: ResetRange = ResetRange {
        x: (-100.0, 100.0),
        y: (40.0, 200.0),
        alpha_deg: (-90.0, 90.0),
        beta_deg: (-45.0, 45.0),
    };
}

/// Everything that fixes the task apart from the action mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskConfig {
    pub params: Params,
    pub model: Model,
    pub tolerance: Tolerance,
    /// Half-width of the workspace: `|x| <= x_limit` (100).
    pub x_limit: f64,
    /// Upper edge of the workspace: `y <= y_max` (300).
    pub y_max: f64,
    /// `|beta|` beyond this is a jackknife (90 degrees).
    pub jackknife_deg: f64,
    /// Step limit (1000).
    pub max_steps: u32,
    pub reset: ResetRange,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            params: Params::default(),
            model: Model::Paper,
            tolerance: Tolerance::STANDARD,
            x_limit: 100.0,
            y_max: 300.0,
            jackknife_deg: 90.0,
            max_steps: 1000,
            reset: ResetRange::default(),
        }
    }
}

fn check_range(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(Error::InvalidParam {
            field,
            value,
            allowed: format!("[{lo}, {hi}]"),
        })
    }
}

/// `value` finite and `> 0` (`strict`) or `>= 0`.
fn check_nonneg(field: &'static str, value: f64, strict: bool) -> Result<()> {
    let ok = value.is_finite() && if strict { value > 0.0 } else { value >= 0.0 };
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidParam {
            field,
            value,
            allowed: if strict {
                "a finite number > 0"
            } else {
                "a finite number >= 0"
            }
            .into(),
        })
    }
}

fn check_interval(field: &'static str, (lo, hi): (f64, f64), min: f64, max: f64) -> Result<()> {
    check_range(field, lo, min, max)?;
    check_range(field, hi, min, max)?;
    if lo > hi {
        return Err(Error::InvalidParam {
            field,
            value: lo,
            allowed: format!("a lower bound <= the upper bound {hi}"),
        });
    }
    Ok(())
}

impl TaskConfig {
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        check_nonneg("tol_x", self.tolerance.x, false)?;
        check_range("tol_alpha", self.tolerance.alpha_deg, 0.0, 180.0)?;
        check_nonneg("x_limit", self.x_limit, true)?;
        check_nonneg("y_max", self.y_max, true)?;
        check_nonneg("jackknife_deg", self.jackknife_deg, true)?;
        check_range("jackknife_deg", self.jackknife_deg, 0.0, 180.0)?;
        if self.max_steps == 0 {
            return Err(Error::InvalidParam {
                field: "max_episode_steps",
                value: 0.0,
                allowed: "an integer >= 1".into(),
            });
        }
        let r = &self.reset;
        check_interval("reset x", r.x, -self.x_limit, self.x_limit)?;
        check_interval("reset y", r.y, 0.0, self.y_max)?;
        if r.y.0 <= 0.0 {
            return Err(Error::InvalidParam {
                field: "reset y",
                value: r.y.0,
                allowed: format!("(0, {}]", self.y_max),
            });
        }
        check_interval("reset alpha", r.alpha_deg, -180.0, 180.0)?;
        check_interval(
            "reset beta",
            r.beta_deg,
            -self.jackknife_deg,
            self.jackknife_deg,
        )?;
        Ok(())
    }

    /// The starting state for `(x, y, alpha_deg, beta_deg)`, validated (see
    /// [`TaskConfig::validate_state`]), with alpha wrapped to (-pi, pi] (so -180 is +180).
    pub fn initial_state(&self, x: f64, y: f64, alpha_deg: f64, beta_deg: f64) -> Result<State> {
        self.validate_state(x, y, alpha_deg, beta_deg)?;
        let mut s = State::from_degrees(x, y, alpha_deg, beta_deg);
        s.alpha = wrap_angle(s.alpha);
        Ok(s)
    }

    /// Checks that `s` (degrees) is a legal starting state: inside the workspace, above the
    /// dock line, not jackknifed.
    pub fn validate_state(&self, x: f64, y: f64, alpha_deg: f64, beta_deg: f64) -> Result<()> {
        check_range("x", x, -self.x_limit, self.x_limit)?;
        if !(y.is_finite() && y > 0.0 && y <= self.y_max) {
            return Err(Error::InvalidParam {
                field: "y",
                value: y,
                allowed: format!("(0, {}]", self.y_max),
            });
        }
        check_range("alpha", alpha_deg, -180.0, 180.0)?;
        check_range("beta", beta_deg, -self.jackknife_deg, self.jackknife_deg)?;
        Ok(())
    }
}

/// Reward constants. The per-step reward is potential-based shaping plus a terminal bonus:
///
/// `r_t = phi(s_{t+1}) - phi(s_t) + bonus(outcome)`, with
/// `phi(s) = -(hypot(x, y) / 100 + |x| / 10 + |alpha| / 90)` (alpha in degrees), evaluated at
/// the interpolated dock-line crossing on the last step.
///
/// Bonuses: Docked +10, Missed -5, Jackknifed -10, OutOfBounds -10, Truncated 0. The shaping
/// sums to `phi(final) - phi(initial)`. `phi <= 0` everywhere and a docked ending has
/// `phi >= -(0.03 + 0.3 + 10/90) > -0.45` (standard tolerances), so from the same start every
/// docked episode returns at least `9.55 - phi(initial)` and every other ending at most
/// `-phi(initial)`.
pub mod reward {
    pub const DOCKED: f64 = 10.0;
    pub const MISSED: f64 = -5.0;
    pub const JACKKNIFED: f64 = -10.0;
    pub const OUT_OF_BOUNDS: f64 = -10.0;
    pub const TRUNCATED: f64 = 0.0;
    /// Distance scale of the potential.
    pub const DISTANCE_SCALE: f64 = 100.0;
    /// Lateral scale of the potential: an offset from the dock's line of approach costs ten
    /// times more than distance along it, so the first thing to fix is x.
    pub const LATERAL_SCALE: f64 = 10.0;
    /// Angle scale of the potential, degrees.
    pub const ANGLE_SCALE_DEG: f64 = 90.0;
}

#[inline]
pub fn potential(s: &State) -> f64 {
    // sqrt(x^2 + y^2) rather than hypot: the workspace is far from overflow and glibc's
    // hypot costs a sixth of a batch step. Multiplications by the scales' reciprocals (folded
    // at compile time) rather than divisions: a division costs as much as the rest together
    // in the batch's vectorised loop.
    -((s.x * s.x + s.y * s.y).sqrt() * (1.0 / reward::DISTANCE_SCALE)
        + s.x.abs() * (1.0 / reward::LATERAL_SCALE)
        + s.alpha.abs().to_degrees() * (1.0 / reward::ANGLE_SCALE_DEG))
}

#[inline]
pub fn terminal_bonus(o: Outcome) -> f64 {
    match o {
        Outcome::Docked => reward::DOCKED,
        Outcome::Missed => reward::MISSED,
        Outcome::Jackknifed => reward::JACKKNIFED,
        Outcome::OutOfBounds => reward::OUT_OF_BOUNDS,
        Outcome::Truncated => reward::TRUNCATED,
        Outcome::Running => 0.0,
    }
}

/// Scales a normalised action to degrees: clipped to [-1, 1], times 30. Errors on NaN/inf.
#[inline]
pub fn action_to_deg(action: f64) -> Result<f64> {
    if !action.is_finite() {
        return Err(Error::NonFiniteAction(action));
    }
    Ok(action.clamp(-1.0, 1.0) * MAX_ANGLE_DEG)
}

/// Length of the observation vector.
pub const OBS_DIM: usize = 4;
/// Observations are clipped to `[-OBS_BOUND, OBS_BOUND]`.
pub const OBS_BOUND: f32 = 2.0;

/// The normalised observation: `[x / x_limit, 2 y / y_max - 1, alpha / 180, beta / jackknife]`
/// (angles in degrees), each in [-1, 1] inside the workspace and clipped to [-2, 2] (only a
/// terminal step can leave [-1, 1], and only by one step's travel).
#[inline]
pub fn observe(cfg: &TaskConfig, s: &State) -> [f32; OBS_DIM] {
    // Reciprocals rather than divisions (see `potential`); a loop over many states computes
    // them once.
    let o = [
        s.x * (1.0 / cfg.x_limit),
        2.0 * s.y * (1.0 / cfg.y_max) - 1.0,
        s.alpha.to_degrees() * (1.0 / 180.0),
        s.beta.to_degrees() * (1.0 / cfg.jackknife_deg),
    ];
    o.map(|v| (v as f32).clamp(-OBS_BOUND, OBS_BOUND))
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub reward: f64,
    pub outcome: Outcome,
    /// Steering angle applied in the step, degrees.
    pub theta_deg: f64,
}

impl StepResult {
    pub fn terminated(&self) -> bool {
        self.outcome.is_terminal()
    }
    pub fn truncated(&self) -> bool {
        self.outcome == Outcome::Truncated
    }
}

/// Advances `s` by one step of steering `theta` (radians), optionally with beta forced first
/// (hitch mode), and judges the result. Returns the new state (at the dock-line crossing when
/// the rear reached `y <= 0`) and the outcome of this step, ignoring the step limit.
#[inline]
pub fn advance(cfg: &TaskConfig, s: &State, theta: f64, hitch: Option<f64>) -> (State, Outcome) {
    let s0 = start_of_step(s, hitch);
    judge(cfg, &s0, step(cfg.model, &cfg.params, &s0, theta))
}

/// The state a step starts from: `s`, with beta forced to `hitch` in hitch mode.
#[inline(always)]
pub fn start_of_step(s: &State, hitch: Option<f64>) -> State {
    let mut s0 = *s;
    if let Some(b) = hitch {
        s0.beta = b;
    }
    s0
}

/// Judges the step from `s0` to `s1` (the second half of [`advance`]): the state to keep
/// (interpolated to the dock-line crossing when `s1.y <= 0`) and this step's outcome.
#[inline]
pub fn judge(cfg: &TaskConfig, s0: &State, s1: State) -> (State, Outcome) {
    if s1.y <= 0.0 {
        // Judge at the crossing, interpolating within the step.
        let f = s0.y / (s0.y - s1.y);
        let c = State {
            x: s0.x + f * (s1.x - s0.x),
            y: 0.0,
            alpha: wrap_angle(s0.alpha + f * wrap_angle(s1.alpha - s0.alpha)),
            beta: s0.beta + f * (s1.beta - s0.beta),
        };
        let docked =
            c.x.abs() <= cfg.tolerance.x && c.alpha.abs().to_degrees() <= cfg.tolerance.alpha_deg;
        let o = if docked {
            Outcome::Docked
        } else {
            Outcome::Missed
        };
        return (c, o);
    }
    if s1.beta.abs().to_degrees() > cfg.jackknife_deg {
        return (s1, Outcome::Jackknifed);
    }
    if s1.x.abs() > cfg.x_limit || s1.y > cfg.y_max {
        return (s1, Outcome::OutOfBounds);
    }
    (s1, Outcome::Running)
}

/// Draws a uniform f64 in [lo, hi] from 53 random bits (value-stable across crate versions).
#[inline]
fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

/// Draws an initial state (degrees in, radians out) from `range`.
pub fn sample_state(rng: &mut ChaCha8Rng, range: &ResetRange) -> State {
    let x = uniform(rng, range.x);
    let y = uniform(rng, range.y);
    let a = uniform(rng, range.alpha_deg);
    let b = uniform(rng, range.beta_deg);
    let mut s = State::from_degrees(x, y, a, b);
    s.alpha = wrap_angle(s.alpha); // unchanged inside (-180, 180]
    s
}

/// A serialisable snapshot of an episode: everything `step` depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub state: State,
    pub steps: u32,
    pub outcome: Outcome,
    pub started: bool,
    pub rng_seed: [u8; 32],
    pub rng_word_pos: u128,
    pub path: Vec<(f64, f64)>,
}

/// One rig under one action mode, with its own RNG for resets.
#[derive(Clone)]
pub struct Episode {
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    state: State,
    steps: u32,
    outcome: Outcome,
    started: bool,
    rng: ChaCha8Rng,
    record_path: bool,
    path: Vec<(f64, f64)>,
}

impl std::fmt::Debug for Episode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Episode")
            .field("cfg", &self.cfg)
            .field("mode", &self.mode)
            .field("state", &self.state)
            .field("steps", &self.steps)
            .field("outcome", &self.outcome)
            .finish()
    }
}

impl Episode {
    /// `tracker` is required in `Setpoint` mode and ignored otherwise.
    pub fn new(
        cfg: TaskConfig,
        mode: ActionMode,
        tracker: Option<Arc<dyn SetpointTracker>>,
    ) -> Result<Self> {
        cfg.validate()?;
        check_tracker(mode, tracker.as_deref())?;
        Ok(Episode {
            cfg,
            mode,
            tracker,
            state: State::default(),
            steps: 0,
            outcome: Outcome::Running,
            started: false,
            rng: ChaCha8Rng::seed_from_u64(0),
            record_path: false,
            path: Vec::new(),
        })
    }

    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }
    pub fn mode(&self) -> ActionMode {
        self.mode
    }
    pub fn state(&self) -> &State {
        &self.state
    }
    pub fn steps(&self) -> u32 {
        self.steps
    }
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }
    pub fn path(&self) -> &[(f64, f64)] {
        &self.path
    }

    /// Keep the rear's path (for rendering). Off by default: it costs an allocation per step.
    pub fn set_record_path(&mut self, on: bool) {
        self.record_path = on;
        if !on {
            self.path.clear();
        }
    }

    /// Reseeds the reset RNG.
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn begin(&mut self, s: State) {
        self.state = s;
        self.steps = 0;
        self.outcome = Outcome::Running;
        self.started = true;
        self.path.clear();
        if self.record_path {
            self.path.push((s.x, s.y));
        }
    }

    /// Starts an episode from a state drawn from the configured reset distribution.
    pub fn reset_random(&mut self) -> State {
        let s = sample_state(&mut self.rng, &self.cfg.reset);
        self.begin(s);
        s
    }

    /// Starts an episode from an exact state (degrees), validated against the workspace.
    pub fn reset_to(&mut self, x: f64, y: f64, alpha_deg: f64, beta_deg: f64) -> Result<State> {
        let s = self.cfg.initial_state(x, y, alpha_deg, beta_deg)?;
        self.begin(s);
        Ok(s)
    }

    /// One step with a normalised action in [-1, 1] (clipped).
    pub fn step(&mut self, action: f64) -> Result<StepResult> {
        let action_deg = action_to_deg(action)?;
        if !self.started {
            return Err(Error::EpisodeState("call reset() before step()"));
        }
        if self.outcome.is_done() {
            return Err(Error::EpisodeState(
                "the episode has ended: call reset() before step()",
            ));
        }
        let (theta_deg, hitch) =
            controls(self.mode, self.tracker.as_deref(), &self.state, action_deg);
        let before = self.state;
        let (next, mut outcome) = advance(&self.cfg, &before, theta_deg.to_radians(), hitch);
        self.steps += 1;
        if outcome == Outcome::Running && self.steps >= self.cfg.max_steps {
            outcome = Outcome::Truncated;
        }
        let reward = potential(&next) - potential(&before) + terminal_bonus(outcome);
        self.state = next;
        self.outcome = outcome;
        if self.record_path {
            self.path.push((next.x, next.y));
        }
        Ok(StepResult {
            reward,
            outcome,
            theta_deg,
        })
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            state: self.state,
            steps: self.steps,
            outcome: self.outcome,
            started: self.started,
            rng_seed: self.rng.get_seed(),
            rng_word_pos: self.rng.get_word_pos(),
            path: self.path.clone(),
        }
    }

    pub fn restore(&mut self, snap: &Snapshot) {
        self.state = snap.state;
        self.steps = snap.steps;
        self.outcome = snap.outcome;
        self.started = snap.started;
        self.rng = ChaCha8Rng::from_seed(snap.rng_seed);
        self.rng.set_word_pos(snap.rng_word_pos);
        self.path = snap.path.clone();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(mode: ActionMode) -> Episode {
        Episode::new(TaskConfig::default(), mode, None).unwrap()
    }

    #[test]
    fn straight_back_docks_at_the_interpolated_crossing() {
        let mut e = episode(ActionMode::Steer);
        e.reset_to(0.0, 10.5, 0.0, 0.0).unwrap();
        let mut last = None;
        for _ in 0..20 {
            let r = e.step(0.0).unwrap();
            if r.outcome.is_done() {
                last = Some(r);
                break;
            }
        }
        let r = last.unwrap();
        assert_eq!(r.outcome, Outcome::Docked);
        // Shaping telescopes: the last reward is the bonus plus the last potential change.
        assert!(
            (r.reward - (reward::DOCKED + 0.5 / 100.0)).abs() < 1e-12,
            "{}",
            r.reward
        );
        assert_eq!(e.steps(), 11);
        assert_eq!(e.state().y, 0.0);
        assert!(r.terminated() && !r.truncated());
    }

    #[test]
    fn crossing_is_interpolated_for_x() {
        // alpha = 45 deg: each step moves x and y by -cos(45); crossing x is linear in the step.
        let cfg = TaskConfig::default();
        let s = State::from_degrees(3.2, 0.5, 45.0, 0.0);
        let (c, o) = advance(&cfg, &s, 0.0, None);
        assert_eq!(c.y, 0.0);
        assert!((c.x - 2.7).abs() < 1e-12, "{}", c.x);
        // |alpha| = 45 > 10: missed although x is inside 3.
        assert_eq!(o, Outcome::Missed);
        let cfg = TaskConfig {
            tolerance: Tolerance {
                x: 3.0,
                alpha_deg: 45.0,
            },
            ..cfg
        };
        assert_eq!(advance(&cfg, &s, 0.0, None).1, Outcome::Docked);
    }

    #[test]
    fn jackknife_and_out_of_bounds() {
        let cfg = TaskConfig::default();
        let s = State::from_degrees(0.0, 100.0, 0.0, 89.0);
        let (_, o) = advance(&cfg, &s, 30f64.to_radians(), None);
        assert_eq!(o, Outcome::Jackknifed);
        let s = State::from_degrees(99.9, 100.0, 90.0, 0.0);
        // alpha = 90 deg reversing moves x by -1: inside; -90 moves it out.
        assert_eq!(advance(&cfg, &s, 0.0, None).1, Outcome::Running);
        let s = State::from_degrees(99.9, 100.0, -90.0, 0.0);
        assert_eq!(advance(&cfg, &s, 0.0, None).1, Outcome::OutOfBounds);
        let s = State::from_degrees(0.0, 299.5, 180.0, 0.0);
        assert_eq!(advance(&cfg, &s, 0.0, None).1, Outcome::OutOfBounds);
    }

    #[test]
    fn truncation_at_the_step_limit() {
        let cfg = TaskConfig {
            max_steps: 5,
            ..TaskConfig::default()
        };
        let mut e = Episode::new(cfg, ActionMode::Steer, None).unwrap();
        e.reset_to(0.0, 100.0, 0.0, 0.0).unwrap();
        for _ in 0..4 {
            assert_eq!(e.step(0.0).unwrap().outcome, Outcome::Running);
        }
        let r = e.step(0.0).unwrap();
        assert_eq!(r.outcome, Outcome::Truncated);
        assert!(r.truncated() && !r.terminated());
        assert!(e.step(0.0).is_err());
    }

    #[test]
    fn hitch_mode_sets_beta_and_does_not_steer() {
        let mut e = episode(ActionMode::Hitch);
        e.reset_to(0.0, 100.0, 0.0, 0.0).unwrap();
        let r = e.step(0.5).unwrap();
        assert_eq!(r.theta_deg, 0.0);
        assert!((e.state().beta.to_degrees() - 15.0).abs() < 1e-12);
        assert!(e.state().alpha > 0.0);
    }

    #[test]
    fn setpoint_needs_a_tracker_and_uses_it() {
        assert!(Episode::new(TaskConfig::default(), ActionMode::Setpoint, None).is_err());
        struct P;
        impl SetpointTracker for P {
            fn theta_deg(&self, gamma: f64) -> f64 {
                gamma * 2.0
            }
        }
        let mut e = Episode::new(
            TaskConfig::default(),
            ActionMode::Setpoint,
            Some(Arc::new(P)),
        )
        .unwrap();
        e.reset_to(0.0, 100.0, 0.0, 5.0).unwrap();
        // beta' = 0.3 * 30 = 9, gamma = 4, theta = 8 degrees.
        let r = e.step(0.3).unwrap();
        assert!((r.theta_deg - 8.0).abs() < 1e-9);
        e.reset_to(0.0, 100.0, 0.0, -20.0).unwrap();
        // gamma = 50 -> theta 100, clamped to 30.
        assert_eq!(e.step(1.0).unwrap().theta_deg, 30.0);
    }

    #[test]
    fn residual_adds_the_action_to_the_reference() {
        struct R;
        impl SetpointTracker for R {
            fn theta_deg(&self, gamma: f64) -> f64 {
                gamma
            }
            fn reference_deg(&self, _x: f64, _alpha: f64) -> Option<f64> {
                Some(20.0)
            }
        }
        struct NoRef;
        impl SetpointTracker for NoRef {
            fn theta_deg(&self, gamma: f64) -> f64 {
                gamma
            }
        }
        let cfg = TaskConfig::default();
        assert!(Episode::new(cfg, ActionMode::Residual, None).is_err());
        assert!(Episode::new(cfg, ActionMode::Residual, Some(Arc::new(NoRef))).is_err());
        let mut e = Episode::new(cfg, ActionMode::Residual, Some(Arc::new(R))).unwrap();
        e.reset_to(0.0, 100.0, 0.0, 5.0).unwrap();
        // beta' = 20 + 0.1 * 30 = 23, gamma = 18 = theta.
        assert!((e.step(0.1).unwrap().theta_deg - 18.0).abs() < 1e-9);
        // The setpoint is clamped to 30 before tracking: 20 + 30 -> 30, gamma = 30 - beta.
        let beta = e.state().beta.to_degrees();
        assert!((e.step(1.0).unwrap().theta_deg - (30.0 - beta).min(30.0)).abs() < 1e-9);
        assert_eq!(
            ActionMode::from_name("residual").unwrap(),
            ActionMode::Residual
        );
    }

    #[test]
    fn actions_are_clipped_and_nan_is_an_error() {
        let mut e = episode(ActionMode::Steer);
        e.reset_to(0.0, 100.0, 0.0, 0.0).unwrap();
        assert_eq!(e.step(7.0).unwrap().theta_deg, 30.0);
        assert!(matches!(e.step(f64::NAN), Err(Error::NonFiniteAction(_))));
        assert!(e.step(f64::INFINITY).is_err());
        // A rejected action does not advance the episode.
        assert_eq!(e.steps(), 1);
    }

    #[test]
    fn minus_180_starts_as_plus_180_and_messages_stay_short() {
        let mut e = episode(ActionMode::Steer);
        let s = e.reset_to(0.0, 100.0, -180.0, 0.0).unwrap();
        assert_eq!(s.alpha, std::f64::consts::PI);
        let cfg = TaskConfig {
            y_max: 0.0,
            ..TaskConfig::default()
        };
        let msg = cfg.validate().unwrap_err().to_string();
        assert_eq!(msg, "invalid y_max = 0: allowed a finite number > 0");
    }

    #[test]
    fn step_before_reset_is_an_error() {
        let mut e = episode(ActionMode::Steer);
        assert!(matches!(e.step(0.0), Err(Error::EpisodeState(_))));
    }

    #[test]
    fn same_seed_same_states_different_seed_different() {
        let mut a = episode(ActionMode::Steer);
        let mut b = episode(ActionMode::Steer);
        a.seed(7);
        b.seed(7);
        for _ in 0..5 {
            assert_eq!(a.reset_random(), b.reset_random());
        }
        b.seed(8);
        assert_ne!(a.reset_random(), b.reset_random());
    }

    #[test]
    fn reset_draws_stay_in_the_box() {
        let mut e = episode(ActionMode::Steer);
        e.seed(1);
        for _ in 0..1000 {
            let [x, y, a, b] = e.reset_random().to_degrees();
            assert!((-80.0..=80.0).contains(&x));
            assert!((100.0..=200.0).contains(&y));
            assert!((-60.0 - 1e-9..=60.0 + 1e-9).contains(&a));
            assert!((-30.0 - 1e-9..=30.0 + 1e-9).contains(&b));
        }
    }

    #[test]
    fn snapshot_restores_exactly() {
        let mut e = episode(ActionMode::Steer);
        e.seed(3);
        e.reset_random();
        e.step(0.2).unwrap();
        let snap = e.snapshot();
        let mut f = e.clone();
        f.seed(99);
        f.restore(&snap);
        for k in 0..50 {
            let a = (k as f64 * 0.37).sin();
            assert_eq!(e.step(a).unwrap(), f.step(a).unwrap());
        }
        assert_eq!(e.reset_random(), f.reset_random());
    }

    #[test]
    fn invalid_config_and_state_name_the_field() {
        let cfg = TaskConfig {
            tolerance: Tolerance {
                x: -1.0,
                alpha_deg: 10.0,
            },
            ..TaskConfig::default()
        };
        let err = Episode::new(cfg, ActionMode::Steer, None).unwrap_err();
        assert!(err.to_string().contains("tol_x"), "{err}");
        let mut e = episode(ActionMode::Steer);
        let err = e.reset_to(150.0, 100.0, 0.0, 0.0).unwrap_err();
        assert!(err.to_string().contains("x = 150"), "{err}");
        assert!(e.reset_to(0.0, 0.0, 0.0, 0.0).is_err());
        assert!(e.reset_to(0.0, 100.0, 0.0, 95.0).is_err());
        assert!(e.reset_to(0.0, 100.0, f64::NAN, 0.0).is_err());
        assert!(ActionMode::from_name("drive").is_err());
    }

    #[test]
    fn docking_beats_every_other_ending_from_the_same_start() {
        // The worst docked ending (at the edge of the standard tolerances) against the best
        // conceivable other ending (phi = 0, the largest non-docking bonus).
        let worst_docked_phi = potential(&State::from_degrees(3.0, 0.0, 10.0, 0.0));
        assert!(worst_docked_phi > -0.45, "{worst_docked_phi}");
        let best_other_bonus = [Outcome::Missed, Outcome::Jackknifed, Outcome::OutOfBounds]
            .into_iter()
            .chain([Outcome::Truncated])
            .map(terminal_bonus)
            .fold(f64::MIN, f64::max);
        assert!(worst_docked_phi + reward::DOCKED > 0.0 + best_other_bonus);
        // phi is never positive.
        for s in [
            State::from_degrees(0.0, 0.0, 0.0, 0.0),
            State::from_degrees(-50.0, 10.0, 170.0, 0.0),
        ] {
            assert!(potential(&s) <= 0.0);
        }
    }
}
