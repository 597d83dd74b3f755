use super::*;

fn small() -> Engine {
    let a = InputVariable::new(
        "a",
        (0.0, 10.0),
        vec![
            Term::trapezoid("lo", 0.0, 0.0, 2.0, 6.0).unwrap(),
            Term::triangle("hi", 4.0, 10.0, 10.0).unwrap(),
        ],
    )
    .unwrap();
    let out = OutputVariable::new(
        "o",
        (-1.0, 1.0),
        vec![
            Term::triangle("n", -1.0, -1.0, 0.0).unwrap(),
            Term::triangle("p", 0.0, 1.0, 1.0).unwrap(),
        ],
    )
    .unwrap();
    Engine::new(
        "small",
        vec![a],
        out,
        &["if a is lo then o is n", "if a is hi then o is p"],
    )
    .unwrap()
}

#[test]
fn memberships_follow_fuzzylite() {
    let t = Term::triangle("t", 0.0, 1.0, 3.0).unwrap();
    assert_eq!(t.membership(-0.1), 0.0);
    assert_eq!(t.membership(0.0), 0.0);
    assert_eq!(t.membership(0.5), 0.5);
    assert_eq!(t.membership(1.0), 1.0);
    assert_eq!(t.membership(2.0), 0.5);
    assert_eq!(t.membership(3.0), 0.0);
    let s = Term::trapezoid("s", 0.0, 0.0, 1.0, 2.0).unwrap();
    assert_eq!(s.membership(0.0), 1.0);
    assert_eq!(s.membership(-1e-9), 0.0);
    assert_eq!(s.membership(1.5), 0.5);
    let r = Term::trapezoid("r", 0.0, 1.0, 2.0, 2.0).unwrap();
    assert_eq!(r.membership(2.0), 1.0);
    assert_eq!(r.membership(2.0 + 1e-9), 0.0);
}

#[test]
fn single_rule_centroid_is_exact() {
    let e = small();
    // a = 0: only `lo` (mu 1) fires: the triangle (-1,-1,0) has centroid -2/3.
    let r = e.infer(&[0.0]).unwrap();
    assert!(r.fired);
    assert!((r.value + 2.0 / 3.0).abs() < 1e-14, "{}", r.value);
    // Clamping: a = -5 is a = 0.
    assert_eq!(e.infer(&[-5.0]).unwrap(), r);
    // a = 5: lo 0.25, hi 1/6. Symmetric shapes with different clips; check by hand:
    // n clipped at 0.25 over [-1, 0]: area = 0.25*(1 + 0.75)/2, etc. Compare with a grid.
    let h = e.clip_levels(&[5.0]).unwrap();
    assert!((h[0] - 0.25).abs() < 1e-15 && (h[1] - 1.0 / 6.0).abs() < 1e-15);
    let v = e.infer(&[5.0]).unwrap().value;
    let g = centroid::grid_centroid(e.output(), &h, 200_001).unwrap();
    assert!((v - g).abs() < 1e-8, "{v} vs {g}");
}

#[test]
fn errors_never_panic() {
    let e = small();
    assert!(matches!(e.infer(&[]), Err(Error::Engine(_))));
    assert!(matches!(e.infer(&[1.0, 2.0]), Err(Error::Engine(_))));
    let err = e.infer(&[f64::NAN]).unwrap_err();
    assert!(err.to_string().contains("NaN"), "{err}");
    assert!(e.firing_strengths(&[f64::NAN]).is_err());
    assert!(e.infer(&[f64::INFINITY]).unwrap().fired);
}

#[test]
fn nothing_fires_gives_midpoint_or_default() {
    let a = InputVariable::new(
        "a",
        (0.0, 10.0),
        vec![Term::triangle("mid", 4.0, 5.0, 6.0).unwrap()],
    )
    .unwrap();
    let out = OutputVariable::new(
        "o",
        (0.0, 4.0),
        vec![Term::triangle("t", 0.0, 1.0, 2.0).unwrap()],
    )
    .unwrap();
    let e = Engine::new(
        "e",
        vec![a.clone()],
        out.clone(),
        &["if a is mid then o is t"],
    )
    .unwrap();
    assert_eq!(
        e.infer(&[0.0]).unwrap(),
        Inference {
            value: 2.0,
            fired: false
        }
    );
    assert_eq!(e.firing_strengths(&[0.0]).unwrap(), vec![0.0]);
    let e = Engine::new(
        "e",
        vec![a],
        out.with_default(Some(3.5)),
        &["if a is mid then o is t"],
    )
    .unwrap();
    assert_eq!(
        e.infer(&[9.0]).unwrap(),
        Inference {
            value: 3.5,
            fired: false
        }
    );
    assert!(e.infer(&[5.0]).unwrap().fired);
}

