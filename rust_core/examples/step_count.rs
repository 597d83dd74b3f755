//! A fixed number of batch steps of 4096 envs on one thread, with the outputs the Python
//! vector env asks for: for `perf stat` (instruction counts do not move with the host's load
//! as timings do). `cargo run --release --example step_count -- steer|setpoint [steps]`.

use truck_core::batch::{Autoreset, Batch, Outputs};
use truck_core::control::{tracker_for, ActionMode};
use truck_core::task::TaskConfig;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = match args.get(1).map(String::as_str) {
        Some("setpoint") => ActionMode::Setpoint,
        _ => ActionMode::Steer,
    };
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let n = 4096;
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
    b.set_parallel_threshold(usize::MAX);
    b.set_autotune(false);
    let actions: Vec<f64> = (0..n).map(|i| ((i % 200) as f64 / 100.0) - 1.0).collect();
    let (mut obs, mut rew) = (vec![0f32; 4 * n], vec![0f64; n]);
    let (mut term, mut trunc, mut codes) = (vec![false; n], vec![false; n], vec![0u8; n]);
    let (mut state, mut st) = (vec![0f64; 4 * n], vec![0i64; n]);
    let mut check = 0.0;
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        b.step(
            &actions,
            Outputs {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut term,
                truncated: &mut trunc,
                outcomes: &mut codes,
                state_deg: Some(&mut state),
                steps: Some(&mut st),
                final_obs: None,
                final_state_deg: None,
                final_steps: None,
            },
        )
        .unwrap();
        check += rew.iter().sum::<f64>() + state.iter().sum::<f64>();
    }
    let us = t0.elapsed().as_secs_f64() * 1e6 / steps as f64;
    println!("{us:.1} us per step; checksum {check:.17e}");
}
