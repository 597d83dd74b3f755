//! Property tests of the dynamics and the task (proptest; fixed seed, so CI is deterministic).
//!
//! For any valid parameters (`0 < v <= cab_length`, lengths up to 50), either model, any
//! action mode, any legal starting state and any action sequence (including finite actions far
//! outside [-1, 1]):
//! - every state is finite and `alpha` stays wrapped in (-pi, pi];
//! - observations are finite and inside [-2, 2]; rewards are finite;
//! - the outcome is `Running` until the episode ends, then exactly one of the five endings,
//!   and stepping a finished episode is an error that changes nothing;
//! - the same seed gives the same trajectory, bit for bit;
//! - a snapshot restored into another episode continues identically (steps and resets);
//! - with the options on (randomised rig, observation noise, steering rate limit): the rig
//!   drawn in its ranges, the steering within the rate, the noise changing only observations.
//!
//! `dynamics::step` alone: any finite state (even far outside the workspace) and any finite
//! steering angle give a finite state with a wrapped `alpha`; inside an episode's range,
//! `step_in_range` (the batch's vectorised form) gives the same bits as `step`.

use std::f64::consts::PI;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use truck_core::control::{tracker_for, ActionMode};
use truck_core::dynamics::{
    step, step_in_range, wrap_angle, wrap_angle_near, Model, Params, State,
};
use truck_core::task::{observe, Episode, Outcome, StepResult, TaskConfig, OBS_BOUND};
use truck_core::Error;

const CASES: u32 = 256;

/// A deterministic runner: fixed RNG seed, no persistence file, `cases` cases.
fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[0x5a; 32]),
    )
}

fn in_wrap_range(a: f64) -> bool {
    a > -PI && a <= PI
}

/// Valid parameters: lengths in (0, 50], `v` a fraction of the cab length in (0, 1].
fn params() -> impl Strategy<Value = Params> {
    (1e-3f64..=50.0, 1e-3f64..=1.0, 1e-3f64..=50.0).prop_map(|(lc, f, lt)| Params {
        v: (lc * f).max(f64::MIN_POSITIVE),
        cab_length: lc,
        trailer_length: lt,
    })
}

fn model() -> impl Strategy<Value = Model> {
    prop_oneof![Just(Model::Paper), Just(Model::Kinematic)]
}

fn mode() -> impl Strategy<Value = ActionMode> {
    prop_oneof![
        Just(ActionMode::Steer),
        Just(ActionMode::Setpoint),
        Just(ActionMode::Hitch)
    ]
}

/// A legal starting state in degrees: inside the workspace, above the dock, not jackknifed.
/// Boundary values are drawn on purpose.
fn start_state() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    let x = prop_oneof![Just(-100.0), Just(100.0), Just(0.0), -100.0f64..=100.0];
    let y = prop_oneof![Just(300.0), Just(1e-9), 1e-6f64..=300.0];
    let a = prop_oneof![Just(180.0), Just(-180.0), -180.0f64..=180.0];
    let b = prop_oneof![Just(90.0), Just(-90.0), -90.0f64..=90.0];
    (x, y, a, b)
}

/// A finite action: mostly inside [-1, 1], sometimes far outside (clipped by the task).
fn action() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1.0f64..=1.0,
        1 => Just(1.0),
        1 => Just(-1.0),
        1 => -1e300f64..=1e300,
        1 => Just(f64::MAX),
        1 => Just(f64::MIN),
    ]
}

fn config() -> impl Strategy<Value = TaskConfig> {
    (params(), model(), 1u32..=400).prop_map(|(params, model, max_steps)| TaskConfig {
        params,
        model,
        max_steps,
        ..TaskConfig::default()
    })
}

fn episode(cfg: TaskConfig, mode: ActionMode) -> Episode {
    let tracker = tracker_for(mode, None).expect("the default controllers are valid");
    Episode::new(cfg, mode, tracker).expect("generated configs are valid")
}

/// Checks the invariants of one state and one observation.
fn check_state(cfg: &TaskConfig, s: &State) -> Result<(), TestCaseError> {
    prop_assert!(s.is_finite(), "non-finite state {s:?}");
    prop_assert!(in_wrap_range(s.alpha), "alpha not wrapped: {}", s.alpha);
    check_obs(cfg, s)
}

