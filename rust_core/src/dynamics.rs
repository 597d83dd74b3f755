//! Truck-and-trailer kinematics: the paper's equations (2) to (7) and a coherent variant.
//!
//! Angles are radians inside this module; the public API of the crate speaks degrees
//! (see `task`). Signs (docs/architecture.md): `alpha` is measured from the +y axis to the
//! trailer's heading (rear to hitch), positive towards +x; `beta` is the cab relative to the
//! trailer; `theta` the steering angle relative to the cab. The rig always reverses.

use crate::detmath;
use crate::error::{Error, Result};

/// Physical parameters of the rig (the paper's Table 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Distance the steering wheel moves per step (the paper's `v`).
    pub v: f64,
    /// Length of the cab, `L_C`.
    pub cab_length: f64,
    /// Length of the trailer, `L_T`.
    pub trailer_length: f64,
}

impl Default for Params {
    /// The paper's Figs 9 to 11: `v = 1`, `L_C = 2`, `L_T = 8`.
    fn default() -> Self {
        Params {
            v: 1.0,
            cab_length: 2.0,
            trailer_length: 8.0,
        }
    }
}

impl Params {
    /// Checks that every field is finite and positive, and that one step is no longer than the
    /// cab (longer steps make the discrete model meaningless: the arcsine saturates).
    pub fn validate(&self) -> Result<()> {
        positive("v", self.v)?;
        positive("cab_length", self.cab_length)?;
        positive("trailer_length", self.trailer_length)?;
        if self.v > self.cab_length {
            return Err(Error::InvalidParam {
                field: "v",
                value: self.v,
                allowed: format!("(0, cab_length = {}]", self.cab_length),
            });
        }
        Ok(())
    }
}

fn positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParam {
            field,
            value,
            allowed: "a finite number > 0".into(),
        })
    }
}

/// The rig's state. `alpha` and `beta` in radians.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct State {
    pub x: f64,
    pub y: f64,
    pub alpha: f64,
    pub beta: f64,
}

impl State {
    /// A state from the public units (lengths, degrees).
    pub fn from_degrees(x: f64, y: f64, alpha_deg: f64, beta_deg: f64) -> Self {
        State {
            x,
            y,
            alpha: alpha_deg.to_radians(),
            beta: beta_deg.to_radians(),
        }
    }

    /// `(x, y, alpha_deg, beta_deg)`.
    pub fn to_degrees(&self) -> [f64; 4] {
        [
            self.x,
            self.y,
            self.alpha.to_degrees(),
            self.beta.to_degrees(),
        ]
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.alpha.is_finite() && self.beta.is_finite()
    }
}

/// Which equations advance the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum Model {
    /// Equations (2) to (7) of the paper, verbatim (arcsin arguments clamped to [-1, 1]).
    #[default]
    Paper,
    /// As `Paper`, but `beta` is the true hitch angle: the trailer's own rotation in the step
    /// is subtracted from it.
    Kinematic,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Paper => "paper",
            Model::Kinematic => "kinematic",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(Model::Paper),
            "kinematic" => Ok(Model::Kinematic),
            other => Err(Error::UnknownName {
                field: "dynamics",
                value: other.to_string(),
                allowed: "'paper' or 'kinematic'",
            }),
        }
    }
}

/// Wraps an angle in radians to (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let r = a.rem_euclid(TAU); // [0, 2pi)
    if r > PI {
        r - TAU
    } else {
        r
    }
}

#[inline(always)]
fn asin_clamped<const SMALL: bool>(a: f64) -> f64 {
    let a = a.clamp(-1.0, 1.0);
    if SMALL {
        detmath::asin_small(a)
    } else {
        detmath::asin(a)
    }
}

impl Params {
    /// Whether both arcsine arguments of a step are below 1/2 in magnitude for every state and
    /// every `|theta| <= 30` degrees: `|d_c sin(beta) / L_T| <= v / L_T` and
    /// `|v sin(theta) / L_C| <= v / (2 L_C)` (`sin` of the double nearest 30 degrees is under
    /// 1/2), with a margin for rounding. The paper's rig
    /// (`v / L_T = 1/8`, `v / (2 L_C) = 1/4`) qualifies; then [`step_in_range`] may use
    /// `SMALL_ASIN`.
    pub fn small_asin(&self) -> bool {
        let margin = 0.49;
        self.v / self.trailer_length < margin && self.v * 0.5 / self.cab_length < margin
    }
}

