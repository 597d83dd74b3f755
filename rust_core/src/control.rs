//! The paper's two fuzzy controllers and their cascade, built from the default FLL files in
//! `controllers/` (embedded at compile time) or from any engines of the right shape.
//!
//! - [`FlcT`] (the paper's FLC_T, Table 2): `(x, alpha_deg) -> beta_ref_deg`, the hitch angle
//!   that best steers the trailer treated as a car. Its inputs are found **by name**: exactly
//!   two input variables called `x` and `alpha` (in any order), one output.
//! - [`FlcC`] (FLC_C, Table 3): `gamma_deg = beta_ref - beta -> theta_deg`, the steering angle
//!   that closes the gap. Exactly one input (any name), one output; the result is clamped to
//!   +-30 degrees.
//! - [`Cascade`]: FLC_T then FLC_C, from a [`State`] (radians) to `theta` (radians), ready for
//!   [`crate::dynamics::step`].
//! - [`ActionMode`]: what an action means; [`controls`] turns an action into the step's
//!   steering (and, in `Hitch` mode, hitch angle), through the mode's inner loop, a
//!   [`SetpointTracker`]; [`tracker_for`] chooses that inner loop, [`check_tracker`] checks it.

use std::sync::Arc;

use crate::dynamics::{wrap_angle, State};
use crate::error::{Error, Result};
use crate::fuzzy::Engine;

/// The default FLC_T definition (FLL).
pub const FLC_T_FLL: &str = include_str!("../controllers/flc_t.fll");
/// The default FLC_C definition (FLL).
pub const FLC_C_FLL: &str = include_str!("../controllers/flc_c.fll");

/// Largest steering angle and largest hitch-angle setpoint, degrees (the paper's Table 1).
pub const MAX_ANGLE_DEG: f64 = 30.0;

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

    /// `out[k] = theta_deg(gamma_deg[k])`, the same bits; a tracker with a block path (FLC_C:
    /// `Engine::infer_block`) overrides it, so a batch makes one call per block of envs.
    fn theta_deg_block(&self, gamma_deg: &[f64], out: &mut [f64]) {
        for (o, &g) in out.iter_mut().zip(gamma_deg) {
            *o = self.theta_deg(g);
        }
    }

    /// The reference setpoint beta' (degrees) for a rig at `x` with heading `alpha_deg`, which
    /// `Residual` mode corrects. `None` (the default) for a tracker without one.
    fn reference_deg(&self, _x: f64, _alpha_deg: f64) -> Option<f64> {
        None
    }
}

