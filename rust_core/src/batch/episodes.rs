//! Whole episodes of a Rust-side policy over the batch core, without returning to the caller
//! between steps: what `truck_env.benchmark`'s per-step vector runner does, step for step,
//! in one call ([`run_episodes`]).
//!
//! Every case starts one episode of a [`Batch`] in `NextStep` mode (`reset_to` the case);
//! each step the policy acts on every running env's observation (an env whose episode ended
//! gets the action 0, as the Python runner gives it, and its later steps are ignored), the
//! batch steps (its vectorised kernel and threads), and each running env's rear path grows by
//! `sqrt(dx^2 + dy^2)` of its step ([`step_length`]). An episode's record is taken at the step it ends. When a
//! quarter of the batch has ended, the ended envs are dropped from it ([`Batch::retain`]),
//! which changes no running env's arithmetic: the records are those of the per-step runner,
//! bit for bit.

use std::sync::Arc;

use rayon::prelude::*;

use super::tuner::Tuner;
use super::{Autoreset, Batch, Outputs};
use crate::control::{ActionMode, SetpointTracker};
use crate::error::{Error, Result};
use crate::task::{Outcome, TaskConfig, OBS_DIM};

/// One episode's record, as `truck_env.benchmark.runner` builds it.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRecord {
    /// How it ended (never `Running`).
    pub outcome: Outcome,
    /// Its length in steps.
    pub steps: u32,
    /// The state it ended in, `(x, y, alpha_deg, beta_deg)` (for docked and missed: the
    /// dock-line crossing).
    pub final_deg: [f64; 4],
    /// The sum over its steps of the rear's step distance, [`step_length`], in step order.
    pub path_length: f64,
    /// With `record_paths`: the rear's positions `(x, y)`, the start and then one per step
    /// (`steps + 1` points); empty otherwise.
    pub path: Vec<(f64, f64)>,
}

/// The rear's distance over one step, `sqrt(dx * dx + dy * dy)`: no overflow or underflow
/// is possible at step sizes, and it is the one expression every runner computes alike
/// (numpy's and Python's floats round each operation as Rust does, with no fused
/// multiply-add), so the path lengths agree bit for bit; libm's `hypot` cost a twentieth of
/// a fused evaluation.
#[inline(always)]
pub fn step_length(dx: f64, dy: f64) -> f64 {
    (dx * dx + dy * dy).sqrt()
}

/// Envs per rayon task when the policy's actions are computed on threads.
const ACT_CHUNK: usize = 512;

/// The fewest cases per independent batch when [`run_episodes_seeded`] splits its cases
/// across threads.
const SPLIT_MIN: usize = 256;

/// Runs one episode from every case (`cases_deg` row-major `(n, 4)`, `(x, y, alpha_deg,
/// beta_deg)`, each validated as `Batch::reset_to` does) under `cfg`, action mode `mode`
/// and its inner loop `tracker`, `policy` mapping an observation to a normalised action.
/// Returns the records in case order. With several rayon threads, at least
/// `parallel_threshold` cases and at least twice `min(parallel_threshold, 256)` (so from 1024
/// cases by default), the cases run as independent serial batches side by side on the threads; otherwise one batch, whose step and actions may run on the threads
/// above `parallel_threshold` envs (each auto-tuned against serial work, as `Batch` does: on
/// a busy 2-core machine threads often lose). The results do not depend on any of it.
///
/// Errors (typed, nothing run): no cases, a length that is not a multiple of 4, a case
/// outside the workspace, a mode without its inner loop, a non-finite action from `policy`.
pub fn run_episodes<P>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    policy: P,
    cases_deg: &[f64],
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    P: Fn(&[f32; OBS_DIM]) -> f64 + Sync,
{
    run_episodes_seeded(
        cfg,
        mode,
        tracker,
        policy,
        cases_deg,
        None,
        record_paths,
        parallel_threshold,
    )
}

