//! The env options beyond the task itself: per-episode domain randomisation of the rig
//! ([`Randomize`]), Gaussian observation noise (`TaskConfig::obs_noise`) and a steering rate
//! limit (`TaskConfig::steer_rate_deg`), and the per-env state they add ([`Extras`]), which
//! [`Episode`](super::Episode) and [`crate::batch::Batch`] share so that their arithmetic is
//! the same, bit for bit.
//!
//! Random streams: every env has its reset RNG (ChaCha8, stream 0, which draws the start
//! states exactly as before) and two more ChaCha8 generators with the same key on streams
//! [`NOISE_STREAM`] (the observation noise) and [`PARAMS_STREAM`] (the randomised rig), so
//! turning noise or randomisation on changes neither the start states drawn for a seed nor
//! each other's draws.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use super::step::{advance_with, observe_deg};
use super::{Outcome, TaskConfig};
use crate::control::{controls, ActionMode, SetpointTracker};
use crate::detmath;
use crate::dynamics::{Params, State};
use crate::error::{Error, Result};
use crate::task::OBS_DIM;

/// The ChaCha8 stream of the observation noise.
pub const NOISE_STREAM: u64 = 1;
/// The ChaCha8 stream of the randomised rig parameters.
pub const PARAMS_STREAM: u64 = 2;

/// Per-episode uniform ranges of the rig's parameters (domain randomisation); `None` keeps
/// the configuration's value. Drawn at every reset.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Randomize {
    pub v: Option<(f64, f64)>,
    pub cab_length: Option<(f64, f64)>,
    pub trailer_length: Option<(f64, f64)>,
}

impl Randomize {
    pub fn is_on(&self) -> bool {
        self.v.is_some() || self.cab_length.is_some() || self.trailer_length.is_some()
    }

    /// Checks every range (finite, `0 < lo <= hi`) and that every possible draw keeps
    /// `v <= cab_length` (the largest `v` at most the smallest cab length), with `base`
    /// standing in for the parameters that are not randomised.
    pub fn validate(&self, base: &Params) -> Result<()> {
        for (field, r) in [
            ("randomize v", self.v),
            ("randomize cab_length", self.cab_length),
            ("randomize trailer_length", self.trailer_length),
        ] {
            if let Some((lo, hi)) = r {
                for b in [lo, hi] {
                    if !(b.is_finite() && b > 0.0) {
                        return Err(Error::InvalidParam {
                            field,
                            value: b,
                            allowed: "finite bounds > 0".into(),
                        });
                    }
                }
                if lo > hi {
                    return Err(Error::InvalidParam {
                        field,
                        value: lo,
                        allowed: format!("a lower bound <= the upper bound {hi}"),
                    });
                }
            }
        }
        let v_hi = self.v.map_or(base.v, |r| r.1);
        let cab_lo = self.cab_length.map_or(base.cab_length, |r| r.0);
        if v_hi > cab_lo {
            return Err(Error::InvalidParam {
                field: "randomize v",
                value: v_hi,
                allowed: format!(
                    "an upper bound <= the smallest cab_length {cab_lo} (0 < v <= cab_length \
                     for every draw)"
                ),
            });
        }
        Ok(())
    }

    /// One draw: three uniforms, always (so each parameter's draw does not depend on which
    /// others are randomised), each clamped to its range against rounding.
    pub fn draw(&self, rng: &mut ChaCha8Rng, base: &Params) -> Params {
        let mut one = |r: Option<(f64, f64)>, fixed: f64| {
            let u = unit(rng);
            match r {
                Some((lo, hi)) => (lo + (hi - lo) * u).clamp(lo, hi),
                None => fixed,
            }
        };
        Params {
            v: one(self.v, base.v),
            cab_length: one(self.cab_length, base.cab_length),
            trailer_length: one(self.trailer_length, base.trailer_length),
        }
    }
}