/// Checks that `tracker` can serve `mode`: `Setpoint` needs an inner loop, `Residual` one
/// with a reference (FLC_T). Otherwise a configuration error ([`Error::Incompatible`], naming
/// `action_mode`).
pub fn check_tracker(mode: ActionMode, tracker: Option<&dyn SetpointTracker>) -> Result<()> {
    match (mode, tracker) {
        (ActionMode::Setpoint, None) => Err(Error::Incompatible {
            field: "action_mode",
            message: "'setpoint' needs an inner controller (FLC_C)",
        }),
        (ActionMode::Residual, t) if t.and_then(|t| t.reference_deg(0.0, 0.0)).is_none() => {
            Err(Error::Incompatible {
                field: "action_mode",
                message: "'residual' needs a reference controller (FLC_T) and FLC_C",
            })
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

/// The steering limit, degrees: FLC_C's output is clamped to it.
pub const THETA_MAX_DEG: f64 = MAX_ANGLE_DEG;

/// The default FLC_T engine (`controllers/flc_t.fll`).
pub fn default_flc_t() -> Engine {
    Engine::from_fll(FLC_T_FLL).expect("controllers/flc_t.fll is valid (tested)")
}

/// The default FLC_C engine (`controllers/flc_c.fll`).
pub fn default_flc_c() -> Engine {
    Engine::from_fll(FLC_C_FLL).expect("controllers/flc_c.fll is valid (tested)")
}

/// FLC_T: `(x, alpha_deg) -> beta_ref_deg`.
#[derive(Clone, Debug, PartialEq)]
pub struct FlcT {
    engine: Engine,
    ix: usize,
    ialpha: usize,
}

impl FlcT {
    /// Wraps an engine with exactly two inputs named `x` and `alpha` and one output.
    pub fn new(engine: Engine) -> Result<FlcT> {
        let names: Vec<&str> = engine.inputs().iter().map(|v| v.name()).collect();
        let (ix, ialpha) = match (engine.input_index("x"), engine.input_index("alpha")) {
            (Some(ix), Some(ia)) if names.len() == 2 => (ix, ia),
            _ => {
                return Err(Error::Engine(format!(
                    "FLC_T needs exactly two inputs named `x` and `alpha`; `{}` has {names:?}",
                    engine.name()
                )))
            }
        };
        if engine.outputs().len() != 1 {
            return Err(Error::Engine("FLC_T needs exactly one output".into()));
        }
        Ok(FlcT { engine, ix, ialpha })
    }

    /// The requested hitch angle beta' in degrees. `alpha_deg` is wrapped to (-180, 180];
    /// both inputs are clamped to their ranges. No allocation.
    #[inline]
    pub fn beta_ref_deg(&self, x: f64, alpha_deg: f64) -> f64 {
        let mut v = [0.0f64; 2];
        v[self.ix] = x;
        v[self.ialpha] = wrap_angle(alpha_deg.to_radians()).to_degrees();
        self.engine.infer_unchecked(&v).value
    }

    /// [`FlcT::beta_ref_deg`] of each `(xs[k], alphas_deg[k])` into `out[k]` (the same bits,
    /// through `Engine::infer_block`).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn beta_ref_deg_block(&self, xs: &[f64], alphas_deg: &[f64], out: &mut [f64]) {
        assert!(xs.len() == out.len() && alphas_deg.len() == out.len());
        const CHUNK: usize = crate::fuzzy::BLOCK_ROWS;
        let mut rows = [0.0f64; 2 * CHUNK];
        for ((xs, al), out) in xs
            .chunks(CHUNK)
            .zip(alphas_deg.chunks(CHUNK))
            .zip(out.chunks_mut(CHUNK))
        {
            for (k, (&x, &a)) in xs.iter().zip(al).enumerate() {
                rows[2 * k + self.ix] = x;
                rows[2 * k + self.ialpha] = wrap_angle(a.to_radians()).to_degrees();
            }
            self.engine.infer_block(&rows[..2 * out.len()], out);
        }
    }
}

impl Default for FlcT {
    fn default() -> Self {
        FlcT::new(default_flc_t()).expect("default FLC_T has the right shape")
    }
}

/// FLC_C: `gamma_deg -> theta_deg`, clamped to +-30 degrees.
#[derive(Clone, Debug, PartialEq)]
pub struct FlcC {
    engine: Engine,
}

impl FlcC {
    /// Wraps an engine with exactly one input and one output.
    pub fn new(engine: Engine) -> Result<FlcC> {
        if engine.inputs().len() != 1 || engine.outputs().len() != 1 {
            return Err(Error::Engine(format!(
                "FLC_C needs exactly one input and one output; `{}` has {} inputs",
                engine.name(),
                engine.inputs().len()
            )));
        }
        Ok(FlcC { engine })
    }

    /// The steering angle theta in degrees for `gamma = beta' - beta` (degrees), clamped to
    /// +-30. No allocation.
    #[inline]
    pub fn theta_deg(&self, gamma_deg: f64) -> f64 {
        self.engine
            .infer_unchecked(&[gamma_deg])
            .value
            .clamp(-THETA_MAX_DEG, THETA_MAX_DEG)
    }

    /// [`FlcC::theta_deg`] of each `gamma_deg[k]` into `out[k]` (the same bits, through
    /// `Engine::infer_block`).
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn theta_deg_block(&self, gamma_deg: &[f64], out: &mut [f64]) {
        self.engine.infer_block(gamma_deg, out);
        for o in out.iter_mut() {
            *o = o.clamp(-THETA_MAX_DEG, THETA_MAX_DEG);
        }
    }
}

impl Default for FlcC {
    fn default() -> Self {
        FlcC::new(default_flc_c()).expect("default FLC_C has the right shape")
    }
}

/// The paper's cascade: `beta' = FLC_T(x, alpha)`, `gamma = beta' - beta`,
/// `theta = FLC_C(gamma)` clamped to +-30 degrees.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Cascade {
    pub flc_t: FlcT,
    pub flc_c: FlcC,
}

impl Cascade {
    /// A cascade from two engines, checking their shapes (see [`FlcT::new`], [`FlcC::new`]).
    pub fn new(flc_t: Engine, flc_c: Engine) -> Result<Cascade> {
        Ok(Cascade {
            flc_t: FlcT::new(flc_t)?,
            flc_c: FlcC::new(flc_c)?,
        })
    }

    /// FLC_T's beta' in degrees.
    #[inline]
    pub fn beta_ref_deg(&self, x: f64, alpha_deg: f64) -> f64 {
        self.flc_t.beta_ref_deg(x, alpha_deg)
    }

    /// FLC_C's theta in degrees (clamped to +-30).
    #[inline]
    pub fn theta_deg(&self, gamma_deg: f64) -> f64 {
        self.flc_c.theta_deg(gamma_deg)
    }

    /// FLC_T's beta' for a state, in **radians** (the `hitch` action mode sets beta to it).
    #[inline]
    pub fn beta_ref_for_state(&self, s: &State) -> f64 {
        self.beta_ref_deg(s.x, s.alpha.to_degrees()).to_radians()
    }

    /// The cascade's steering angle for a state, in **radians** (the unit of
    /// [`crate::dynamics::step`]).
    #[inline]
    pub fn theta_for_state(&self, s: &State) -> f64 {
        let beta_ref = self.beta_ref_deg(s.x, s.alpha.to_degrees());
        self.theta_deg(beta_ref - s.beta.to_degrees()).to_radians()
    }
}

impl SetpointTracker for FlcC {
    #[inline]
    fn theta_deg(&self, gamma_deg: f64) -> f64 {
        FlcC::theta_deg(self, gamma_deg)
    }

    fn theta_deg_block(&self, gamma_deg: &[f64], out: &mut [f64]) {
        FlcC::theta_deg_block(self, gamma_deg, out)
    }
}

/// The whole cascade as an inner loop: FLC_C tracks, FLC_T gives `Residual` mode its
/// reference.
impl SetpointTracker for Cascade {
    #[inline]
    fn theta_deg(&self, gamma_deg: f64) -> f64 {
        Cascade::theta_deg(self, gamma_deg)
    }

    fn theta_deg_block(&self, gamma_deg: &[f64], out: &mut [f64]) {
        self.flc_c.theta_deg_block(gamma_deg, out)
    }

    #[inline]
    fn reference_deg(&self, x: f64, alpha_deg: f64) -> Option<f64> {
        Some(self.beta_ref_deg(x, alpha_deg))
    }
}

/// What a [`FuzzyObsPolicy`] outputs: the cascade's steering theta (for `Steer` mode) or
/// FLC_T's beta' (for `Setpoint` and `Hitch` modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PolicyOutput {
    Theta,
    Beta,
}

