use super::super::{Engine, InputVariable, OutputVariable, Term};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[0x5e; 32]),
    )
}

/// Terms in a chain over `[lo, hi]`: term k's support ends where term k + 2's begins, so
/// at most two overlap; the peaks (or plateaus) anywhere inside the supports, so two
/// neighbours overlap edge on edge, or one's peak inside the other's edge. `u` are
/// uniforms: 2 per term for the support ends, 2 for the plateau, 1 for the shape.
pub(crate) fn chain(lo: f64, hi: f64, u: &[f64], name: &str) -> Vec<Term> {
    let n = u.len() / 5;
    let mut p: Vec<f64> = u[..2 * n].iter().map(|v| lo + (hi - lo) * v).collect();
    p.sort_by(f64::total_cmp);
    p.dedup();
    let n = (p.len() / 2).max(1);
    let mut terms = Vec::new();
    for k in 0..n {
        let a = if k == 0 { lo } else { p[2 * k - 1] };
        let d = if k + 1 == n {
            hi
        } else {
            p[(2 * k + 2).min(p.len() - 1)]
        };
        if a >= d {
            continue;
        }
        let (s, t, kind) = (u[2 * n + k], u[3 * n + k], u[4 * n + k]);
        let (s, t) = (s.min(t), s.max(t));
        let (b, c) = (a + (d - a) * s, a + (d - a) * t);
        let shape = if kind < 0.15 && k == 0 {
            Term::trapezoid(&format!("{name}{k}"), a, a, c, d)
        } else if kind < 0.15 && k + 1 == n {
            Term::trapezoid(&format!("{name}{k}"), a, b, d, d)
        } else if kind < 0.6 {
            Term::triangle(&format!("{name}{k}"), a, b, d)
        } else {
            Term::trapezoid(&format!("{name}{k}"), a, b, c, d)
        };
        terms.push(shape.unwrap());
    }
    terms
}

/// A random engine whose inputs and output are chains; rules on random term tuples
/// (sometimes on fewer inputs).
pub(crate) fn chain_engine(u: &[f64]) -> Option<Engine> {
    let mut it = u.iter().copied();
    let mut next = || it.next().unwrap_or(0.5);
    let n_in = 1 + (next() * 2.99) as usize;
    let mut inputs = Vec::new();
    for i in 0..n_in {
        let m = 2 + (next() * 5.0) as usize;
        let v: Vec<f64> = (0..5 * m).map(|_| next()).collect();
        let terms = chain(-10.0, 10.0, &v, "t");
        // Sometimes a range narrower than the terms (inputs are clamped to it).
        let r = if next() < 0.3 {
            (-6.0, 7.0)
        } else {
            (-10.0, 10.0)
        };
        inputs.push(InputVariable::new(&format!("x{i}"), r, terms).ok()?);
    }
    let m = 2 + (next() * 6.0) as usize;
    let v: Vec<f64> = (0..5 * m).map(|_| next()).collect();
    // Sometimes a range that cuts the outer output terms.
    let r = if next() < 0.3 {
        (-2.0, 4.0)
    } else {
        (-3.0, 5.0)
    };
    let out = OutputVariable::new("o", r, chain(-3.0, 5.0, &v, "o")).ok()?;
    let n_rules = 1 + (next() * 30.0) as usize;
    let mut rules = Vec::new();
    for _ in 0..n_rules {
        let mut parts = Vec::new();
        for v in &inputs {
            if n_in > 1 && next() < 0.15 {
                continue;
            }
            let t = (next() * v.terms().len() as f64) as usize;
            parts.push(format!("{} is {}", v.name(), v.terms()[t].name()));
        }
        if parts.is_empty() {
            parts.push(format!("x0 is {}", inputs[0].terms()[0].name()));
        }
        let t = (next() * out.terms().len() as f64) as usize;
        rules.push(format!(
            "if {} then o is {}",
            parts.join(" and "),
            out.terms()[t].name()
        ));
    }
    let texts: Vec<&str> = rules.iter().map(|s| s.as_str()).collect();
    Engine::new("chain", inputs, out, &texts).ok()
}

/// The shipped controllers and the tuned preset (when the crate sits in the repository).
fn shipped() -> Vec<Engine> {
    let mut v = vec![
        crate::control::default_flc_t(),
        crate::control::default_flc_c(),
    ];
    for f in ["flc_t.fll", "flc_c.fll"] {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../truck_env/presets/tuned/");
        if let Ok(t) = std::fs::read_to_string(format!("{dir}{f}")) {
            v.push(Engine::from_fll(&t).unwrap());
        }
    }
    v
}