/// Wraps an angle in (-2 pi, 2 pi) to (-pi, pi] with one add: the same bits as
/// [`wrap_angle`] there (`rem_euclid` is exact, and so is this subtraction by Sterbenz), and no
/// call, so a loop of it vectorises.
#[inline(always)]
pub fn wrap_angle_near(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    }
}

/// One step of the chosen model with steering angle `theta` (radians). Pure. The sines,
/// cosines and arcsines are [`detmath`]'s, so a step gives the same bits on every platform.
///
/// The returned `alpha` is wrapped to (-pi, pi]; `beta` is not wrapped (a jackknife ends the
/// episode long before it matters).
#[inline]
pub fn step(model: Model, p: &Params, s: &State, theta: f64) -> State {
    step_impl::<true, false>(model, p, s, theta)
}

/// [`step`] without its range checks: the same bits as `step` when `alpha` is in (-pi, pi],
/// `|beta|` is at most [`detmath::REDUCE_LIMIT`] and `|theta|` at most 30 degrees (every
/// step of an episode is: alpha is wrapped, beta ends the episode past 180 degrees and theta is
/// clamped to 30), and, with `SMALL_ASIN`, when `p.small_asin()`. It has no branch and no
/// call on the state, so a loop of it over arrays vectorises; outside that range its result is
/// unspecified (but never undefined behaviour).
#[inline(always)]
pub fn step_in_range<const SMALL_ASIN: bool>(
    model: Model,
    p: &Params,
    s: &State,
    theta: f64,
) -> State {
    step_impl::<false, SMALL_ASIN>(model, p, s, theta)
}