/// [`run_episodes`] with case `i`'s env seeded with `seeds[i]` (as `Batch::seed`) before its
/// reset: what the options' generators draw (observation noise, a randomised rig) then
/// depends only on the case's seed, never on the batch, its order or its threads. `None`:
/// every env seeded with 0, as `Batch::new` leaves them.
///
/// Errors as `run_episodes`, and `seeds` of another length than the cases.
#[allow(clippy::too_many_arguments)]
pub fn run_episodes_seeded<P>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    policy: P,
    cases_deg: &[f64],
    seeds: Option<&[u64]>,
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    P: Fn(&[f32; OBS_DIM]) -> f64 + Sync,
{
    let per_env = |obs: &[f32], live: &[bool], actions: &mut [f64]| {
        for ((a, o), &l) in actions.iter_mut().zip(obs.chunks_exact(OBS_DIM)).zip(live) {
            *a = if l {
                policy(&[o[0], o[1], o[2], o[3]])
            } else {
                0.0
            };
        }
    };
    run_episodes_blocks(
        cfg,
        mode,
        tracker,
        per_env,
        cases_deg,
        seeds,
        record_paths,
        parallel_threshold,
    )
}

/// [`run_episodes_seeded`] with a stateless **block** policy: `policy(obs, live, actions)`
/// gets the observations of consecutive batch slots (`OBS_DIM` values each), which of them
/// still run, and writes one action per slot (0 for an ended one, as the per-step runner
/// gives it). It may be called on any split of the slots, on several threads, so a slot's
/// action must depend on its observation only: then the records are those of the per-env
/// policy that computes the same, bit for bit. For policies that are cheaper a block at a
/// time (the fuzzy cascade evaluates FLC_T over the block, then FLC_C: two short
/// dependency chains per slot instead of one long one).
#[allow(clippy::too_many_arguments)]
pub fn run_episodes_blocks<B>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    policy: B,
    cases_deg: &[f64],
    seeds: Option<&[u64]>,
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    B: Fn(&[f32], &[bool], &mut [f64]) + Sync,
{
    try_run_episodes_blocks(
        cfg,
        mode,
        tracker,
        |o: &[f32], l: &[bool], a: &mut [f64]| {
            policy(o, l, a);
            Ok(())
        },
        cases_deg,
        seeds,
        record_paths,
        parallel_threshold,
    )
}

/// [`run_episodes_blocks`] with a block policy that may fail (an ONNX graph's run): its
/// error ends the run (the first one, on threads) and is returned.
#[allow(clippy::too_many_arguments)]
pub fn try_run_episodes_blocks<B>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    policy: B,
    cases_deg: &[f64],
    seeds: Option<&[u64]>,
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    B: Fn(&[f32], &[bool], &mut [f64]) -> Result<()> + Sync,
{
    // Many cases on several threads: independent batches of consecutive cases, one serial
    // run each, side by side. An env's arithmetic does not depend on its batch (the SIMD
    // lanes are independent, `Batch::retain` changes no running env), and each case keeps its
    // own seed, so the records are those of one batch, bit for bit; there is no fork-join per
    // step (which on 2 cores gained a fifth where this gains about half).
    let workers = rayon::current_num_threads();
    let n = cases_deg.len() / 4;
    // Only when the cases are at least the threshold (`usize::MAX`: never), in parts of at
    // least SPLIT_MIN cases (or the threshold, if lower), which keep the SIMD kernel busy.
    let part_min = parallel_threshold.clamp(1, SPLIT_MIN);
    if workers > 1
        && cases_deg.len().is_multiple_of(4)
        && n >= parallel_threshold
        && n >= 2 * part_min
    {
        if let Some(s) = seeds {
            super::check_len("seeds", s.len(), n)?;
        }
        let chunks = (4 * workers).min(n / part_min).max(2);
        let per = n.div_ceil(chunks);
        let parts: Vec<Result<Vec<EpisodeRecord>>> = cases_deg
            .par_chunks(4 * per)
            .enumerate()
            .map(|(c, part)| {
                let part_seeds = seeds.map(|s| &s[c * per..c * per + part.len() / 4]);
                run_one_batch(
                    cfg,
                    mode,
                    tracker.clone(),
                    &policy,
                    part,
                    part_seeds,
                    record_paths,
                    usize::MAX,
                )
            })
            .collect();
        let mut records = Vec::with_capacity(n);
        for part in parts {
            records.extend(part?);
        }
        return Ok(records);
    }
    run_one_batch(
        cfg,
        mode,
        tracker,
        &policy,
        cases_deg,
        seeds,
        record_paths,
        parallel_threshold,
    )
}