#[test]
fn shipped_engines_have_the_structure() {
    for e in shipped() {
        assert!(e.compiled.direct.is_some(), "{}", e.name());
    }
    // No structure (three output terms over one point): the same-bits path.
    let out = |t: Vec<Term>| OutputVariable::new("o", (0.0, 4.0), t).unwrap();
    let a = InputVariable::new(
        "a",
        (0.0, 1.0),
        vec![Term::triangle("s", 0.0, 0.0, 1.0).unwrap()],
    )
    .unwrap();
    for o in [out(vec![
        Term::triangle("p", 0.0, 1.0, 3.0).unwrap(),
        Term::triangle("q", 0.5, 1.5, 3.0).unwrap(),
        Term::triangle("r", 1.0, 2.0, 3.0).unwrap(),
    ])] {
        let e = Engine::new("e", vec![a.clone()], o, &["if a is s then o is p"]).unwrap();
        assert!(e.compiled.fast_out.is_none() && e.compiled.direct.is_none());
        for k in 0..=100 {
            let x = [k as f64 / 100.0];
            assert_eq!(
                e.infer_unchecked(&x).value.to_bits(),
                e.infer_general(&x).value.to_bits()
            );
        }
    }
}

/// The shipped controllers on dense grids (past the ranges, through every kink): the
/// closed form within 1e-12 of the output range of the general path, same `fired`.
#[test]
fn shipped_engines_on_dense_grids() {
    for e in shipped() {
        let (lo, hi) = e.output().range();
        let tol = 1e-12 * (hi - lo);
        let mut worst = 0.0f64;
        let mut check = |x: &[f64]| {
            let (u, g) = (e.infer_unchecked(x), e.infer_general(x));
            assert_eq!(u.fired, g.fired, "{} at {x:?}", e.name());
            let d = (u.value - g.value).abs();
            worst = worst.max(d);
            assert!(
                d <= tol,
                "{} at {x:?}: {} vs {}",
                e.name(),
                u.value,
                g.value
            );
        };
        let grid = |v: &InputVariable, n: usize| {
            let (a, b) = v.range();
            let (a, b) = (a - 0.05 * (b - a), b + 0.05 * (b - a));
            let mut g: Vec<f64> = (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect();
            g.extend(v.terms().iter().flat_map(|t| t.shape().points()));
            g
        };
        match e.inputs().len() {
            1 => {
                for x in grid(&e.inputs()[0], 200_000) {
                    check(&[x]);
                }
            }
            _ => {
                let g1 = grid(&e.inputs()[1], 700);
                for x0 in grid(&e.inputs()[0], 700) {
                    for &x1 in &g1 {
                        check(&[x0, x1]);
                    }
                }
            }
        }
        assert!(worst < tol, "{}: {worst}", e.name());
        eprintln!("{}: worst |fast - general| {worst:e}", e.name());
    }
}

/// `n + 1` points evenly over `v`'s range widened by `span` each side, then every term
/// point with its neighbours either side, NaN and the infinities.
fn grid_axis(v: &InputVariable, span: f64, n: usize) -> Vec<f64> {
    let (lo, hi) = v.range();
    let mut xs: Vec<f64> = (0..=n)
        .map(|i| lo - span + (hi - lo + 2.0 * span) * i as f64 / n as f64)
        .collect();
    for t in v.terms() {
        for p in t.shape().points() {
            xs.extend([p, p.next_up(), p.next_down()]);
        }
    }
    xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    xs
}

/// Every pair of a two-input engine's `grid_axis` points (151 over each range widened by
/// 20 and 30), as rows.
fn grid_2d(e: &Engine) -> Vec<f64> {
    let (a, b) = (
        grid_axis(&e.inputs()[0], 20.0, 150),
        grid_axis(&e.inputs()[1], 30.0, 150),
    );
    a.iter()
        .flat_map(|&x| b.iter().flat_map(move |&y| [x, y]))
        .collect()
}

/// Rows of `k` inputs from `pts`: row r takes `pts[(r + 7 i) % len]` for input i.
pub(crate) fn rows(pts: &[f64], k: usize) -> Vec<f64> {
    (0..pts.len())
        .flat_map(|r| (0..k).map(move |i| pts[(r + 7 * i) % pts.len()]))
        .collect()
}

/// Random points, every corner of every input term and NaN.
pub(crate) fn probe_points(e: &Engine, xs: &[f64]) -> Vec<f64> {
    let mut pts = xs.to_vec();
    for v in e.inputs() {
        for t in v.terms() {
            pts.extend(t.shape().points());
        }
    }
    pts.push(f64::NAN);
    pts
}

/// On random chain engines, at random points, at every input corner and NaN: the sparse
/// memberships give the general path's bits (`infer_same_bits`); the closed-form centroid
/// (`infer_unchecked`, the direct path) is within 1e-12 of the output range of the
/// general path's, with the same `fired`; `infer_block` gives `infer_unchecked`'s bits
/// row by row.
#[test]
fn fast_paths_match_the_general_path_on_chain_engines() {
    let uniforms = proptest::collection::vec(0.0f64..1.0, 400);
    let xs = proptest::collection::vec(-12.0f64..12.0, 60);
    let (built, sparse) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    let direct = std::cell::Cell::new(0);
    let blocked = std::cell::Cell::new(0);
    runner(300)
        .run(&(uniforms, xs), |(u, xs)| {
            let Some(e) = chain_engine(&u) else {
                return Ok(());
            };
            built.set(built.get() + 1);
            if e.compiled.sparse.iter().all(|s| s.is_some()) {
                sparse.set(sparse.get() + 1);
            }
            if e.compiled.direct.is_some() {
                direct.set(direct.get() + 1);
            }
            if e.compiled.block.is_some() {
                blocked.set(blocked.get() + 1);
            }
            let k = e.inputs().len();
            let pts = probe_points(&e, &xs);
            let rows = rows(&pts, k);
            let mut block = vec![0.0; pts.len()];
            e.infer_block(&rows, &mut block);
            // Each row six times over: groups of one cell combination big enough for
            // the lanes (`block::MIN_GROUP`), beside the scattered rows above.
            let rep: Vec<f64> = rows
                .chunks_exact(k)
                .flat_map(|x| std::iter::repeat_n(x, 6).flatten().copied())
                .collect();
            let mut block6 = vec![0.0; 6 * pts.len()];
            e.infer_block(&rep, &mut block6);
            let (lo, hi) = e.output().range();
            for (r, x) in rows.chunks_exact(k).enumerate() {
                let (f, g) = (e.infer_same_bits(x), e.infer_general(x));
                prop_assert_eq!(f.fired, g.fired);
                prop_assert_eq!(f.value.to_bits(), g.value.to_bits(), "{:?}", x);
                let u = e.infer_unchecked(x);
                prop_assert_eq!(u.fired, g.fired);
                prop_assert!(
                    (u.value - g.value).abs() <= 1e-12 * (hi - lo),
                    "{:?}: {} vs {}",
                    x,
                    u.value,
                    g.value
                );
                prop_assert_eq!(block[r].to_bits(), u.value.to_bits());
                for v in &block6[6 * r..6 * r + 6] {
                    prop_assert_eq!(v.to_bits(), u.value.to_bits(), "{:?}", x);
                }
                // The closed form on all clip levels (engines without the direct path).
                let d = e.infer_small::<true>(x);
                prop_assert_eq!(d.fired, g.fired);
                prop_assert!((d.value - g.value).abs() <= 1e-12 * (hi - lo));
            }
            Ok(())
        })
        .unwrap();
    assert!(built.get() > 250, "{} engines built", built.get());
    assert!(
        sparse.get() > built.get() / 2,
        "{} of {} sparse",
        sparse.get(),
        built.get()
    );
    assert!(
        direct.get() > built.get() / 2,
        "{} of {} direct",
        direct.get(),
        built.get()
    );
    // Engines with the direct path take the lane path of `infer_block` (`block::Block`),
    // output terms past the range included.
    assert!(
        blocked.get() > direct.get() * 9 / 10,
        "{} of {} with lanes",
        blocked.get(),
        built.get()
    );
}

/// The shipped FLC_C and the tuned one (with an output term past the range) take the lane
/// path, and on a dense grid through every kink, past the range, at the corners, NaN and
/// the infinities, `infer_block` gives `infer_unchecked`'s bits row by row, for every
/// block length and offset.
#[test]
fn lane_path_is_infer_unchecked_on_flc_c() {
    let engines: Vec<Engine> = shipped()
        .into_iter()
        .filter(|e| e.inputs().len() == 1)
        .collect();
    for e in engines {
        assert!(e.compiled.block.is_some(), "{}: no lanes", e.name());
        let mut xs: Vec<f64> = (0..=24_000)
            .map(|i| -70.0 + i as f64 * (140.0 / 24_000.0))
            .collect();
        for t in e.inputs()[0].terms() {
            for p in t.shape().points() {
                xs.extend([p, p.next_up(), p.next_down()]);
            }
        }
        xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e300]);
        for len in [1, 7, 8, 9, 63, 64, 65, 1023, 1024, 1025, xs.len()] {
            for chunk in xs.chunks(len) {
                let mut out = vec![0.0; chunk.len()];
                e.infer_block(chunk, &mut out);
                for (x, o) in chunk.iter().zip(&out) {
                    let want = e.infer_unchecked(&[*x]).value;
                    assert_eq!(o.to_bits(), want.to_bits(), "{}: x {x}", e.name());
                }
            }
        }
    }
}