impl PolicyOutput {
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "theta" => Ok(PolicyOutput::Theta),
            "beta" => Ok(PolicyOutput::Beta),
            other => Err(Error::UnknownName {
                field: "output",
                value: other.to_string(),
                allowed: "'theta' or 'beta'",
            }),
        }
    }
}

/// The fuzzy baseline as a policy on **normalised observations** (what `truck_env`'s
/// `FuzzyPolicy` runs, and what fused evaluation runs in Rust): the observation is
/// denormalised with `x_limit` and `jackknife` (degrees) as given, and the action comes back
/// normalised and rounded to `f32`, exactly as the Python policy hands it to the env.
#[derive(Clone, Debug, PartialEq)]
pub struct FuzzyObsPolicy {
    pub flc_t: FlcT,
    pub flc_c: FlcC,
    pub x_limit: f64,
    pub jackknife: f64,
}

impl FuzzyObsPolicy {
    /// The normalised action (`output`) for one observation (finite observations give
    /// finite actions).
    #[inline]
    pub fn act(&self, obs: &[f32; 4], output: PolicyOutput) -> f32 {
        self.action_from(self.beta_ref_of(obs), obs, output)
    }

    /// FLC_T's inputs for an observation: `(x, alpha_deg)`, denormalised.
    #[inline(always)]
    fn flc_t_inputs(&self, obs: &[f32]) -> (f64, f64) {
        (obs[0] as f64 * self.x_limit, obs[2] as f64 * 180.0)
    }

