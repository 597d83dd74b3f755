//! Inference cost of the default controllers (targets: FLC_T < 1 us, FLC_C < 0.3 us per
//! call; batched and amortised, issue 16: FLC_C <= 30 ns, FLC_T <= 100 ns).

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use std::hint::black_box;
use truck_core::control::{default_flc_c, default_flc_t, Cascade, FlcC, FlcT};
use truck_core::dynamics::State;

fn inputs(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let t = default_flc_t();
    let xs = inputs(1024, -100.0, 100.0, 1);
    let alphas = inputs(1024, -90.0, 90.0, 2);
    let mut i = 0usize;
    c.bench_function("flc_t infer_unchecked", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(t.infer_unchecked(black_box(&[xs[i], alphas[i]])))
        })
    });
    c.bench_function("flc_t infer (checked)", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(t.infer(black_box(&[xs[i], alphas[i]])).unwrap())
        })
    });
    let fc = default_flc_c();
    let gammas = inputs(1024, -40.0, 40.0, 3);
    c.bench_function("flc_c infer_unchecked", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(fc.infer_unchecked(black_box(&[gammas[i]])))
        })
    });
    let cascade = Cascade::default();
    let betas = inputs(1024, -30.0, 30.0, 4);
    c.bench_function("cascade theta_for_state", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            let s = State::from_degrees(xs[i], 100.0, alphas[i], betas[i]);
            black_box(cascade.theta_for_state(black_box(&s)))
        })
    });
}

/// `theta_deg` once per input, as the batch calls FLC_C.
fn flc_c_calls(g: &mut BenchmarkGroup<'_, WallTime>, flc_c: &FlcC, gammas: &[f64]) {
    g.bench_function("flc_c theta_deg", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &x in gammas {
                acc += flc_c.theta_deg(black_box(x));
            }
            black_box(acc)
        })
    });
}

/// `beta_ref_deg` once per input pair, as the fused runner calls FLC_T.
fn flc_t_calls(g: &mut BenchmarkGroup<'_, WallTime>, flc_t: &FlcT, xs: &[f64], alphas: &[f64]) {
    g.bench_function("flc_t beta_ref_deg", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (&x, &a) in xs.iter().zip(alphas) {
                acc += flc_t.beta_ref_deg(black_box(x), black_box(a));
            }
            black_box(acc)
        })
    });
}

/// Batched and amortised (the targets: FLC_C <= 30 ns, FLC_T <= 100 ns per call): 1024
/// calls per iteration through the controllers as the batch and the fused runner call them,
/// through `Engine::infer_block` (the block API for the batch kernel), and the general
/// inference path on the same inputs (within 1e-12 of the output range, see the tests).
fn batched(c: &mut Criterion) {
    let flc_t = FlcT::default();
    let flc_c = FlcC::default();
    let (t, fc) = (default_flc_t(), default_flc_c());
    let xs = inputs(1024, -100.0, 100.0, 1);
    let alphas = inputs(1024, -90.0, 90.0, 2);
    let gammas = inputs(1024, -40.0, 40.0, 3);
    let mut g = c.benchmark_group("batched_1024");
    g.throughput(Throughput::Elements(1024));
    flc_c_calls(&mut g, &flc_c, &gammas);
    g.bench_function("flc_c general path", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &x in &gammas {
                acc += fc.infer_general(&[black_box(x)]).value;
            }
            black_box(acc)
        })
    });
    let mut out = vec![0.0f64; 1024];
    g.bench_function("flc_c infer_block", |b| {
        b.iter(|| {
            fc.infer_block(black_box(&gammas), &mut out);
            black_box(out.iter().sum::<f64>())
        })
    });
    let rows: Vec<f64> = xs.iter().zip(&alphas).flat_map(|(&x, &a)| [x, a]).collect();
    g.bench_function("flc_t infer_block", |b| {
        b.iter(|| {
            t.infer_block(black_box(&rows), &mut out);
            black_box(out.iter().sum::<f64>())
        })
    });
    flc_t_calls(&mut g, &flc_t, &xs, &alphas);
    g.bench_function("flc_t general path", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (&x, &a) in xs.iter().zip(&alphas) {
                acc += t.infer_general(&[black_box(x), black_box(a)]).value;
            }
            black_box(acc)
        })
    });
    g.finish();
}

/// The same calls on inputs near the dock (|x| <= 10, |alpha| <= 20, |gamma| <= 5), where
/// an episode spends most of its steps and where several terms fire together (the wide
/// inputs above mostly hit one saturated term): what a step of a fused evaluation pays.
fn near_dock(c: &mut Criterion) {
    let flc_t = FlcT::default();
    let flc_c = FlcC::default();
    let xs = inputs(1024, -10.0, 10.0, 4);
    let alphas = inputs(1024, -20.0, 20.0, 5);
    let gammas = inputs(1024, -5.0, 5.0, 6);
    let mut g = c.benchmark_group("near_dock_1024");
    g.throughput(Throughput::Elements(1024));
    flc_c_calls(&mut g, &flc_c, &gammas);
    let fc = default_flc_c();
    let mut out = vec![0.0f64; 1024];
    g.bench_function("flc_c infer_block", |b| {
        b.iter(|| {
            fc.infer_block(black_box(&gammas), &mut out);
            black_box(out.iter().sum::<f64>())
        })
    });
    flc_t_calls(&mut g, &flc_t, &xs, &alphas);
    g.finish();
}

criterion_group!(benches, bench, batched, near_dock);
criterion_main!(benches);