/// [`run_episodes_blocks`] over one batch (its step and the policy's actions on threads
/// above `parallel_threshold`).
#[allow(clippy::too_many_arguments)]
fn run_one_batch<B>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    policy: &B,
    cases_deg: &[f64],
    seeds: Option<&[u64]>,
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    B: Fn(&[f32], &[bool], &mut [f64]) -> Result<()> + Sync,
{
    let mut act_tuner = Tuner::default();
    let threads = rayon::current_num_threads() > 1;
    let act_block = |obs: &[f32], live: &[bool], actions: &mut [f64]| -> Result<()> {
        let m = actions.len();
        let act = |(a, (o, l)): (&mut [f64], (&[f32], &[bool]))| policy(o, l, a);
        if m >= parallel_threshold && m >= 2 * ACT_CHUNK && threads {
            // Threaded or serial as the tuner finds faster (the batch's step has its own).
            let (par, probe) = act_tuner.choose();
            let t0 = probe.then(std::time::Instant::now);
            if par {
                actions
                    .par_chunks_mut(ACT_CHUNK)
                    .zip(
                        obs.par_chunks(OBS_DIM * ACT_CHUNK)
                            .zip(live.par_chunks(ACT_CHUNK)),
                    )
                    .try_for_each(act)?;
            } else {
                act((actions, (obs, live)))?;
            }
            let ns = t0.map_or(0, |t| t.elapsed().as_nanos() as u64);
            act_tuner.record(par, probe, ns);
        } else {
            act((actions, (obs, live)))?;
        }
        Ok(())
    };
    run_episodes_with(
        cfg,
        mode,
        tracker,
        act_block,
        cases_deg,
        seeds,
        record_paths,
        parallel_threshold,
    )
}