/// A uniform f64 in [0, 1) from 53 random bits.
#[inline]
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normal draws by Box-Muller, `sqrt(-2 ln u1) (cos, sin)(2 pi u2
/// - pi)` with `u1` in (0, 1] and `u2` in [0, 1) from 53 bits each, in plain IEEE arithmetic
/// ([`detmath::ln`], [`detmath::sin_cos`], `sqrt`): the same bits on every CPU.
pub fn normal_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    let u1 = ((rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64);
    let u2 = unit(rng);
    let r = (-2.0 * detmath::ln(u1)).sqrt();
    let (s, c) = detmath::sin_cos(std::f64::consts::TAU * u2 - std::f64::consts::PI);
    (r * c, r * s)
}

/// What the options add to one env's state: the rig of the current episode, the steering
/// angle applied in the previous step, the noise and parameter generators and the
/// observation last returned.
#[derive(Clone, Debug)]
pub struct Extras {
    /// The rig of the current episode (the configuration's unless randomised).
    pub params: Params,
    /// The steering angle applied in the previous step, degrees (0 at an episode's start).
    pub theta_deg: f64,
    noise: ChaCha8Rng,
    draw: ChaCha8Rng,
    /// The observation last returned (noisy when noise is on).
    pub obs: [f32; OBS_DIM],
}

/// The part of [`Extras`] a snapshot keeps (the generators' key is the reset RNG's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtrasSnapshot {
    pub params: Params,
    pub theta_deg: f64,
    pub obs: [f32; OBS_DIM],
    pub noise_word_pos: u128,
    pub draw_word_pos: u128,
}

fn stream(seed: [u8; 32], stream: u64, pos: u128) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::from_seed(seed);
    r.set_stream(stream);
    r.set_word_pos(pos);
    r
}

impl Extras {
    /// Seeded as `ChaCha8Rng::seed_from_u64(seed)` on the noise and parameter streams.
    pub fn new(cfg: &TaskConfig, seed: u64) -> Self {
        let key = ChaCha8Rng::seed_from_u64(seed).get_seed();
        Extras {
            params: cfg.params,
            theta_deg: 0.0,
            noise: stream(key, NOISE_STREAM, 0),
            draw: stream(key, PARAMS_STREAM, 0),
            obs: [0.0; OBS_DIM],
        }
    }

    /// Reseeds both generators (with the reset RNG's seed).
    pub fn seed(&mut self, seed: u64) {
        let key = ChaCha8Rng::seed_from_u64(seed).get_seed();
        self.noise = stream(key, NOISE_STREAM, 0);
        self.draw = stream(key, PARAMS_STREAM, 0);
    }

    /// A new episode from `s`: the rig drawn (when randomised), the previous steering angle
    /// 0, and the first observation.
    pub fn begin(&mut self, cfg: &TaskConfig, s: &State) {
        self.params = if cfg.randomize.is_on() {
            cfg.randomize.draw(&mut self.draw, &cfg.params)
        } else {
            cfg.params
        };
        self.theta_deg = 0.0;
        self.obs = self.observe(cfg, s);
    }

    /// The steering angle the rate limit lets through after `theta_deg` (what the action
    /// mode computed), remembered for the next step.
    #[inline]
    pub fn limit(&mut self, cfg: &TaskConfig, theta_deg: f64) -> f64 {
        let t = match cfg.steer_rate_deg {
            Some(r) => theta_deg.clamp(self.theta_deg - r, self.theta_deg + r),
            None => theta_deg,
        };
        self.theta_deg = t;
        t
    }

    /// One step of the rig from `s` with a scaled action (degrees) under `mode`: the mode's
    /// controls, the rate limit, the dynamics with this episode's rig, judged (the step limit
    /// aside). Returns the state kept, the outcome and the steering angle applied. This is
    /// the step of both `Episode` and `Batch`.
    #[inline]
    pub fn advance(
        &mut self,
        cfg: &TaskConfig,
        mode: ActionMode,
        tracker: Option<&dyn SetpointTracker>,
        s: &State,
        action_deg: f64,
    ) -> (State, Outcome, f64) {
        let (theta_deg, hitch) = controls(mode, tracker, s, action_deg);
        let theta_deg = self.limit(cfg, theta_deg);
        let (next, outcome) = advance_with(cfg, &self.params, s, theta_deg.to_radians(), hitch);
        (next, outcome, theta_deg)
    }

