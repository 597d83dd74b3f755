//! Whole episodes of the fuzzy cascade (steer mode) from `n` cases of the `random` box, on one
//! thread, as `truck-env eval --policy fuzzy` runs them fused: for `perf record` and for A/B
//! timing of the fuzzy paths. `cargo run --release --example fused_count -- [n] [repeats]`
//! prints the median time per repeat, the steps, and a checksum of the records (the same
//! checksum: the same bits).

use truck_core::batch::run_episodes_blocks;
use truck_core::control::{ActionMode, FuzzyObsPolicy, PolicyOutput};
use truck_core::task::{ResetRange, TaskConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let r = ResetRange::RANDOM;
    // A fixed low-discrepancy-ish sequence over the random box (no RNG dependency).
    let frac = |i: usize, a: f64| ((i as f64 + 0.5) * a).fract();
    let span = |(lo, hi): (f64, f64), u: f64| lo + (hi - lo) * u;
    let cases: Vec<f64> = (0..n)
        .flat_map(|i| {
            [
                span(r.x, frac(i, 0.754_877_666_2)),
                span(r.y, frac(i, 0.569_840_290_9)),
                span(r.alpha_deg, frac(i, 0.438_289_068_7)),
                span(r.beta_deg, frac(i, 0.355_216_784_8)),
            ]
        })
        .collect();
    let p = FuzzyObsPolicy {
        flc_t: Default::default(),
        flc_c: Default::default(),
        x_limit: 100.0,
        jackknife: 90.0,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut times = Vec::new();
    let (mut steps, mut check) = (0usize, 0.0f64);
    for _ in 0..repeats {
        let t0 = std::time::Instant::now();
        let recs = pool
            .install(|| {
                run_episodes_blocks(
                    TaskConfig::default(),
                    ActionMode::Steer,
                    None,
                    |o: &[f32], l: &[bool], a: &mut [f64]| {
                        p.act_block(o, l, a, PolicyOutput::Theta)
                    },
                    &cases,
                    None,
                    false,
                    usize::MAX,
                )
            })
            .unwrap();
        times.push(t0.elapsed().as_secs_f64());
        steps = recs.iter().map(|r| r.steps as usize).sum();
        check = recs
            .iter()
            .map(|r| r.final_deg.iter().sum::<f64>() + r.path_length)
            .sum();
    }
    times.sort_by(f64::total_cmp);
    let t = times[times.len() / 2];
    println!(
        "{n} cases, {steps} steps: {:.3} s median ({:.1} ns per step), {:.1} ns best; \
         checksum {check:.17e}",
        t,
        t * 1e9 / steps as f64,
        times[0] * 1e9 / steps as f64
    );
}
