//! The per-env step that [`Episode`](super::Episode) and [`crate::batch::Batch`] share, beside
//! the action mode's controls ([`crate::control::controls`]): the action's scaling, the
//! dynamics step judged at the dock line, the observation and the reset draw.

use rand_chacha::ChaCha8Rng;
use rand_core::Rng;

use super::{Outcome, ResetRange, TaskConfig};
use crate::control::MAX_ANGLE_DEG;
use crate::dynamics::{step, wrap_angle, State};
use crate::error::{Error, Result};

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

/// [`observe`] of a state given in degrees, `(x, y, alpha_deg, beta_deg)` (the noisy
/// observation's normalisation): the same bits as `observe` for `State::to_degrees`.
#[inline]
pub fn observe_deg(cfg: &TaskConfig, d: [f64; 4]) -> [f32; OBS_DIM] {
    let o = [
        d[0] * (1.0 / cfg.x_limit),
        2.0 * d[1] * (1.0 / cfg.y_max) - 1.0,
        d[2] * (1.0 / 180.0),
        d[3] * (1.0 / cfg.jackknife_deg),
    ];
    o.map(|v| (v as f32).clamp(-OBS_BOUND, OBS_BOUND))
}

/// [`advance`] with the rig `p` in place of `cfg.params` (a randomised episode's).
#[inline]
pub fn advance_with(
    cfg: &TaskConfig,
    p: &crate::dynamics::Params,
    s: &State,
    theta: f64,
    hitch: Option<f64>,
) -> (State, Outcome) {
    let s0 = start_of_step(s, hitch);
    judge(cfg, &s0, step(cfg.model, p, &s0, theta))
}

/// Advances `s` by one step of steering `theta` (radians), optionally with beta forced first
/// (hitch mode), and judges the result. Returns the new state (at the dock-line crossing when
/// the rear reached `y <= 0`) and the outcome of this step, ignoring the step limit.
#[inline]
pub fn advance(cfg: &TaskConfig, s: &State, theta: f64, hitch: Option<f64>) -> (State, Outcome) {
    advance_with(cfg, &cfg.params, s, theta, hitch)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::Tolerance;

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
}