#[test]
fn builder_rejects_bad_rules() {
    let e = small();
    let (a, o) = (e.inputs()[0].clone(), e.output().clone());
    for (rule, msg) in [
        ("if a is lo or a is hi then o is n", "`or`"),
        ("if a is very lo then o is n", "hedge `very`"),
        ("if a is lo then o is n with 0.5", "weights"),
        ("if b is lo then o is n", "unknown input variable `b`"),
        ("if a is mid then o is n", "has no term `mid`"),
        ("if a is lo then o is z", "has no term `z`"),
        ("if a is lo then q is n", "unknown output variable `q`"),
        ("if a is lo", "expected `then`"),
    ] {
        let err = Engine::new("e", vec![a.clone()], o.clone(), &[rule]).unwrap_err();
        assert!(err.to_string().contains(msg), "{rule}: {err}");
    }
    assert!(Engine::new("e", vec![a], o, &[]).is_err());
}

/// The same-bits fast path (small scratch, sparse memberships, only the rules that can
/// fire) gives the general path's bits, and `infer_unchecked` (the closed-form centroid
/// where the output has the structure, else that same path) is within 1e-12 of the
/// output range: the shipped controllers (hand and tuned), an engine with rules
/// off the first input and a repeated antecedent, inputs past the ranges, on the term
/// corners, and NaN.
#[test]
fn fast_paths_match_the_general_path() {
    // The Python package's tuned preset, when the crate sits in the repository.
    let preset = |f: &str| {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../truck_env/presets/tuned/");
        std::fs::read_to_string(format!("{dir}{f}"))
            .ok()
            .and_then(|t| Engine::from_fll(&t).ok())
    };
    let odd = {
        let a = InputVariable::new(
            "a",
            (-5.0, 5.0),
            vec![
                Term::trapezoid("lo", -5.0, -5.0, -1.0, 0.5).unwrap(),
                Term::triangle("mid", -2.0, 0.0, 2.0).unwrap(),
                Term::trapezoid("hi", -0.5, 1.0, 5.0, 5.0).unwrap(),
            ],
        )
        .unwrap();
        let b = InputVariable::new(
            "b",
            (0.0, 1.0),
            vec![
                Term::triangle("s", 0.0, 0.0, 0.7).unwrap(),
                Term::triangle("l", 0.2, 1.0, 1.0).unwrap(),
            ],
        )
        .unwrap();
        let o = OutputVariable::new(
            "o",
            (-2.0, 2.0),
            vec![
                Term::triangle("n", -3.0, -1.0, 0.5).unwrap(),
                Term::trapezoid("z", -1.0, -0.2, 0.2, 1.0).unwrap(),
                Term::triangle("p", -0.5, 1.0, 3.0).unwrap(),
            ],
        )
        .unwrap();
        Engine::new(
            "odd",
            vec![a, b],
            o,
            &[
                "if a is lo and b is s then o is n",
                "if b is l then o is p",
                "if a is mid and a is hi then o is z",
                "if b is s and a is mid then o is z",
                "if a is hi then o is p",
            ],
        )
        .unwrap()
    };
    let mut engines = vec![
        crate::control::default_flc_t(),
        crate::control::default_flc_c(),
        odd,
    ];
    engines.extend(preset("flc_t.fll"));
    engines.extend(preset("flc_c.fll"));
    let mut state = 0x5851_f42d_4c95_7f2du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for e in &engines {
        let corners: Vec<Vec<f64>> = e
            .inputs()
            .iter()
            .map(|v| {
                v.terms()
                    .iter()
                    .flat_map(|t| t.shape().points())
                    .chain([v.range().0, v.range().1, f64::NAN, 1e300, -1e300])
                    .collect()
            })
            .collect();
        let mut checked = 0;
        for k in 0..40_000 {
            let x: Vec<f64> = e
                .inputs()
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let (lo, hi) = v.range();
                    if k % 5 == 0 {
                        corners[i][(rnd() * corners[i].len() as f64) as usize]
                    } else {
                        lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * rnd()
                    }
                })
                .collect();
            let (f, g) = (e.infer_same_bits(&x), e.infer_general(&x));
            assert_eq!(f.fired, g.fired, "{} at {x:?}", e.name());
            assert_eq!(
                f.value.to_bits(),
                g.value.to_bits(),
                "{} at {x:?}",
                e.name()
            );
            // The closed-form centroid (engines with the structure): within 1e-12 of the
            // output range; without it, infer_unchecked is the same-bits path.
            let u = e.infer_unchecked(&x);
            assert_eq!(u.fired, g.fired, "{} at {x:?}", e.name());
            if e.compiled.fast_out.is_some() {
                let (lo, hi) = e.output().range();
                assert!(
                    (u.value - g.value).abs() <= 1e-12 * (hi - lo),
                    "{} at {x:?}: {} vs {}",
                    e.name(),
                    u.value,
                    g.value
                );
            } else {
                assert_eq!(
                    u.value.to_bits(),
                    g.value.to_bits(),
                    "{} at {x:?}",
                    e.name()
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 40_000);
    }
}