/// The shipped FLC_T takes the lane path too, and on a grid through every kink of both
/// inputs, past the ranges, with NaN and the infinities, `infer_block` gives
/// `infer_unchecked`'s bits row by row, for block lengths below, at and past the rows
/// it groups at a time.
#[test]
fn lane_path_is_infer_unchecked_on_flc_t() {
    let e = crate::control::default_flc_t();
    assert!(e.compiled.block.is_some());
    let rows = grid_2d(&e);
    // Up to `BLOCK_ROWS` rows are grouped at a time; the whole grid is many of those.
    for len in [1, 9, 64, 1000, 1024, 1025, rows.len() / 2] {
        for chunk in rows.chunks(2 * len) {
            let mut out = vec![0.0; chunk.len() / 2];
            e.infer_block(chunk, &mut out);
            for (x, o) in chunk.chunks_exact(2).zip(&out) {
                let want = e.infer_unchecked(x).value;
                assert_eq!(o.to_bits(), want.to_bits(), "{x:?}");
            }
        }
    }
}

/// Every SIMD build of the lanes this CPU has (`baseline`, `avx2`, `avx512`) gives the
/// row path's bits, so the fused and batch runs are the same on every x86-64 CPU: on
/// dense grids of the shipped FLC_C and FLC_T (past the ranges, NaN and the infinities
/// included) in blocks that cross the 1024 rows grouped at a time, and on random chain
/// engines with each row repeated so the lanes run.
#[test]
fn every_simd_build_of_the_lanes_gives_the_row_paths_bits() {
    use crate::isa::KernelIsa;
    let builds: Vec<KernelIsa> = KernelIsa::ALL
        .into_iter()
        .filter(|k| k.supported())
        .collect();
    assert!(builds.contains(&KernelIsa::Baseline));
    // The rows each build put in lanes, all of them checked against `infer_unchecked`.
    let check = |e: &Engine, rows: &[f64]| -> usize {
        let b = e.compiled.block.as_ref().expect("an engine with lanes");
        let k = e.inputs().len();
        let mut in_lanes = 0;
        for &isa in &builds {
            for xs in rows.chunks(k * 1500) {
                let m = xs.len() / k;
                let (mut out, mut redo) = (vec![f64::NAN; m], vec![false; m]);
                b.infer_rows_on(isa, xs, &mut out, &mut redo);
                for (r, x) in xs.chunks_exact(k).enumerate() {
                    if !redo[r] {
                        let want = e.infer_unchecked(x).value;
                        assert_eq!(out[r].to_bits(), want.to_bits(), "{isa:?}: {x:?}");
                        in_lanes += 1;
                    }
                }
            }
        }
        in_lanes
    };
    let flc_c = crate::control::default_flc_c();
    let gammas = grid_axis(&flc_c.inputs()[0], 10.0, 20_000);
    assert!(check(&flc_c, &gammas) > builds.len() * 19_000);
    let flc_t = crate::control::default_flc_t();
    let grid = grid_2d(&flc_t);
    assert!(check(&flc_t, &grid) > builds.len() * grid.len() / 8);
    // Random chain engines with lanes, each row six times over.
    let uniforms = proptest::collection::vec(0.0f64..1.0, 400);
    let xs = proptest::collection::vec(-12.0f64..12.0, 60);
    let with_lanes = std::cell::Cell::new(0);
    runner(120)
        .run(&(uniforms, xs), |(u, xs)| {
            let Some(e) = chain_engine(&u) else {
                return Ok(());
            };
            if e.compiled.block.is_none() {
                return Ok(());
            }
            let k = e.inputs().len();
            let rep: Vec<f64> = rows(&probe_points(&e, &xs), k)
                .chunks_exact(k)
                .flat_map(|x| std::iter::repeat_n(x, 6).flatten().copied())
                .collect();
            if check(&e, &rep) > 0 {
                with_lanes.set(with_lanes.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    assert!(
        with_lanes.get() > 10,
        "{} engines ran lanes",
        with_lanes.get()
    );
}