    /// The observation of `s`: with noise, four normal draws (always four, whatever the
    /// sigmas) scaled by `cfg.obs_noise` and added to the state in degrees before the
    /// normalisation and the clip; without, [`observe`](super::observe)'s, drawing nothing.
    pub fn observe(&mut self, cfg: &TaskConfig, s: &State) -> [f32; OBS_DIM] {
        if cfg.has_noise() {
            let mut d = s.to_degrees();
            let (a, b) = normal_pair(&mut self.noise);
            let (c, e) = normal_pair(&mut self.noise);
            for (v, (z, sigma)) in d
                .iter_mut()
                .zip([a, b, c, e].into_iter().zip(cfg.obs_noise))
            {
                if sigma > 0.0 {
                    *v += sigma * z;
                }
            }
            observe_deg(cfg, d)
        } else {
            super::observe(cfg, s)
        }
    }

    /// Sets `obs` to the observation of `s` (see [`Extras::observe`]) and returns it.
    pub fn observe_store(&mut self, cfg: &TaskConfig, s: &State) -> [f32; OBS_DIM] {
        self.obs = self.observe(cfg, s);
        self.obs
    }

    pub fn snapshot(&self) -> ExtrasSnapshot {
        ExtrasSnapshot {
            params: self.params,
            theta_deg: self.theta_deg,
            obs: self.obs,
            noise_word_pos: self.noise.get_word_pos(),
            draw_word_pos: self.draw.get_word_pos(),
        }
    }

    /// Restores `snap` under the reset RNG's key `seed`.
    pub fn restore(&mut self, snap: &ExtrasSnapshot, seed: [u8; 32]) -> Result<()> {
        let finite = snap.theta_deg.is_finite() && snap.obs.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Error::Restore("the options' state is not finite".into()));
        }
        snap.params
            .validate()
            .map_err(|e| Error::Restore(format!("the episode's rig: {e}")))?;
        self.params = snap.params;
        self.theta_deg = snap.theta_deg;
        self.obs = snap.obs;
        self.noise = stream(seed, NOISE_STREAM, snap.noise_word_pos);
        self.draw = stream(seed, PARAMS_STREAM, snap.draw_word_pos);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_pairs_have_mean_0_and_sd_1() {
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let n = 200_000;
        let (mut s1, mut s2, mut c) = (0.0, 0.0, 0.0);
        for _ in 0..n / 2 {
            let (a, b) = normal_pair(&mut r);
            assert!(a.is_finite() && b.is_finite());
            s1 += a + b;
            s2 += a * a + b * b;
            c += a * b;
        }
        let nf = n as f64;
        assert!((s1 / nf).abs() < 0.01, "{}", s1 / nf);
        assert!((s2 / nf - 1.0).abs() < 0.01, "{}", s2 / nf);
        assert!((c / (nf / 2.0)).abs() < 0.01);
    }

    #[test]
    fn randomize_validates_and_draws_inside() {
        let base = Params::default();
        let ok = Randomize {
            v: Some((0.5, 1.5)),
            cab_length: Some((1.5, 2.5)),
            trailer_length: Some((6.0, 10.0)),
        };
        ok.validate(&base).unwrap();
        let mut r = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let p = ok.draw(&mut r, &base);
            assert!((0.5..=1.5).contains(&p.v));
            assert!((1.5..=2.5).contains(&p.cab_length));
            assert!((6.0..=10.0).contains(&p.trailer_length));
            p.validate().unwrap();
        }
        let bad = Randomize {
            v: Some((0.5, 2.5)),
            ..Default::default()
        };
        let e = bad.validate(&base).unwrap_err().to_string();
        assert!(
            e.contains("randomize v") && e.contains("cab_length 2"),
            "{e}"
        );
        for r in [
            (0.0, 1.0),
            (2.0, 1.0),
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
        ] {
            let bad = Randomize {
                trailer_length: Some(r),
                ..Default::default()
            };
            assert!(bad.validate(&base).is_err(), "{r:?}");
        }
    }
}