/// The loop of [`run_episodes_seeded`] with a block policy: each step, `act(obs, live,
/// actions)` gets the observations of the batch's `m` slots (`m * OBS_DIM` values), which of
/// them still run, and writes the `m` actions (an ended slot's action is ignored; give 0, as
/// the per-step runner does). For stateful policies that act on the running envs together
/// (the planner's follower); an error it returns ends the run.
#[allow(clippy::too_many_arguments)]
pub fn run_episodes_with<A>(
    cfg: TaskConfig,
    mode: ActionMode,
    tracker: Option<Arc<dyn SetpointTracker>>,
    mut act: A,
    cases_deg: &[f64],
    seeds: Option<&[u64]>,
    record_paths: bool,
    parallel_threshold: usize,
) -> Result<Vec<EpisodeRecord>>
where
    A: FnMut(&[f32], &[bool], &mut [f64]) -> Result<()>,
{
    if !cases_deg.len().is_multiple_of(4) {
        return Err(Error::InvalidParam {
            field: "cases",
            value: cases_deg.len() as f64,
            allowed: "a length that is a multiple of 4 (rows of x, y, alpha, beta)".into(),
        });
    }
    let n = cases_deg.len() / 4;
    let mut batch = Batch::new(cfg, n, mode, Autoreset::NextStep, tracker)?;
    batch.set_parallel_threshold(parallel_threshold);
    if let Some(seeds) = seeds {
        batch.seed(seeds)?;
    }
    batch.reset_to(cases_deg)?;

    let mut obs = vec![0.0f32; OBS_DIM * n];
    let mut state = vec![0.0f64; 4 * n];
    let mut steps = vec![0i64; n];
    let mut rewards = vec![0.0f64; n];
    let mut terminated = vec![false; n];
    let mut truncated = vec![false; n];
    let mut codes = vec![0u8; n];
    let mut actions = vec![0.0f64; n];
    batch.write_obs(&mut obs, Some(&mut state), None)?;

    // Per batch slot: the case it runs, whether it is still running, where the rear was,
    // the path so far.
    let mut ids: Vec<usize> = (0..n).collect();
    let mut live = vec![true; n];
    let mut px: Vec<f64> = state.chunks_exact(4).map(|r| r[0]).collect();
    let mut py: Vec<f64> = state.chunks_exact(4).map(|r| r[1]).collect();
    let mut length = vec![0.0f64; n];
    let mut paths: Vec<Vec<(f64, f64)>> = if record_paths {
        px.iter().zip(&py).map(|(&x, &y)| vec![(x, y)]).collect()
    } else {
        Vec::new()
    };
    let mut records: Vec<Option<EpisodeRecord>> = vec![None; n];
    let mut n_live = n;

    while n_live > 0 {
        let m = batch.len();
        act(&obs[..OBS_DIM * m], &live[..m], &mut actions[..m])?;
        batch.step(
            &actions[..m],
            Outputs {
                obs: &mut obs[..OBS_DIM * m],
                rewards: &mut rewards[..m],
                terminated: &mut terminated[..m],
                truncated: &mut truncated[..m],
                outcomes: &mut codes[..m],
                state_deg: Some(&mut state[..4 * m]),
                steps: Some(&mut steps[..m]),
                final_obs: None,
                final_state_deg: None,
                final_steps: None,
            },
        )?;
        let mut dead = 0usize;
        for k in 0..m {
            if !live[k] {
                dead += 1;
                continue;
            }
            let (nx, ny) = (state[4 * k], state[4 * k + 1]);
            length[k] += step_length(nx - px[k], ny - py[k]);
            px[k] = nx;
            py[k] = ny;
            if record_paths {
                paths[k].push((nx, ny));
            }
            if terminated[k] || truncated[k] {
                records[ids[k]] = Some(EpisodeRecord {
                    outcome: Outcome::from_code(codes[k]).unwrap_or(Outcome::Running),
                    steps: steps[k] as u32,
                    final_deg: [
                        state[4 * k],
                        state[4 * k + 1],
                        state[4 * k + 2],
                        state[4 * k + 3],
                    ],
                    path_length: length[k],
                    path: if record_paths {
                        std::mem::take(&mut paths[k])
                    } else {
                        Vec::new()
                    },
                });
                live[k] = false;
                n_live -= 1;
                dead += 1;
            }
        }
        if n_live > 0 && 4 * dead >= m {
            // Drop the ended envs: every per-slot vector keeps the running ones, in order.
            let keep = live[..m].to_vec();
            batch.retain(&keep);
            let mut j = 0;
            for k in 0..m {
                if keep[k] {
                    obs.copy_within(OBS_DIM * k..OBS_DIM * (k + 1), OBS_DIM * j);
                    ids[j] = ids[k];
                    px[j] = px[k];
                    py[j] = py[k];
                    length[j] = length[k];
                    if record_paths {
                        paths.swap(j, k);
                    }
                    live[j] = true;
                    j += 1;
                }
            }
            debug_assert_eq!(j, n_live);
        }
    }
    Ok(records.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{tracker_for, FlcT, FuzzyObsPolicy, PolicyOutput};
    use crate::task::observe;

    /// The per-step runner, as `truck_env.benchmark.runner._run_vector` does it: every env
    /// stepped until all have ended, nothing dropped.
    fn per_step(
        cfg: TaskConfig,
        mode: ActionMode,
        policy: &FuzzyObsPolicy,
        out: PolicyOutput,
        cases: &[f64],
    ) -> Vec<EpisodeRecord> {
        let n = cases.len() / 4;
        let mut b = Batch::new(
            cfg,
            n,
            mode,
            Autoreset::NextStep,
            tracker_for(mode, None).unwrap(),
        )
        .unwrap();
        b.reset_to(cases).unwrap();
        let mut obs = vec![0.0f32; 4 * n];
        let mut st = vec![0.0; 4 * n];
        b.write_obs(&mut obs, Some(&mut st), None).unwrap();
        let mut recs: Vec<Option<EpisodeRecord>> = vec![None; n];
        let mut len = vec![0.0; n];
        let mut paths: Vec<Vec<(f64, f64)>> =
            (0..n).map(|i| vec![(st[4 * i], st[4 * i + 1])]).collect();
        let (mut rw, mut te, mut tr, mut co, mut sp) = (
            vec![0.0; n],
            vec![false; n],
            vec![false; n],
            vec![0u8; n],
            vec![0i64; n],
        );
        while recs.iter().any(Option::is_none) {
            let acts: Vec<f64> = (0..n)
                .map(|i| match recs[i] {
                    None => policy.act(
                        &[obs[4 * i], obs[4 * i + 1], obs[4 * i + 2], obs[4 * i + 3]],
                        out,
                    ) as f64,
                    Some(_) => 0.0,
                })
                .collect();
            let prev = st.clone();
            b.step(
                &acts,
                Outputs {
                    obs: &mut obs,
                    rewards: &mut rw,
                    terminated: &mut te,
                    truncated: &mut tr,
                    outcomes: &mut co,
                    state_deg: Some(&mut st),
                    steps: Some(&mut sp),
                    final_obs: None,
                    final_state_deg: None,
                    final_steps: None,
                },
            )
            .unwrap();
            for i in 0..n {
                if recs[i].is_some() {
                    continue;
                }
                len[i] += step_length(st[4 * i] - prev[4 * i], st[4 * i + 1] - prev[4 * i + 1]);
                paths[i].push((st[4 * i], st[4 * i + 1]));
                if te[i] || tr[i] {
                    recs[i] = Some(EpisodeRecord {
                        outcome: Outcome::from_code(co[i]).unwrap(),
                        steps: sp[i] as u32,
                        final_deg: [st[4 * i], st[4 * i + 1], st[4 * i + 2], st[4 * i + 3]],
                        path_length: len[i],
                        path: paths[i].clone(),
                    });
                }
            }
        }
        recs.into_iter().flatten().collect()
    }

    /// The paper's cascade on observations (default FLC_T and FLC_C).
    fn cascade() -> FuzzyObsPolicy {
        FuzzyObsPolicy {
            flc_t: FlcT::default(),
            flc_c: Default::default(),
            x_limit: 100.0,
            jackknife: 90.0,
        }
    }

    /// The cascade's FLC_T as the setpoint policy, seeded per case, with paths.
    fn setpoint_run(
        cfg: TaskConfig,
        p: &FuzzyObsPolicy,
        cases: &[f64],
        seeds: &[u64],
        threshold: usize,
    ) -> Result<Vec<EpisodeRecord>> {
        let mode = ActionMode::Setpoint;
        run_episodes_seeded(
            cfg,
            mode,
            tracker_for(mode, None).unwrap(),
            |o: &[f32; 4]| p.act(o, PolicyOutput::Beta) as f64,
            cases,
            Some(seeds),
            true,
            threshold,
        )
    }

    fn cases(n: usize) -> Vec<f64> {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut u = |lo: f64, hi: f64| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        };
        (0..n)
            .flat_map(|_| {
                [
                    u(-100.0, 100.0),
                    u(20.0, 200.0),
                    u(-180.0, 180.0),
                    u(-60.0, 60.0),
                ]
            })
            .collect()
    }

    #[test]
    fn fused_equals_per_step_in_every_mode() {
        let p = cascade();
        // More than 2 x ACT_CHUNK envs, so that threshold 1 computes actions on threads.
        let cs = cases(1200);
        for model in [
            crate::dynamics::Model::Paper,
            crate::dynamics::Model::Kinematic,
        ] {
            let cfg = TaskConfig {
                model,
                max_steps: 300,
                ..TaskConfig::default()
            };
            for (mode, out) in [
                (ActionMode::Setpoint, PolicyOutput::Beta),
                (ActionMode::Hitch, PolicyOutput::Beta),
                (ActionMode::Steer, PolicyOutput::Theta),
            ] {
                let want = per_step(cfg, mode, &p, out, &cs);
                for threshold in [usize::MAX, 1] {
                    let got = run_episodes(
                        cfg,
                        mode,
                        tracker_for(mode, None).unwrap(),
                        |o: &[f32; 4]| p.act(o, out) as f64,
                        &cs,
                        true,
                        threshold,
                    )
                    .unwrap();
                    assert_eq!(got.len(), want.len());
                    for (g, w) in got.iter().zip(&want) {
                        assert_eq!(g.outcome, w.outcome);
                        assert_eq!(g.steps, w.steps);
                        assert_eq!(g.final_deg.map(f64::to_bits), w.final_deg.map(f64::to_bits));
                        assert_eq!(g.path_length.to_bits(), w.path_length.to_bits());
                        assert_eq!(g.path, w.path);
                        assert_eq!(g.path.len(), g.steps as usize + 1);
                    }
                    let ended: std::collections::HashSet<_> =
                        got.iter().map(|r| r.outcome).collect();
                    assert!(ended.len() >= 2, "{mode:?}: {ended:?}");
                    // The block form of the same policy: the same records.
                    let blocks = run_episodes_blocks(
                        cfg,
                        mode,
                        tracker_for(mode, None).unwrap(),
                        |o: &[f32], l: &[bool], a: &mut [f64]| p.act_block(o, l, a, out),
                        &cs,
                        None,
                        true,
                        threshold,
                    )
                    .unwrap();
                    assert_eq!(blocks, got, "{mode:?}, threshold {threshold}");
                }
            }
        }
        // The observation the policy sees first is the start's.
        let cfg = TaskConfig::default();
        let s = cfg.initial_state(cs[0], cs[1], cs[2], cs[3]).unwrap();
        assert_eq!(observe(&cfg, &s).len(), 4);
    }

    #[test]
    fn split_batches_equal_one_batch() {
        // Above 2 x the threshold on several threads, the cases run as independent batches
        // side by side: the same records as one serial batch, options and seeds included.
        let p = cascade();
        let cs = cases(1001);
        let seeds: Vec<u64> = (0..1001).map(|i| 5 + 3 * i).collect();
        let cfg = TaskConfig {
            max_steps: 300,
            obs_noise: [1.0, 1.0, 2.0, 2.0],
            ..TaskConfig::default()
        };
        let run = |cases: &[f64], seeds: &[u64], threshold| {
            setpoint_run(cfg, &p, cases, seeds, threshold)
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| {
            let one = run(&cs, &seeds, usize::MAX).unwrap();
            for threshold in [100, 333, 500] {
                assert_eq!(run(&cs, &seeds, threshold).unwrap(), one, "{threshold}");
            }
            // Errors: a bad case in a later part, seeds of another length.
            let mut bad = cs.clone();
            bad[4 * 900 + 1] = -5.0;
            assert!(matches!(
                run(&bad, &seeds, 100),
                Err(Error::InvalidParam { .. })
            ));
            assert!(run(&cs, &seeds[..1000], 100).is_err());
        });
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let run = |cases: &[f64], mode| {
            run_episodes(
                TaskConfig::default(),
                mode,
                None,
                |_: &[f32; 4]| 0.0,
                cases,
                false,
                usize::MAX,
            )
        };
        assert!(matches!(
            run(&[0.0; 5], ActionMode::Steer),
            Err(Error::InvalidParam { .. })
        ));
        assert!(run(&[], ActionMode::Steer).is_err());
        assert!(run(&[0.0, -1.0, 0.0, 0.0], ActionMode::Steer).is_err());
        assert!(matches!(
            run(&[0.0, 10.0, 0.0, 0.0], ActionMode::Setpoint),
            Err(Error::Incompatible { .. })
        ));
        let r = run(&[0.0, 10.5, 0.0, 0.0], ActionMode::Steer).unwrap();
        assert_eq!((r[0].outcome, r[0].steps), (Outcome::Docked, 11));
        let nan = run_episodes(
            TaskConfig::default(),
            ActionMode::Steer,
            None,
            |_: &[f32; 4]| f64::NAN,
            &[0.0, 10.5, 0.0, 0.0],
            false,
            usize::MAX,
        );
        assert!(matches!(nan, Err(Error::NonFiniteAction(_))));
    }

    #[test]
    fn fused_with_options_is_per_case_deterministic() {
        let p = cascade();
        let cs = cases(40);
        let seeds: Vec<u64> = (0..40).map(|i| 77 + i).collect();
        let cfg = TaskConfig {
            max_steps: 300,
            obs_noise: [1.0, 1.0, 2.0, 2.0],
            steer_rate_deg: Some(5.0),
            params: crate::dynamics::Params {
                trailer_length: 6.0,
                ..Default::default()
            },
            ..TaskConfig::default()
        };
        let mode = ActionMode::Setpoint;
        let run = |cases: &[f64], seeds: &[u64], threshold| {
            setpoint_run(cfg, &p, cases, seeds, threshold).unwrap()
        };
        let all = run(&cs, &seeds, usize::MAX);
        assert_eq!(all, run(&cs, &seeds, 1));
        // Each case alone, with its own seed, gives its record in the whole batch.
        for i in [0, 7, 39] {
            let one = run(&cs[4 * i..4 * i + 4], &seeds[i..i + 1], usize::MAX);
            assert_eq!(one[0], all[i]);
        }
        // The noise matters: other seeds, other records for some case.
        let other: Vec<u64> = seeds.iter().map(|s| s + 1000).collect();
        assert_ne!(run(&cs, &other, usize::MAX), all);
        assert!(run_episodes_seeded(
            cfg,
            mode,
            tracker_for(mode, None).unwrap(),
            |_: &[f32; 4]| 0.0,
            &cs,
            Some(&seeds[..3]),
            false,
            usize::MAX,
        )
        .is_err());
    }
}