/// `Episode::reset_to` accepts alpha in [-180, 180] and keeps it as given, so a starting
/// state may hold alpha = -pi exactly (the first step wraps it to +pi).
fn check_start(cfg: &TaskConfig, s: &State) -> Result<(), TestCaseError> {
    prop_assert!(s.is_finite(), "non-finite state {s:?}");
    prop_assert!((-PI..=PI).contains(&s.alpha), "alpha {}", s.alpha);
    check_obs(cfg, s)
}

fn check_obs(cfg: &TaskConfig, s: &State) -> Result<(), TestCaseError> {
    let o = observe(cfg, s);
    prop_assert!(
        o.iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND),
        "observation {o:?} for {s:?}"
    );
    Ok(())
}

/// Runs one episode to its end (or the action list's), checking the invariants; returns the
/// step results.
fn run_checked(e: &mut Episode, actions: &[f64]) -> Result<Vec<StepResult>, TestCaseError> {
    let cfg = *e.config();
    check_start(&cfg, e.state())?;
    let mut out = Vec::new();
    for &a in actions {
        let r = e
            .step(a)
            .expect("a running episode accepts a finite action");
        prop_assert!(r.reward.is_finite(), "reward {}", r.reward);
        prop_assert!(r.theta_deg.is_finite() && r.theta_deg.abs() <= 30.0);
        check_state(&cfg, e.state())?;
        prop_assert_eq!(e.outcome(), r.outcome);
        prop_assert_eq!(e.steps() as usize, out.len() + 1);
        out.push(r);
        match r.outcome {
            Outcome::Running => prop_assert!(e.steps() < cfg.max_steps),
            Outcome::Truncated => prop_assert_eq!(e.steps(), cfg.max_steps),
            Outcome::Docked | Outcome::Missed => {
                // Judged at the interpolated crossing of the dock line.
                prop_assert_eq!(e.state().y, 0.0);
                let docked = e.state().x.abs() <= cfg.tolerance.x
                    && e.state().alpha.abs().to_degrees() <= cfg.tolerance.alpha_deg;
                prop_assert_eq!(docked, r.outcome == Outcome::Docked);
            }
            Outcome::Jackknifed => {
                prop_assert!(e.state().beta.abs().to_degrees() > cfg.jackknife_deg)
            }
            Outcome::OutOfBounds => prop_assert!(
                e.state().x.abs() > cfg.x_limit || e.state().y > cfg.y_max,
                "{:?}",
                e.state()
            ),
        }
        prop_assert_eq!(r.terminated(), r.outcome.is_terminal());
        prop_assert_eq!(r.truncated(), r.outcome == Outcome::Truncated);
        if r.outcome.is_done() {
            // A finished episode refuses to step and is unchanged by the attempt.
            let before = (*e.state(), e.steps(), e.outcome());
            prop_assert!(matches!(e.step(0.0), Err(Error::EpisodeState(_))));
            prop_assert_eq!((*e.state(), e.steps(), e.outcome()), before);
            break;
        }
    }
    Ok(out)
}

#[test]
fn episodes_stay_finite_wrapped_and_end_once() {
    let strategy = (
        config(),
        mode(),
        start_state(),
        prop::collection::vec(action(), 1..400),
    );
    runner(CASES)
        .run(&strategy, |(cfg, mode, (x, y, a, b), actions)| {
            let mut e = episode(cfg, mode);
            e.reset_to(x, y, a, b).expect("generated states are legal");
            let results = run_checked(&mut e, &actions)?;
            // Ran out of actions or ended: nothing in between.
            prop_assert!(results.len() == actions.len() || e.outcome().is_done());
            Ok(())
        })
        .unwrap();
}