    /// FLC_C's input, the hitch error `beta' - beta` in degrees.
    #[inline(always)]
    fn hitch_error(&self, beta_ref: f64, obs: &[f32]) -> f64 {
        beta_ref - obs[3] as f64 * self.jackknife
    }

    /// An angle in degrees as the normalised action.
    #[inline(always)]
    fn normalised(deg: f64) -> f32 {
        (deg / MAX_ANGLE_DEG).clamp(-1.0, 1.0) as f32
    }

    /// FLC_T's beta' (degrees) for an observation: the first half of [`FuzzyObsPolicy::act`].
    #[inline(always)]
    fn beta_ref_of(&self, obs: &[f32]) -> f64 {
        let (x, alpha_deg) = self.flc_t_inputs(obs);
        self.flc_t.beta_ref_deg(x, alpha_deg)
    }

    /// The normalised action from beta' (and, for theta, FLC_C of the hitch error): the
    /// second half of [`FuzzyObsPolicy::act`].
    #[inline(always)]
    fn action_from(&self, beta_ref: f64, obs: &[f32], output: PolicyOutput) -> f32 {
        Self::normalised(match output {
            PolicyOutput::Theta => self.flc_c.theta_deg(self.hitch_error(beta_ref, obs)),
            PolicyOutput::Beta => beta_ref,
        })
    }

    /// [`FuzzyObsPolicy::act`] for a block: `obs` holds one observation per slot (4 values
    /// each), `live` which slots to act on; `out[i]` gets slot `i`'s action (as `f64`, the
    /// `f32` value `act` gives), 0 for a slot that is not live. Per `BLOCK_ROWS` slots,
    /// FLC_T runs over them first (`FlcT::beta_ref_deg_block`) and FLC_C after it
    /// (`FlcC::theta_deg_block`), both through `Engine::infer_block` (rows of one input cell
    /// combination side by side), so no slot's FLC_C waits on its own FLC_T; the arithmetic
    /// per slot is `act`'s (the same helpers), so are the bits.
    ///
    /// # Panics
    /// If `obs.len() != 4 * out.len()` or `live.len() != out.len()`.
    pub fn act_block(&self, obs: &[f32], live: &[bool], out: &mut [f64], output: PolicyOutput) {
        assert_eq!(obs.len(), 4 * out.len(), "act_block: obs and out lengths");
        assert_eq!(live.len(), out.len(), "act_block: live and out lengths");
        const CHUNK: usize = crate::fuzzy::BLOCK_ROWS;
        let (mut xs, mut alphas) = ([0.0f64; CHUNK], [0.0f64; CHUNK]);
        let (mut beta, mut gamma) = ([0.0f64; CHUNK], [0.0f64; CHUNK]);
        for ((obs, out), live) in obs
            .chunks(4 * CHUNK)
            .zip(out.chunks_mut(CHUNK))
            .zip(live.chunks(CHUNK))
        {
            let m = out.len();
            // beta' in degrees (`beta_ref_of`'s bits).
            for (k, r) in obs.chunks_exact(4).enumerate() {
                (xs[k], alphas[k]) = self.flc_t_inputs(r);
            }
            self.flc_t
                .beta_ref_deg_block(&xs[..m], &alphas[..m], &mut beta[..m]);
            // The action from beta' (`action_from`'s bits).
            let deg: &[f64] = match output {
                PolicyOutput::Theta => {
                    for (k, r) in obs.chunks_exact(4).enumerate() {
                        gamma[k] = self.hitch_error(beta[k], r);
                    }
                    let (g, t) = (&gamma[..m], &mut xs[..m]);
                    self.flc_c.theta_deg_block(g, t);
                    t
                }
                PolicyOutput::Beta => &beta[..m],
            };
            for ((o, &d), &l) in out.iter_mut().zip(deg).zip(live) {
                *o = if l { Self::normalised(d) as f64 } else { 0.0 };
            }
        }
    }
}

