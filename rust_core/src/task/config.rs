//! Everything that fixes the task apart from the action mode: the workspace, the docking
//! tolerances, the reset box and the options (randomised rig, observation noise, steering
//! rate limit), validated.

use super::options::Randomize;
use crate::dynamics::{wrap_angle, Model, Params, State};
use crate::error::{Error, Result};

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

    /// The named presets, in the order the API lists them.
    pub const PRESETS: [(&'static str, Tolerance); 2] = [
        ("standard", Tolerance::STANDARD),
        ("strict", Tolerance::STRICT),
    ];

    pub fn preset(name: &str) -> Result<Tolerance> {
        Tolerance::PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, t)| t)
            .ok_or_else(|| Error::UnknownName {
                field: "tolerance",
                value: name.to_string(),
                allowed: "'standard' or 'strict'",
            })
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
    fn default() -> Self {
        ResetRange::RANDOM
    }
}

impl ResetRange {
    /// The standard box, the env's reset distribution and the `random` suite's: x in
    /// [-80, 80], y in [100, 200], alpha in [-60, 60], beta in [-30, 30].
    pub const RANDOM: ResetRange = ResetRange {
        x: (-80.0, 80.0),
        y: (100.0, 200.0),
        alpha_deg: (-60.0, 60.0),
        beta_deg: (-30.0, 30.0),
    };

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
    /// The start box (the env's `start`): the reset distribution of `Episode::reset_random`.
    pub reset: ResetRange,
    /// Per-episode uniform ranges of the rig's parameters (off by default).
    pub randomize: Randomize,
    /// Standard deviations of the Gaussian noise added to the observed state before its
    /// normalisation, `(x, y, alpha_deg, beta_deg)` in state units (all 0: no noise).
    pub obs_noise: [f64; 4],
    /// The steering rate limit in degrees per step: the applied steering angle stays within
    /// this of the previous step's (0 at an episode's start). `None`: unlimited.
    pub steer_rate_deg: Option<f64>,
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
            randomize: Randomize::default(),
            obs_noise: [0.0; 4],
            steer_rate_deg: None,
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
        self.validate_start(&self.reset)?;
        self.randomize.validate(&self.params)?;
        for (field, sigma) in [
            ("obs_noise x", self.obs_noise[0]),
            ("obs_noise y", self.obs_noise[1]),
            ("obs_noise alpha", self.obs_noise[2]),
            ("obs_noise beta", self.obs_noise[3]),
        ] {
            check_nonneg(field, sigma, false)?;
        }
        if let Some(r) = self.steer_rate_deg {
            check_nonneg("steer_rate", r, true)?;
        }
        Ok(())
    }

    /// Whether any option that needs per-env state beyond the state itself is on
    /// (randomised rig, observation noise, steering rate limit).
    pub fn has_options(&self) -> bool {
        self.randomize.is_on() || self.has_noise() || self.steer_rate_deg.is_some()
    }

    /// Whether any observation noise sigma is positive.
    pub fn has_noise(&self) -> bool {
        self.obs_noise.iter().any(|&s| s > 0.0)
    }

    /// Checks a start box against this workspace: every interval finite with `lo <= hi`,
    /// x within `+-x_limit`, y in `(0, y_max]`, alpha within 180 and beta within the
    /// jackknife angle.
    pub fn validate_start(&self, r: &ResetRange) -> Result<()> {
        check_interval("start x", r.x, -self.x_limit, self.x_limit)?;
        check_interval("start y", r.y, 0.0, self.y_max)?;
        if r.y.0 <= 0.0 {
            return Err(Error::InvalidParam {
                field: "start y",
                value: r.y.0,
                allowed: format!("(0, {}]", self.y_max),
            });
        }
        check_interval("start alpha", r.alpha_deg, -180.0, 180.0)?;
        check_interval(
            "start beta",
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