#[test]
fn random_resets_stay_finite_and_in_the_box() {
    let strategy = (
        config(),
        mode(),
        any::<u64>(),
        prop::collection::vec(action(), 1..64),
    );
    runner(CASES)
        .run(&strategy, |(cfg, mode, seed, actions)| {
            let mut e = episode(cfg, mode);
            e.seed(seed);
            for _ in 0..4 {
                let s = e.reset_random();
                let [x, y, a, b] = s.to_degrees();
                let r = cfg.reset;
                prop_assert!(r.x.0 <= x && x <= r.x.1);
                prop_assert!(r.y.0 <= y && y <= r.y.1);
                prop_assert!(r.alpha_deg.0 - 1e-9 <= a && a <= r.alpha_deg.1 + 1e-9);
                prop_assert!(r.beta_deg.0 - 1e-9 <= b && b <= r.beta_deg.1 + 1e-9);
                run_checked(&mut e, &actions)?;
            }
            Ok(())
        })
        .unwrap();
}

/// Runs `resets` episodes from `reset_random`, cycling through `actions`, and records every
/// state and step result.
fn trajectory(e: &mut Episode, resets: usize, actions: &[f64]) -> Vec<(State, Option<StepResult>)> {
    let mut out = Vec::new();
    let mut k = 0;
    for _ in 0..resets {
        out.push((e.reset_random(), None));
        while !e.outcome().is_done() {
            let r = e.step(actions[k % actions.len()]).unwrap();
            k += 1;
            out.push((*e.state(), Some(r)));
        }
    }
    out
}

