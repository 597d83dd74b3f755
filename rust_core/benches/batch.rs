//! Criterion benches of the Rust side: one single-episode step, one batch step of 4096
//! `steer` envs on one thread (target: under 50 ns per env), the same in `setpoint` mode
//! (FLC_C per env), and whole fused episodes of the fuzzy cascade.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand_core::SeedableRng;
use truck_core::batch::{run_episodes, run_episodes_blocks, Autoreset, Batch, Outputs};
use truck_core::control::{tracker_for, ActionMode, FlcC, FlcT, FuzzyObsPolicy, PolicyOutput};
use truck_core::task::{sample_state, Episode, TaskConfig};

fn single_step(c: &mut Criterion) {
    let mut e = Episode::new(TaskConfig::default(), ActionMode::Steer, None).unwrap();
    e.seed(1);
    e.reset_random();
    let mut t = 0u32;
    c.bench_function("episode_step_steer", |b| {
        b.iter(|| {
            t = t.wrapping_add(1);
            let a = ((t % 200) as f64 / 100.0) - 1.0;
            let r = e.step(black_box(a)).unwrap();
            if r.outcome.is_done() {
                e.reset_random();
            }
            black_box(r.reward)
        })
    });
}

fn batch_step(c: &mut Criterion, name: &str, n: usize, threshold: usize, autotune: bool) {
    batch_step_mode(c, name, n, threshold, autotune, ActionMode::Steer, false);
}

fn batch_step_mode(
    c: &mut Criterion,
    name: &str,
    n: usize,
    threshold: usize,
    autotune: bool,
    mode: ActionMode,
    python_outputs: bool,
) {
    let mut b = Batch::new(
        TaskConfig::default(),
        n,
        mode,
        Autoreset::NextStep,
        tracker_for(mode, None).unwrap(),
    )
    .unwrap();
    let seeds: Vec<u64> = (0..n as u64).collect();
    b.seed(&seeds).unwrap();
    b.reset_random();
    b.set_parallel_threshold(threshold);
    b.set_autotune(autotune);
    let actions: Vec<f64> = (0..n).map(|i| ((i % 200) as f64 / 100.0) - 1.0).collect();
    let mut obs = vec![0f32; 4 * n];
    let mut rew = vec![0f64; n];
    let mut term = vec![false; n];
    let mut trunc = vec![false; n];
    let mut codes = vec![0u8; n];
    let mut state = vec![0f64; 4 * n];
    let mut steps = vec![0i64; n];
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function(format!("{n}"), |bch| {
        bch.iter(|| {
            b.step(
                black_box(&actions),
                Outputs {
                    obs: &mut obs,
                    rewards: &mut rew,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    outcomes: &mut codes,
                    state_deg: python_outputs.then_some(&mut state[..]),
                    steps: python_outputs.then_some(&mut steps[..]),
                    final_obs: None,
                    final_state_deg: None,
                    final_steps: None,
                },
            )
            .unwrap();
            black_box(rew[0])
        })
    });
    group.finish();
}

fn batch_benches(c: &mut Criterion) {
    batch_step(c, "batch_step_steer_1_thread", 4096, usize::MAX, false);
    batch_step(c, "batch_step_steer_threaded", 4096, 1024, false);
    batch_step(c, "batch_step_steer_autotuned", 4096, 1024, true);
    batch_step_mode(
        c,
        "batch_step_setpoint_1_thread",
        4096,
        usize::MAX,
        false,
        ActionMode::Setpoint,
        false,
    );
    // What the Python vector env asks for: the states (degrees) and step counts too.
    batch_step_mode(
        c,
        "batch_step_steer_python_outputs_1_thread",
        4096,
        usize::MAX,
        false,
        ActionMode::Steer,
        true,
    );
}

/// Whole episodes of the fuzzy cascade in Rust, 1024 cases from the standard reset box, one
/// thread, episodes per second: FLC_T as the setpoint policy slot by slot
/// (`batch::run_episodes`, FLC_C in the batch step), and the cascade's `act_block` in steer
/// mode, as the fused evaluation runs it.
fn fused_episodes(c: &mut Criterion) {
    let cfg = TaskConfig::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let cases: Vec<f64> = (0..1024)
        .flat_map(|_| sample_state(&mut rng, &cfg.reset).to_degrees())
        .collect();
    let p = FuzzyObsPolicy {
        flc_t: FlcT::default(),
        flc_c: FlcC::default(),
        x_limit: 100.0,
        jackknife: 90.0,
    };
    let mut g = c.benchmark_group("fused_episodes_fuzzy_1_thread");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1024));
    g.bench_function("1024", |b| {
        b.iter(|| {
            let r = run_episodes(
                cfg,
                ActionMode::Setpoint,
                tracker_for(ActionMode::Setpoint, None).unwrap(),
                |o: &[f32; 4]| p.act(o, PolicyOutput::Beta) as f64,
                &cases,
                false,
                usize::MAX,
            )
            .unwrap();
            black_box(r.len())
        })
    });
    // What `truck-env eval --policy fuzzy` runs: the cascade as a steering policy, a block of
    // slots at a time (`act_block`: FLC_T, then FLC_C, both through the lanes).
    g.bench_function("1024 steer act_block", |b| {
        b.iter(|| {
            let r = run_episodes_blocks(
                cfg,
                ActionMode::Steer,
                None,
                |o: &[f32], l: &[bool], a: &mut [f64]| p.act_block(o, l, a, PolicyOutput::Theta),
                &cases,
                None,
                false,
                usize::MAX,
            )
            .unwrap();
            black_box(r.len())
        })
    });
    g.finish();
}

criterion_group!(benches, single_step, batch_benches, fused_episodes);
criterion_main!(benches);
