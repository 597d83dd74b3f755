//! Criterion benches of the Rust side: one single-episode step, and one batch step of 4096
//! `steer` envs on one thread (target: under 50 ns per env).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use truck_core::batch::{Autoreset, Batch, Outputs};
use truck_core::control::ActionMode;
use truck_core::task::{Episode, TaskConfig};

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
    let mut b = Batch::new(
        TaskConfig::default(),
        n,
        ActionMode::Steer,
        Autoreset::NextStep,
        None,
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
                    state_deg: None,
                    steps: None,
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
}

criterion_group!(benches, single_step, batch_benches);
criterion_main!(benches);