/// An engine with the direct path but more output terms than the small path's scratch holds:
/// where nothing fires (between the input terms), `infer_block` falls back as
/// `infer_unchecked` does (the general path) instead of indexing past the small scratch.
#[test]
fn infer_block_falls_back_as_infer_unchecked_on_large_direct_engines() {
    let terms = |p: &str, n: usize, step: f64, w: f64| -> Vec<Term> {
        (0..n)
            .map(|k| {
                let a = step * k as f64;
                Term::triangle(&format!("{p}{k}"), a, a + 0.5 * w, a + w).unwrap()
            })
            .collect()
    };
    let x = InputVariable::new("x", (0.0, 100.0), terms("i", 10, 10.0, 4.0)).unwrap();
    let o = OutputVariable::new("o", (0.0, 11.0), terms("o", 10, 1.0, 2.0)).unwrap();
    let rules: Vec<String> = (0..10)
        .map(|k| format!("if x is i{k} then o is o{k}"))
        .collect();
    let rules: Vec<&str> = rules.iter().map(String::as_str).collect();
    let e = Engine::new("large", vec![x], o, &rules).unwrap();
    assert!(e.compiled.direct.is_some() && !e.is_small());
    let xs: Vec<f64> = (0..=4000).map(|k| -1.0 + k as f64 * 0.0255).collect();
    let mut out = vec![0.0; xs.len()];
    e.infer_block(&xs, &mut out);
    let mut unfired = 0;
    for (x, o) in xs.iter().zip(&out) {
        let want = e.infer_unchecked(&[*x]);
        assert_eq!(o.to_bits(), want.value.to_bits(), "x {x}");
        unfired += usize::from(!want.fired);
    }
    assert!(unfired > 1000, "{unfired} rows without a firing rule");
}

#[test]
fn engine_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Engine>();
}

#[test]
fn term_points_round_trip_and_are_checked() {
    let files = [
        include_str!("../../controllers/flc_t.fll"),
        include_str!("../../controllers/flc_c.fll"),
    ];
    for text in files {
        let e = Engine::from_fll(text).unwrap();
        let tp = e.term_points();
        let pts: Vec<Vec<f64>> = tp.iter().map(|t| t.points.clone()).collect();
        assert_eq!(e.with_term_points(&pts).unwrap(), e);
        let mut moved = pts.clone();
        moved[0] = moved[0].iter().map(|v| v + 0.5).collect();
        let m = e.with_term_points(&moved).unwrap();
        assert_eq!(m.term_points()[0].points, moved[0]);
        assert_eq!(m.rules(), e.rules());
        let mut bad = pts.clone();
        bad[1].reverse();
        assert!(matches!(e.with_term_points(&bad), Err(Error::Engine(_))));
        assert!(e.with_term_points(&pts[1..]).is_err());
        let mut short = pts.clone();
        short[0].pop();
        assert!(e.with_term_points(&short).is_err());
    }
}
