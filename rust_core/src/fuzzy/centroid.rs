//! The exact centroid of a Mamdani aggregate made of clipped triangles and trapezoids.
//!
//! Each term with clip level `h > 0` contributes `min(h, mu(y))`, itself a trapezoid of height
//! `h` with corners `a, a + h (b - a), d - h (d - c), d`. The aggregate is the upper envelope
//! (max) of these over the output range `[lo, hi]`: piecewise linear. We cut `[lo, hi]` at
//! every corner of every clipped term; inside each elementary interval every term is a single
//! line, and the envelope of those lines is walked from left to right, switching line at each
//! crossing. Each linear piece is integrated analytically (area and first moment), so the
//! result is exact up to rounding. Vertical edges (shoulders, `a == b`) need no special care:
//! a line is chosen from the piece that contains the interval's midpoint.

use super::{membership, OutputVariable, MAX_OUTPUT_TERMS};

const MAX_BREAKS: usize = 4 * MAX_OUTPUT_TERMS + 2;

/// Area and first moment of the linear function through `(y0, g0)` and `(y1, g1)` on
/// `[y0, y1]`.
#[inline(always)]
fn piece(y0: f64, y1: f64, g0: f64, g1: f64) -> (f64, f64) {
    let w = y1 - y0;
    (
        0.5 * w * (g0 + g1),
        w / 6.0 * (y0 * (2.0 * g0 + g1) + y1 * (g0 + 2.0 * g1)),
    )
}

/// The centroid over `[lo, hi]` of `max_t min(heights[t], mu_t(y))`, where `points[t]` are
/// term `t`'s corners `[a, b, c, d]`. `None` if the aggregate has no area in `[lo, hi]`.
/// `heights` may be shorter than `points` (missing levels are 0); at most
/// [`MAX_OUTPUT_TERMS`] terms are considered.
///
/// The result is always finite and inside `[lo, hi]`. With huge ranges (widths beyond about
/// 1e154) the moment overflows; the integration is then redone on the points scaled by a power
/// of two (exact), so such engines get the same centroid they would have in exact arithmetic
/// instead of NaN. Ordinary ranges take the direct path only.
pub fn centroid(points: &[[f64; 4]], heights: &[f64], lo: f64, hi: f64) -> Option<f64> {
    centroid_cap::<MAX_OUTPUT_TERMS, MAX_BREAKS>(points, heights, lo, hi)
}

/// [`centroid`] with scratch arrays for at most `CAP` terms (`BREAKS >= 4 CAP + 2`): the same
/// arithmetic in the same order, so the same bits, for any `CAP` at least the number of
/// terms given (extra terms are ignored). Small engines use a small `CAP`: the scratch space
/// is then a few hundred bytes instead of about 8 KB to clear per call.
#[inline]
pub(crate) fn centroid_cap<const CAP: usize, const BREAKS: usize>(
    points: &[[f64; 4]],
    heights: &[f64],
    lo: f64,
    hi: f64,
) -> Option<f64> {
    const { assert!(BREAKS >= 4 * CAP + 2 && CAP <= MAX_OUTPUT_TERMS) };
    let (area, moment) = area_moment::<CAP, BREAKS>(points, heights, lo, hi)?;
    if area.is_finite() && moment.is_finite() {
        return (area > 0.0).then(|| (moment / area).clamp(lo, hi));
    }
    // Overflow: scale every coordinate by 2^-k so that all magnitudes are at most 1/2. Scaling
    // by a power of two is exact (underflow only loses widths far below the range's), and the
    // centroid scales with the points.
    let n = points.len().min(heights.len()).min(CAP);
    let mut m = lo.abs().max(hi.abs());
    for p in &points[..n] {
        for v in p {
            m = m.max(v.abs());
        }
    }
    if !m.is_finite() {
        return None;
    }
    let k = m.log2().ceil() as i32 + 1; // m > 1e154 here, so 500 < k <= 1025
    let mut scaled = [[0.0f64; 4]; CAP];
    for (q, p) in scaled.iter_mut().zip(&points[..n]) {
        *q = p.map(|v| mul_pow2(v, -k));
    }
    let (slo, shi) = (mul_pow2(lo, -k), mul_pow2(hi, -k));
    let (area, moment) = area_moment::<CAP, BREAKS>(&scaled[..n], &heights[..n], slo, shi)?;
    if area > 0.0 && area.is_finite() && moment.is_finite() {
        Some(mul_pow2((moment / area).clamp(slo, shi), k).clamp(lo, hi))
    } else {
        None
    }
}

