//! One rig under one action mode: [`Episode`], stepped and reset one call at a time.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

use super::step::{action_to_deg, sample_state};
use super::{
    potential, terminal_bonus, Extras, ExtrasSnapshot, Outcome, ResetRange, StepResult, TaskConfig,
    OBS_DIM,
};
use crate::control::{check_tracker, ActionMode, SetpointTracker};
use crate::dynamics::Params;
use crate::dynamics::State;
use crate::error::{Error, Result};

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
    /// The options' state: the episode's rig, the last steering angle, the last
    /// observation, the noise and parameter generators' positions.
    pub extras: ExtrasSnapshot,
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
    extras: Extras,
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
            extras: Extras::new(&cfg, 0),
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
    /// The rig of the current episode (drawn at its reset when `cfg.randomize` is on).
    pub fn params(&self) -> &Params {
        &self.extras.params
    }
    /// The observation last returned (by a reset or a step; noisy with `cfg.obs_noise`).
    pub fn obs(&self) -> [f32; OBS_DIM] {
        self.extras.obs
    }
    /// The steering angle applied in the last step, degrees (0 after a reset).
    pub fn last_theta_deg(&self) -> f64 {
        self.extras.theta_deg
    }

    /// Keep the rear's path (for rendering). Off by default: it costs an allocation per step.
    pub fn set_record_path(&mut self, on: bool) {
        self.record_path = on;
        if !on {
            self.path.clear();
        }
    }

    /// Reseeds the reset RNG (and, on their own streams, the noise and rig generators).
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.extras.seed(seed);
    }

    fn begin(&mut self, s: State) {
        self.state = s;
        self.steps = 0;
        self.outcome = Outcome::Running;
        self.started = true;
        self.extras.begin(&self.cfg, &s);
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

    /// Starts an episode from a state drawn from `range` instead of the configured box (for
    /// this episode only), validated as the configured one is.
    pub fn reset_random_in(&mut self, range: &ResetRange) -> Result<State> {
        self.cfg.validate_start(range)?;
        let s = sample_state(&mut self.rng, range);
        self.begin(s);
        Ok(s)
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
        let before = self.state;
        let (next, mut outcome, theta_deg) = self.extras.advance(
            &self.cfg,
            self.mode,
            self.tracker.as_deref(),
            &before,
            action_deg,
        );
        self.steps += 1;
        if outcome == Outcome::Running && self.steps >= self.cfg.max_steps {
            outcome = Outcome::Truncated;
        }
        let reward = potential(&next) - potential(&before) + terminal_bonus(outcome);
        self.state = next;
        self.outcome = outcome;
        self.extras.observe_store(&self.cfg, &next);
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
            extras: self.extras.snapshot(),
        }
    }

    /// Restores a snapshot; on error (a rig or state that is not valid) nothing changes.
    pub fn restore(&mut self, snap: &Snapshot) -> Result<()> {
        let mut extras = self.extras.clone();
        extras.restore(&snap.extras, snap.rng_seed)?;
        self.extras = extras;
        self.state = snap.state;
        self.steps = snap.steps;
        self.outcome = snap.outcome;
        self.started = snap.started;
        self.rng = ChaCha8Rng::from_seed(snap.rng_seed);
        self.rng.set_word_pos(snap.rng_word_pos);
        self.path = snap.path.clone();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{observe, reward, Tolerance};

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
        f.restore(&snap).unwrap();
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

    fn with(cfg: TaskConfig) -> Episode {
        Episode::new(cfg, ActionMode::Steer, None).unwrap()
    }

    #[test]
    fn noise_keeps_the_start_states_and_the_true_state() {
        let noisy = TaskConfig {
            obs_noise: [5.0, 5.0, 5.0, 5.0],
            ..TaskConfig::default()
        };
        let (mut a, mut b) = (with(TaskConfig::default()), with(noisy));
        a.seed(11);
        b.seed(11);
        let mut diffs = 0;
        for _ in 0..20 {
            assert_eq!(a.reset_random(), b.reset_random());
            if a.obs() != b.obs() {
                diffs += 1;
            }
            for k in 0..5 {
                let act = (k as f64 * 0.3).sin();
                assert_eq!(a.step(act).unwrap(), b.step(act).unwrap());
                assert_eq!(a.state(), b.state());
            }
        }
        assert_eq!(diffs, 20);
        assert_eq!(a.obs(), observe(a.config(), a.state()));
    }

    #[test]
    fn steer_rate_limits_the_applied_angle() {
        let cfg = TaskConfig {
            steer_rate_deg: Some(3.0),
            ..TaskConfig::default()
        };
        let mut e = with(cfg);
        e.reset_to(0.0, 150.0, 0.0, 0.0).unwrap();
        let mut prev = 0.0f64;
        for k in 0..60 {
            let act = if (k / 7) % 2 == 0 { 1.0 } else { -1.0 };
            let r = e.step(act).unwrap();
            assert!(
                (r.theta_deg - prev).abs() <= 3.0 + 1e-12,
                "{k}: {}",
                r.theta_deg
            );
            assert_eq!(e.last_theta_deg(), r.theta_deg);
            prev = r.theta_deg;
            if r.outcome.is_done() {
                break;
            }
        }
        // Every episode starts from 0.
        e.reset_to(0.0, 150.0, 0.0, 0.0).unwrap();
        assert_eq!(e.last_theta_deg(), 0.0);
        assert_eq!(e.step(-1.0).unwrap().theta_deg, -3.0);
    }

    #[test]
    fn randomised_rig_is_drawn_and_used() {
        let cfg = TaskConfig {
            randomize: crate::task::Randomize {
                v: None,
                cab_length: Some((1.5, 2.5)),
                trailer_length: Some((5.0, 11.0)),
            },
            ..TaskConfig::default()
        };
        let mut e = with(cfg);
        e.seed(4);
        let mut plain = with(TaskConfig::default());
        plain.seed(4);
        let mut seen = Vec::new();
        for _ in 0..5 {
            let s = e.reset_random();
            assert_eq!(s, plain.reset_random(), "the start states do not change");
            let p = *e.params();
            assert!(
                (1.5..=2.5).contains(&p.cab_length) && (5.0..=11.0).contains(&p.trailer_length)
            );
            assert_eq!(p.v, 1.0);
            seen.push(p);
            // The same start under a fixed rig of the drawn values: the same trajectory.
            let mut f = with(TaskConfig {
                params: p,
                ..TaskConfig::default()
            });
            let [x, y, a, b] = s.to_degrees();
            f.reset_to(x, y, a, b).unwrap();
            for k in 0..40 {
                let act = (k as f64 * 0.21).cos();
                let r = e.step(act).unwrap();
                assert_eq!(r, f.step(act).unwrap());
                if r.outcome.is_done() {
                    break;
                }
            }
        }
        assert!(seen.windows(2).all(|w| w[0] != w[1]));
        let bad = TaskConfig {
            randomize: crate::task::Randomize {
                v: Some((0.5, 3.0)),
                ..Default::default()
            },
            ..TaskConfig::default()
        };
        assert!(Episode::new(bad, ActionMode::Steer, None).is_err());
    }

    #[test]
    fn options_are_validated() {
        for cfg in [
            TaskConfig {
                obs_noise: [0.0, -1.0, 0.0, 0.0],
                ..TaskConfig::default()
            },
            TaskConfig {
                obs_noise: [f64::NAN, 0.0, 0.0, 0.0],
                ..TaskConfig::default()
            },
            TaskConfig {
                steer_rate_deg: Some(0.0),
                ..TaskConfig::default()
            },
            TaskConfig {
                steer_rate_deg: Some(f64::INFINITY),
                ..TaskConfig::default()
            },
        ] {
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains("obs_noise") || e.contains("steer_rate"), "{e}");
        }
        let mut e = episode(ActionMode::Steer);
        let hard = crate::task::ResetRange::HARD;
        e.reset_random_in(&hard).unwrap();
        let bad = crate::task::ResetRange {
            y: (-5.0, 10.0),
            ..hard
        };
        assert!(e
            .reset_random_in(&bad)
            .unwrap_err()
            .to_string()
            .contains("start y"));
    }
}