/// The inner loop for `mode`: FLC_C (the default one, or the one read from `flc_c_fll` if
/// given) in `Setpoint` mode; the default FLC_T with that FLC_C in `Residual` mode (FLC_T
/// gives the reference the action corrects); none otherwise, and then `flc_c_fll` is not read.
/// Errors: `flc_c_fll` is not FLL, or not an engine of FLC_C's shape.
pub fn tracker_for(
    mode: ActionMode,
    flc_c_fll: Option<&str>,
) -> Result<Option<Arc<dyn SetpointTracker>>> {
    if !matches!(mode, ActionMode::Setpoint | ActionMode::Residual) {
        return Ok(None);
    }
    let flc_c = match flc_c_fll {
        None => FlcC::default(),
        Some(text) => FlcC::new(Engine::from_fll(text)?)?,
    };
    Ok(Some(if mode == ActionMode::Residual {
        Arc::new(Cascade {
            flc_t: FlcT::default(),
            flc_c,
        })
    } else {
        Arc::new(flc_c)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_load_and_have_the_papers_shape() {
        let t = default_flc_t();
        assert_eq!(t.name(), "FLC_T");
        assert_eq!(t.rules().len(), 35);
        let c = default_flc_c();
        assert_eq!(c.name(), "FLC_C");
        assert_eq!(c.rules().len(), 7);
        let _ = Cascade::default();
    }

    #[test]
    fn shapes_are_checked() {
        assert!(FlcT::new(default_flc_c()).is_err());
        assert!(FlcC::new(default_flc_t()).is_err());
        assert!(Cascade::new(default_flc_t(), default_flc_c()).is_ok());
    }

    /// `theta_deg_block` (FLC_C's `infer_block`, the cascade's, and the trait's default
    /// loop) gives `theta_deg`'s bits, row by row, over the whole input range and past it.
    #[test]
    fn theta_deg_block_is_theta_deg_row_by_row() {
        struct Lin;
        impl SetpointTracker for Lin {
            fn theta_deg(&self, gamma: f64) -> f64 {
                0.7 * gamma
            }
        }
        let gammas: Vec<f64> = (0..2001)
            .map(|i| -80.0 + 0.08 * i as f64)
            .chain([0.0, -0.0, 1.5, -19.0, 60.0, 1e9, f64::NAN])
            .collect();
        let flc_c = FlcC::default();
        let cascade = Cascade::default();
        let trackers: [&dyn SetpointTracker; 3] = [&flc_c, &cascade, &Lin];
        for t in trackers {
            let mut out = vec![0.0; gammas.len()];
            t.theta_deg_block(&gammas, &mut out);
            for (g, o) in gammas.iter().zip(&out) {
                assert_eq!(o.to_bits(), t.theta_deg(*g).to_bits(), "gamma {g}");
            }
        }
    }

    /// The block form gives `act`'s bits slot for slot, in both outputs, and 0 for the
    /// slots it does not act on (observations past the normalised range included).
    #[test]
    fn act_block_is_act_slot_for_slot() {
        let p = FuzzyObsPolicy {
            flc_t: FlcT::default(),
            flc_c: FlcC::default(),
            x_limit: 100.0,
            jackknife: 90.0,
        };
        let n = 257;
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u32 << 24) as f32 * 2.6 - 1.3
        };
        let obs: Vec<f32> = (0..4 * n).map(|_| u()).collect();
        let live: Vec<bool> = (0..n).map(|i| i % 5 != 3).collect();
        for output in [PolicyOutput::Theta, PolicyOutput::Beta] {
            let mut out = vec![f64::NAN; n];
            p.act_block(&obs, &live, &mut out, output);
            for i in 0..n {
                let o = [obs[4 * i], obs[4 * i + 1], obs[4 * i + 2], obs[4 * i + 3]];
                let want = if live[i] {
                    p.act(&o, output) as f64
                } else {
                    0.0
                };
                assert_eq!(out[i].to_bits(), want.to_bits(), "slot {i}, {output:?}");
            }
        }
    }

    #[test]
    fn signs_follow_design() {
        let c = Cascade::default();
        // Row VE of Table 2: x > 0 asks beta' > 0, x < 0 beta' < 0, centred: 0.
        assert!(c.beta_ref_deg(50.0, 0.0) > 0.0);
        assert!(c.beta_ref_deg(-50.0, 0.0) < 0.0);
        assert!(c.beta_ref_deg(0.0, 0.0).abs() < 1e-9);
        // Table 3: theta has gamma's sign, zero at zero, within +-30.
        assert!(c.theta_deg(10.0) > 0.0);
        assert!(c.theta_deg(-10.0) < 0.0);
        assert!(c.theta_deg(0.0).abs() < 1e-9);
        assert!(c.theta_deg(1e9) <= 30.0 && c.theta_deg(-1e9) >= -30.0);
        // Alpha wraps: 190 degrees is -170.
        assert!((c.beta_ref_deg(10.0, 190.0) - c.beta_ref_deg(10.0, -170.0)).abs() < 1e-9);
    }

    /// A mode without the controller it needs is a configuration error naming the field (a
    /// `ValueError` in Python), not an episode-state one (a `RuntimeError`), with the same
    /// messages as ever.
    #[test]
    fn a_mode_without_its_controller_is_a_config_error() {
        struct NoRef;
        impl SetpointTracker for NoRef {
            fn theta_deg(&self, gamma: f64) -> f64 {
                gamma
            }
        }
        let cases: [(ActionMode, Option<&dyn SetpointTracker>, &str); 3] = [
            (
                ActionMode::Setpoint,
                None,
                "action_mode 'setpoint' needs an inner controller (FLC_C)",
            ),
            (
                ActionMode::Residual,
                None,
                "action_mode 'residual' needs a reference controller (FLC_T) and FLC_C",
            ),
            (
                ActionMode::Residual,
                Some(&NoRef),
                "action_mode 'residual' needs a reference controller (FLC_T) and FLC_C",
            ),
        ];
        for (mode, tracker, message) in cases {
            let err = check_tracker(mode, tracker).unwrap_err();
            assert!(
                matches!(
                    err,
                    Error::Incompatible {
                        field: "action_mode",
                        ..
                    }
                ),
                "{err:?}"
            );
            assert_eq!(err.to_string(), message);
        }
        assert!(check_tracker(ActionMode::Setpoint, Some(&NoRef)).is_ok());
        assert!(check_tracker(ActionMode::Steer, None).is_ok());
        assert!(check_tracker(ActionMode::Hitch, None).is_ok());
    }

    #[test]
    fn tracker_for_each_action_mode() {
        // No inner loop where the action is theta or beta itself; the FLL is not even read.
        for mode in [ActionMode::Steer, ActionMode::Hitch] {
            assert!(tracker_for(mode, None).unwrap().is_none());
            assert!(tracker_for(mode, Some("not FLL")).unwrap().is_none());
        }
        let (flc_t, flc_c) = (FlcT::default(), FlcC::default());
        let gammas = [-50.0, -7.5, 0.0, 3.0, 42.0];
        // Setpoint: the default FLC_C, without a reference.
        let t = tracker_for(ActionMode::Setpoint, None).unwrap().unwrap();
        for g in gammas {
            assert_eq!(t.theta_deg(g).to_bits(), flc_c.theta_deg(g).to_bits());
        }
        assert_eq!(t.reference_deg(10.0, 20.0), None);
        // Residual: FLC_C tracks, the default FLC_T is the reference.
        let t = tracker_for(ActionMode::Residual, None).unwrap().unwrap();
        for g in gammas {
            assert_eq!(t.theta_deg(g).to_bits(), flc_c.theta_deg(g).to_bits());
        }
        for (x, a) in [(0.0, 0.0), (50.0, -30.0), (-80.0, 170.0)] {
            let want = flc_t.beta_ref_deg(x, a);
            assert_eq!(
                t.reference_deg(x, a).map(f64::to_bits),
                Some(want.to_bits())
            );
        }
        // Whatever it returns serves its mode.
        for mode in [
            ActionMode::Steer,
            ActionMode::Setpoint,
            ActionMode::Hitch,
            ActionMode::Residual,
        ] {
            check_tracker(mode, tracker_for(mode, None).unwrap().as_deref()).unwrap();
        }
        // A given FLC_C is used in both modes; the FLL's own errors come through.
        for mode in [ActionMode::Setpoint, ActionMode::Residual] {
            let t = tracker_for(mode, Some(FLC_C_FLL)).unwrap().unwrap();
            assert_eq!(t.theta_deg(12.0).to_bits(), flc_c.theta_deg(12.0).to_bits());
            assert!(matches!(
                tracker_for(mode, Some("Engine: E\nbogus")),
                Err(Error::Fll { .. })
            ));
            assert!(matches!(
                tracker_for(mode, Some(FLC_T_FLL)),
                Err(Error::Engine(_))
            ));
        }
    }

    /// Item 6 of the brief: the exact centroid against a fine-grid numeric one, on 1000
    /// random inputs per controller (inputs reach past the ranges to exercise clamping).
    #[test]
    fn exact_centroid_matches_a_fine_grid() {
        use crate::fuzzy::centroid::grid_centroid;
        // 200001 points in optimised builds; 20001 in debug ones (still ~1e-5 degrees).
        let n = if cfg!(debug_assertions) {
            20_001
        } else {
            200_001
        };
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = |lo: f64, hi: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        let t = default_flc_t();
        let c = default_flc_c();
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let (e, inputs) = if k % 2 == 0 {
                (&t, vec![rnd(-110.0, 110.0), rnd(-180.0, 180.0)])
            } else {
                (&c, vec![rnd(-70.0, 70.0)])
            };
            let exact = e.infer(&inputs).unwrap();
            let levels = e.clip_levels(&inputs).unwrap();
            match grid_centroid(e.output(), &levels, n) {
                Some(g) => {
                    assert!(exact.fired, "{inputs:?}");
                    let d = (exact.value - g).abs();
                    worst = worst.max(d);
                    assert!(
                        d < 1e-3,
                        "{} at {inputs:?}: exact {} grid {g}",
                        e.name(),
                        exact.value
                    );
                }
                None => assert!(!exact.fired, "{inputs:?}"),
            }
        }
        println!("worst exact - grid centroid: {worst:e} degrees ({n} points)");
        assert!(worst < 1e-3, "{worst}");
    }
}