/// `v * 2^e`, exact unless the result under- or overflows (in two factors, so that `2^e`
/// itself never overflows for `|e| <= 2000`).
#[inline]
fn mul_pow2(v: f64, e: i32) -> f64 {
    let h = e / 2;
    v * 2f64.powi(h) * 2f64.powi(e - h)
}

/// Area and first moment of the aggregate over `[lo, hi]`; `None` if no term is active.
#[inline]
fn area_moment<const CAP: usize, const BREAKS: usize>(
    points: &[[f64; 4]],
    heights: &[f64],
    lo: f64,
    hi: f64,
) -> Option<(f64, f64)> {
    // Active clipped terms: corners q0..q3, height h, original corners p.
    let mut q = [[0.0f64; 4]; CAP];
    let mut p = [[0.0f64; 4]; CAP];
    let mut h = [0.0f64; CAP];
    let mut n = 0usize;
    let mut breaks = [0.0f64; BREAKS];
    breaks[0] = lo;
    breaks[1] = hi;
    let mut nb = 2usize;
    for (pt, &ht) in points.iter().zip(heights).take(CAP) {
        // Skips 0, negatives and NaN alike.
        if ht.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let ht = ht.min(1.0);
        let [a, b, c, d] = *pt;
        if d <= lo || a >= hi {
            continue;
        }
        let qq = [a, a + ht * (b - a), d - ht * (d - c), d];
        for &v in &qq {
            if v > lo && v < hi {
                breaks[nb] = v;
                nb += 1;
            }
        }
        q[n] = qq;
        p[n] = *pt;
        h[n] = ht;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let breaks = &mut breaks[..nb];
    sort_breaks(breaks);

    let mut area = 0.0f64;
    let mut moment = 0.0f64;
    let mut lu = [0.0f64; CAP];
    let mut lv = [0.0f64; CAP];
    for w in breaks.windows(2) {
        let (u, v) = (w[0], w[1]);
        if v <= u {
            continue;
        }
        let m = 0.5 * (u + v);
        let mut k = 0usize;
        for j in 0..n {
            let [q0, q1, q2, q3] = q[j];
            if m <= q0 || m >= q3 {
                continue;
            }
            let [a, b, c, d] = p[j];
            let (fu, fv) = if m < q1 {
                ((u - a) / (b - a), (v - a) / (b - a))
            } else if m <= q2 {
                (h[j], h[j])
            } else {
                ((d - u) / (d - c), (d - v) / (d - c))
            };
            lu[k] = fu;
            lv[k] = fv;
            k += 1;
        }
        match k {
            0 => {}
            1 => {
                let (da, dm) = piece(u, v, lu[0], lv[0]);
                area += da;
                moment += dm;
            }
            _ => {
                let (da, dm) = envelope(u, v, &lu[..k], &lv[..k]);
                area += da;
                moment += dm;
            }
        }
    }
    Some((area, moment))
}

/// Sorts by `f64::total_cmp`. The order is total, so every correct sort gives the same
/// sequence; insertion sort is the fastest for the few dozen points an engine has.
#[inline]
fn sort_breaks(v: &mut [f64]) {
    if v.len() > 48 {
        v.sort_unstable_by(f64::total_cmp);
        return;
    }
    for i in 1..v.len() {
        let x = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].total_cmp(&x) == std::cmp::Ordering::Greater {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = x;
    }
}

/// Area and moment on `[u, v]` of the upper envelope of the lines through `(u, lu[i])` and
/// `(v, lv[i])`.
#[inline]
fn envelope(u: f64, v: f64, lu: &[f64], lv: &[f64]) -> (f64, f64) {
    const TIE: f64 = 1e-12;
    let k = lu.len();
    let w = v - u;
    let at = |i: usize, s: f64| lu[i] + s * (lv[i] - lu[i]);
    let mut s = 0.0f64;
    let mut area = 0.0;
    let mut moment = 0.0;
    // Each pass moves `s` strictly right; there are at most k(k-1)/2 crossings.
    for _ in 0..(k * k + 2) {
        // The highest line at s; ties go to the steeper one (it is higher just after s).
        let mut cur = 0usize;
        let mut best = at(0, s);
        for i in 1..k {
            let f = at(i, s);
            let slope_i = lv[i] - lu[i];
            let slope_c = lv[cur] - lu[cur];
            if f > best + TIE || (f >= best - TIE && slope_i > slope_c) {
                cur = i;
                best = f;
            }
        }
        // The first crossing after s by a steeper line.
        let slope_c = lv[cur] - lu[cur];
        let mut next = 1.0f64;
        for i in 0..k {
            let slope_i = lv[i] - lu[i];
            if slope_i > slope_c {
                let t = (lu[cur] - lu[i]) / (slope_i - slope_c);
                if t > s && t < next {
                    next = t;
                }
            }
        }
        let (da, dm) = piece(u + s * w, u + next * w, at(cur, s), at(cur, next));
        area += da;
        moment += dm;
        if next >= 1.0 {
            break;
        }
        s = next;
    }
    (area, moment)
}

/// A numeric centroid on a uniform grid of `n >= 2` points over the output range (trapezoid
/// rule), for checking [`centroid`]. `None` if the sampled aggregate has no area.
pub fn grid_centroid(output: &OutputVariable, heights: &[f64], n: usize) -> Option<f64> {
    let (lo, hi) = output.range();
    let n = n.max(2);
    let pts: Vec<[f64; 4]> = output.terms().iter().map(|t| t.shape().points()).collect();
    let f = |y: f64| {
        pts.iter()
            .zip(heights)
            .map(|(p, &h)| membership(p, y).min(h))
            .fold(0.0, f64::max)
    };
    let dy = (hi - lo) / (n - 1) as f64;
    let (mut area, mut moment) = (0.0, 0.0);
    for i in 0..n {
        let y = lo + dy * i as f64;
        let wgt = if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
        let g = f(y);
        area += wgt * g;
        moment += wgt * g * y;
    }
    if area > 0.0 {
        Some(moment / area)
    } else {
        None
    }
}

/// Area and first moment (`integral of y A(y) dy`) over `[lo, hi]` of the aggregate
/// `A(y) = max_t min(heights[t], mu_t(y))`: the centroid's denominator and numerator, with the
/// same arithmetic as [`centroid`]. `None` if no term is active. For sound bounds on the
/// centroid over a box of clip levels ([`crate::infeasible::TrackerBound`]).
pub fn area_moment_over(
    points: &[[f64; 4]],
    heights: &[f64],
    lo: f64,
    hi: f64,
) -> Option<(f64, f64)> {
    if points.len() <= 8 {
        area_moment::<8, 34>(points, heights, lo, hi)
    } else {
        area_moment::<MAX_OUTPUT_TERMS, MAX_BREAKS>(points, heights, lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(a: f64, b: f64, c: f64) -> [f64; 4] {
        [a, b, b, c]
    }

    #[test]
    fn insertion_sort_is_the_std_sort() {
        let mut s = 0x243f_6a88_85a3_08d3u64;
        for len in 0..60 {
            let mut v: Vec<f64> = (0..len)
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    [0.0, -0.0, 1.5, -3.0, (s >> 11) as f64 / 1e15][(s % 5) as usize]
                })
                .collect();
            let mut w = v.clone();
            sort_breaks(&mut v);
            w.sort_unstable_by(f64::total_cmp);
            assert_eq!(
                v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                w.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn full_triangle() {
        let c = centroid(&[tri(0.0, 1.0, 3.0)], &[1.0], -10.0, 10.0).unwrap();
        assert!((c - 4.0 / 3.0).abs() < 1e-14);
    }

    #[test]
    fn overlapping_clips_match_hand_result() {
        // Two unit triangles (0,1,2) and (1,2,3), clipped at 1 and 0.5.
        // Aggregate: 0..1 rises to 1, 1..1.5 falls from 1 to 0.5 (first term), then the
        // second term's plateau 0.5 until 2.5, falls to 0 at 3.
        let c = centroid(
            &[tri(0.0, 1.0, 2.0), tri(1.0, 2.0, 3.0)],
            &[1.0, 0.5],
            0.0,
            3.0,
        );
        let pieces = [
            piece(0.0, 1.0, 0.0, 1.0),
            piece(1.0, 1.5, 1.0, 0.5),
            piece(1.5, 2.5, 0.5, 0.5),
            piece(2.5, 3.0, 0.5, 0.0),
        ];
        let a: f64 = pieces.iter().map(|p| p.0).sum();
        let m: f64 = pieces.iter().map(|p| p.1).sum();
        assert!((c.unwrap() - m / a).abs() < 1e-14);
    }

    #[test]
    fn terms_beyond_range_are_cut() {
        // Right half of a symmetric triangle only: centroid of a right triangle at 0..1
        // falling from 1 to 0 is 1/3.
        let c = centroid(&[tri(-1.0, 0.0, 1.0)], &[1.0], 0.0, 5.0).unwrap();
        assert!((c - 1.0 / 3.0).abs() < 1e-14);
        assert_eq!(centroid(&[tri(6.0, 7.0, 8.0)], &[1.0], 0.0, 5.0), None);
        assert_eq!(centroid(&[tri(0.0, 1.0, 2.0)], &[0.0], 0.0, 5.0), None);
    }

    #[test]
    fn shoulders_and_vertical_edges() {
        // Left shoulder (0,0,1,2) clipped at 0.5: rectangle 0..1.5 at 0.5, then falls to 0 at 2.
        let c = centroid(&[[0.0, 0.0, 1.0, 2.0]], &[0.5], -1.0, 4.0).unwrap();
        let p = [piece(0.0, 1.5, 0.5, 0.5), piece(1.5, 2.0, 0.5, 0.0)];
        let exact = (p[0].1 + p[1].1) / (p[0].0 + p[1].0);
        assert!((c - exact).abs() < 1e-14);
    }

    #[test]
    fn many_crossings_match_grid() {
        // Wide overlapping terms so several lines compete in one interval.
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..60 {
            let mut terms = Vec::new();
            let mut hs = Vec::new();
            for _ in 0..6 {
                let mut v = [rnd() * 10.0 - 5.0, rnd() * 10.0 - 5.0, rnd() * 10.0 - 5.0];
                v.sort_by(f64::total_cmp);
                terms.push(super::super::Term::triangle("t", v[0], v[1], v[2] + 0.01).unwrap());
                hs.push(rnd());
            }
            let out = OutputVariable {
                name: "o".into(),
                description: String::new(),
                range: (-4.0, 4.0),
                lock_range: false,
                default: None,
                terms: terms.clone(),
            };
            let pts: Vec<[f64; 4]> = terms.iter().map(|t| t.shape().points()).collect();
            let exact = centroid(&pts, &hs, -4.0, 4.0);
            let grid = grid_centroid(&out, &hs, 100_001);
            match (exact, grid) {
                (Some(e), Some(g)) => assert!((e - g).abs() < 1e-5, "{e} vs {g}"),
                (None, None) => {}
                other => panic!("{other:?}"),
            }
        }
    }
}