#[inline(always)]
fn step_impl<const CHECKED: bool, const SMALL_ASIN: bool>(
    model: Model,
    p: &Params,
    s: &State,
    theta: f64,
) -> State {
    let sin_cos = |v: f64| {
        if CHECKED {
            detmath::sin_cos(v)
        } else {
            detmath::sin_cos_reduced(v)
        }
    };
    let (st, ct) = sin_cos(theta);
    let (sb, cb) = sin_cos(s.beta);
    let (sa, ca) = sin_cos(s.alpha);
    let d_c = -p.v * ct; // (2)
    let d_t = d_c * cb; // (3)
    let x = s.x + d_t * sa; // (4)
    let y = s.y + d_t * ca; // (5)
                            // The divisions by the lengths are multiplications by their reciprocals, which a loop over
                            // many rigs computes once.
    let d_alpha = -asin_clamped::<SMALL_ASIN>(d_c * sb * (1.0 / p.trailer_length)); // (6)
    let d_beta = -asin_clamped::<SMALL_ASIN>(-p.v * st * (1.0 / p.cab_length)); // (7)
    let beta = match model {
        Model::Paper => s.beta + d_beta,
        Model::Kinematic => s.beta + d_beta - d_alpha,
    };
    let alpha = s.alpha + d_alpha;
    State {
        x,
        y,
        alpha: if CHECKED {
            wrap_angle(alpha)
        } else {
            wrap_angle_near(alpha)
        },
        beta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: Params = Params {
        v: 1.0,
        cab_length: 2.0,
        trailer_length: 8.0,
    };

    #[test]
    fn paper_step_matches_hand_computation() {
        // x = 10, y = 50, alpha = 30 deg, beta = 20 deg, theta = 10 deg, by hand:
        let s = State::from_degrees(10.0, 50.0, 30.0, 20.0);
        let theta = 10f64.to_radians();
        let d_c = -(10f64.to_radians().cos()); // -0.984807753012208
        let d_t = d_c * 20f64.to_radians().cos(); // -0.925416578098
        let x = 10.0 + d_t * 0.5; // sin 30 = 0.5
        let y = 50.0 + d_t * 3f64.sqrt() / 2.0;
        let alpha = 30f64.to_radians() - (d_c * 20f64.to_radians().sin() / 8.0).asin();
        let beta = 20f64.to_radians() - (-(10f64.to_radians().sin()) / 2.0).asin();
        let n = step(Model::Paper, &P, &s, theta);
        assert!((n.x - x).abs() < 1e-12, "{} vs {}", n.x, x);
        assert!((n.y - y).abs() < 1e-12);
        assert!((n.alpha - alpha).abs() < 1e-12);
        assert!((n.beta - beta).abs() < 1e-12);
        // And against literal decimals worked out separately.
        assert!((n.x - 9.537_291_710_800_838).abs() < 1e-9, "{}", n.x);
        assert!(
            (n.alpha.to_degrees() - 32.413_038_116_9).abs() < 1e-6,
            "{}",
            n.alpha.to_degrees()
        );
        assert!(
            (n.beta.to_degrees() - 24.980_925_321_9).abs() < 1e-6,
            "{}",
            n.beta.to_degrees()
        );
    }

    #[test]
    fn kinematic_step_subtracts_trailer_rotation() {
        let s = State::from_degrees(10.0, 50.0, 30.0, 20.0);
        let theta = 10f64.to_radians();
        let p = step(Model::Paper, &P, &s, theta);
        let k = step(Model::Kinematic, &P, &s, theta);
        assert_eq!(p.x, k.x);
        assert_eq!(p.y, k.y);
        assert_eq!(p.alpha, k.alpha);
        let expected = s.beta + (P.v * theta.sin() / P.cab_length).asin() - (k.alpha - s.alpha);
        assert!((k.beta - expected).abs() < 1e-12);
        assert!(k.beta < p.beta);
    }

    #[test]
    fn reversing_moves_towards_the_dock() {
        let s = State::from_degrees(0.0, 100.0, 0.0, 0.0);
        let n = step(Model::Paper, &P, &s, 0.0);
        assert!((n.y - 99.0).abs() < 1e-12);
        assert_eq!(n.x, 0.0);
    }

    #[test]
    fn positive_beta_turns_alpha_positive() {
        for model in [Model::Paper, Model::Kinematic] {
            let s = State::from_degrees(0.0, 100.0, 0.0, 10.0);
            assert!(step(model, &P, &s, 0.0).alpha > 0.0);
            let s = State::from_degrees(0.0, 100.0, 0.0, -10.0);
            assert!(step(model, &P, &s, 0.0).alpha < 0.0);
        }
    }

    #[test]
    fn positive_theta_raises_beta() {
        let s = State::from_degrees(0.0, 100.0, 0.0, 0.0);
        for model in [Model::Paper, Model::Kinematic] {
            assert!(step(model, &P, &s, 0.2).beta > 0.0);
            assert!(step(model, &P, &s, -0.2).beta < 0.0);
        }
    }

    #[test]
    fn positive_alpha_moves_x_towards_zero_from_the_right() {
        // x > 0 asks for alpha > 0, which needs beta' > 0: row VE of Table 2 (RI -> PM).
        let s = State::from_degrees(20.0, 100.0, 15.0, 0.0);
        assert!(step(Model::Paper, &P, &s, 0.0).x < 20.0);
    }

    #[test]
    fn alpha_is_wrapped() {
        let s = State::from_degrees(0.0, 100.0, 179.9, 60.0);
        let n = step(Model::Paper, &P, &s, 0.0);
        assert!(n.alpha <= std::f64::consts::PI && n.alpha > -std::f64::consts::PI);
        assert!(n.alpha < 0.0);
        assert_eq!(wrap_angle(std::f64::consts::PI), std::f64::consts::PI);
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-15);
        assert!((wrap_angle(7.0) - (7.0 - std::f64::consts::TAU)).abs() < 1e-15);
    }

    #[test]
    fn small_asin_holds_for_the_paper_rig_only_when_provable() {
        assert!(P.small_asin());
        assert!(Params::default().small_asin());
        // v / L_T >= 0.49: the trailer's arcsine may pass 1/2.
        assert!(!Params {
            v: 1.0,
            cab_length: 2.0,
            trailer_length: 2.0
        }
        .small_asin());
        // v sin(30) / L_C >= 0.49.
        assert!(!Params {
            v: 1.0,
            cab_length: 1.0,
            trailer_length: 8.0
        }
        .small_asin());
    }

    #[test]
    fn params_validation_names_the_field() {
        let bad = Params { v: 0.0, ..P };
        assert!(bad.validate().unwrap_err().to_string().contains("v"));
        let bad = Params {
            trailer_length: f64::NAN,
            ..P
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("trailer_length"));
        let bad = Params { v: 3.0, ..P };
        assert!(bad.validate().is_err());
        assert!(P.validate().is_ok());
    }
}