#[test]
fn same_seed_same_trajectory() {
    let strategy = (
        config(),
        mode(),
        any::<u64>(),
        prop::collection::vec(action(), 1..32),
    );
    runner(64)
        .run(&strategy, |(cfg, mode, seed, actions)| {
            let cfg = TaskConfig {
                max_steps: cfg.max_steps.min(150),
                ..cfg
            };
            let mut a = episode(cfg, mode);
            let mut b = episode(cfg, mode);
            a.seed(seed);
            b.seed(seed);
            let ta = trajectory(&mut a, 3, &actions);
            let tb = trajectory(&mut b, 3, &actions);
            // Bit for bit: compare the raw bits so that -0.0 vs 0.0 would also show.
            prop_assert_eq!(ta.len(), tb.len());
            for ((sa, ra), (sb, rb)) in ta.iter().zip(&tb) {
                let bits = |s: &State| s.to_degrees().map(f64::to_bits);
                prop_assert_eq!(bits(sa), bits(sb));
                prop_assert_eq!(
                    ra.map(|r| (r.reward.to_bits(), r.outcome)),
                    rb.map(|r| (r.reward.to_bits(), r.outcome))
                );
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn snapshot_restore_continues_identically() {
    let strategy = (
        config(),
        mode(),
        any::<u64>(),
        any::<u64>(),
        0usize..120,
        prop::collection::vec(action(), 1..32),
    );
    runner(64)
        .run(&strategy, |(cfg, mode, seed, other_seed, k, actions)| {
            let cfg = TaskConfig {
                max_steps: cfg.max_steps.min(150),
                ..cfg
            };
            let mut a = episode(cfg, mode);
            a.seed(seed);
            a.set_record_path(true);
            a.reset_random();
            // Advance k steps (resetting whenever an episode ends), then snapshot.
            for i in 0..k {
                if a.outcome().is_done() {
                    a.reset_random();
                }
                a.step(actions[i % actions.len()]).unwrap();
            }
            let snap = a.snapshot();
            let mut b = episode(cfg, mode);
            b.seed(other_seed);
            b.set_record_path(true);
            b.reset_random();
            b.restore(&snap).unwrap();
            prop_assert_eq!(b.snapshot(), snap);
            prop_assert_eq!(b.path(), a.path());
            for i in 0..200 {
                if a.outcome().is_done() {
                    prop_assert!(b.outcome().is_done());
                    prop_assert_eq!(a.reset_random(), b.reset_random());
                }
                let act = actions[(i * 7) % actions.len()];
                prop_assert_eq!(a.step(act).unwrap(), b.step(act).unwrap());
                prop_assert_eq!(a.state(), b.state());
                prop_assert_eq!(a.steps(), b.steps());
            }
            prop_assert_eq!(a.snapshot(), b.snapshot());
            Ok(())
        })
        .unwrap();
}

/// Any finite number, with the extremes and the interesting points over-represented.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e3f64..1e3,
        2 => prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        1 => Just(f64::MAX),
        1 => Just(f64::MIN),
        1 => Just(PI),
        1 => Just(-PI),
        1 => Just(f64::from_bits(PI.to_bits() + 1)), // just above pi
        1 => Just(f64::from_bits((-PI).to_bits() + 1)), // just below -pi
    ]
}

#[test]
fn raw_step_of_any_finite_state_is_finite_and_wrapped() {
    let strategy = (
        params(),
        model(),
        finite(),
        finite(),
        finite(),
        finite(),
        finite(),
    );
    runner(256)
        .run(&strategy, |(p, m, x, y, alpha, beta, theta)| {
            // Positions near f64::MAX can overflow by one step's travel (<= v <= 50): keep
            // them one step away from it, the only way `step` can leave the finite numbers.
            let pos = |v: f64| v.clamp(-1e300, 1e300);
            let s = State {
                x: pos(x),
                y: pos(y),
                alpha,
                beta: pos(beta),
            };
            let n = step(m, &p, &s, theta);
            prop_assert!(n.is_finite(), "{s:?} theta {theta} -> {n:?}");
            prop_assert!(in_wrap_range(n.alpha), "{}", n.alpha);
            Ok(())
        })
        .unwrap();
}

#[test]
fn wrap_angle_is_in_range_and_preserves_the_angle() {
    runner(256)
        .run(&finite(), |a| {
            let w = wrap_angle(a);
            prop_assert!(in_wrap_range(w), "wrap_angle({a}) = {w}");
            if in_wrap_range(a) {
                prop_assert_eq!(w, a);
            }
            if a.abs() < 1e6 {
                // The same direction (up to the rounding of a multiple of 2 pi).
                let tol = 1e-9 * a.abs().max(1.0);
                prop_assert!((w.sin() - a.sin()).abs() < tol, "{a} -> {w}");
                prop_assert!((w.cos() - a.cos()).abs() < tol, "{a} -> {w}");
            }
            // Idempotent.
            prop_assert_eq!(wrap_angle(w), w);
            Ok(())
        })
        .unwrap();
}

#[test]
fn invalid_params_are_rejected_never_stepped() {
    let bad = prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        -1e308f64..=0.0,
    ];
    runner(128)
        .run(&(params(), bad, 0usize..3), |(p, v, field)| {
            let mut q = p;
            match field {
                0 => q.v = v,
                1 => q.cab_length = v,
                _ => q.trailer_length = v,
            }
            let cfg = TaskConfig {
                params: q,
                ..TaskConfig::default()
            };
            let err = Episode::new(cfg, ActionMode::Steer, None).unwrap_err();
            prop_assert!(
                matches!(err, Error::InvalidParam { .. }),
                "{err:?} for {q:?}"
            );
            Ok(())
        })
        .unwrap();
    // v > cab_length is rejected too.
    runner(64)
        .run(&params(), |p| {
            let q = Params {
                v: p.cab_length * 1.5,
                ..p
            };
            prop_assert!(q.validate().is_err());
            Ok(())
        })
        .unwrap();
}

#[test]
fn step_in_range_is_step_bit_for_bit_on_episode_states() {
    let state = (
        -1e4f64..1e4,
        -1e4f64..1e4,
        -PI..=PI,
        -3.5f64..3.5,
        -PI / 6.0..=PI / 6.0,
    );
    runner(4096)
        .run(&(params(), model(), state), |(p, m, (x, y, a, b, th))| {
            let s = State {
                x,
                y,
                alpha: wrap_angle(a),
                beta: b,
            };
            let want = step(m, &p, &s, th);
            let bits = |s: State| [s.x, s.y, s.alpha, s.beta].map(f64::to_bits);
            let got = step_in_range::<false>(m, &p, &s, th);
            prop_assert_eq!(bits(got), bits(want), "{:?} theta {}", s, th);
            if p.small_asin() {
                let got = step_in_range::<true>(m, &p, &s, th);
                prop_assert_eq!(bits(got), bits(want), "small asin: {:?} {:?}", p, s);
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn wrap_angle_near_is_wrap_angle_bit_for_bit_inside_two_pi() {
    use std::f64::consts::TAU;
    let mut edges = vec![];
    for c in [-PI, PI, -TAU, TAU, 1.5 * PI, -1.5 * PI] {
        let (mut lo, mut hi) = (c, c);
        for _ in 0..8 {
            edges.extend([lo, hi]);
            // f64::next_down / next_up need Rust 1.86; these are finite and nonzero.
            lo = f64::from_bits(if lo > 0.0 {
                lo.to_bits() - 1
            } else {
                lo.to_bits() + 1
            });
            hi = f64::from_bits(if hi > 0.0 {
                hi.to_bits() + 1
            } else {
                hi.to_bits() - 1
            });
        }
    }
    for a in edges.into_iter().filter(|a| a.abs() < TAU) {
        assert_eq!(
            wrap_angle_near(a).to_bits(),
            wrap_angle(a).to_bits(),
            "{a:e}"
        );
    }
    runner(4096)
        .run(&(-TAU..TAU), |a| {
            prop_assume!(a.abs() < TAU);
            prop_assert_eq!(wrap_angle_near(a).to_bits(), wrap_angle(a).to_bits());
            Ok(())
        })
        .unwrap();
}

/// A configuration with the options on: a randomised rig keeping `v <= cab_length` for every
/// draw, observation noise, a steering rate limit.
fn options_config() -> impl Strategy<Value = TaskConfig> {
    (
        config(),
        (1e-3f64..=50.0, 1.0f64..=3.0, 1e-3f64..=1.0, 1e-3f64..=1.0),
        (1e-3f64..=50.0, 1.0f64..=3.0),
        prop::array::uniform4(0.0f64..=20.0),
        prop::option::of(1e-3f64..=60.0),
    )
        .prop_map(
            |(cfg, (cab_lo, cab_f, v_f, v_g), (t_lo, t_f), noise, rate)| {
                let v_hi = cab_lo * v_f;
                TaskConfig {
                    randomize: truck_core::task::Randomize {
                        v: Some(((v_hi * v_g).max(1e-300), v_hi.max(1e-300))),
                        cab_length: Some((cab_lo, cab_lo * cab_f)),
                        trailer_length: Some((t_lo, t_lo * t_f)),
                    },
                    obs_noise: noise,
                    steer_rate_deg: rate,
                    ..cfg
                }
            },
        )
}

/// With the options on: the rig drawn inside its ranges and valid, the applied steering
/// within the rate of the previous step's, observations finite and inside [-2, 2], and the
/// same trajectory (states, rewards, outcomes) as without the noise.
#[test]
fn options_keep_their_invariants() {
    let strategy = (
        options_config(),
        mode(),
        any::<u64>(),
        prop::collection::vec(action(), 1..200),
    );
    runner(CASES)
        .run(&strategy, |(cfg, mode, seed, actions)| {
            let mut e = episode(cfg, mode);
            let quiet = TaskConfig {
                obs_noise: [0.0; 4],
                ..cfg
            };
            let mut q = episode(quiet, mode);
            e.seed(seed);
            q.seed(seed);
            for _ in 0..3 {
                prop_assert_eq!(e.reset_random(), q.reset_random());
                let p = *e.params();
                prop_assert_eq!(p, *q.params());
                let r = cfg.randomize;
                for (v, range) in [
                    (p.v, r.v),
                    (p.cab_length, r.cab_length),
                    (p.trailer_length, r.trailer_length),
                ] {
                    let (lo, hi) = range.unwrap();
                    prop_assert!(lo <= v && v <= hi, "{v} not in [{lo}, {hi}]");
                }
                prop_assert!(p.validate().is_ok(), "{p:?}");
                let mut prev = 0.0f64;
                for &a in &actions {
                    let got = e.step(a).unwrap();
                    prop_assert_eq!(got, q.step(a).unwrap());
                    prop_assert_eq!(e.state(), q.state());
                    let o = e.obs();
                    prop_assert!(o.iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
                    if let Some(rate) = cfg.steer_rate_deg {
                        prop_assert!((got.theta_deg - prev).abs() <= rate * (1.0 + 1e-12));
                    }
                    prev = got.theta_deg;
                    if got.outcome.is_done() {
                        break;
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}
