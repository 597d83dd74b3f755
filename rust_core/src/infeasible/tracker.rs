//! A sound bound of a one-input engine's output over an input interval ([`TrackerBound`]):
//! for FLC_C, the steering setpoint mode can produce from a box of hitch angles.

use crate::fuzzy::centroid::area_moment_over;
use crate::fuzzy::Engine;

/// Sound bounds on a one-input engine's output over input intervals: for FLC_C, the steering
/// `theta = FLC_C(gamma)` (before the +-30 clamp) for any `gamma` of an interval.
///
/// The input range is cut into cells of width `1/64`; in each cell every membership lies
/// between its values at the cell's ends and at the term corners inside (terms are piecewise
/// linear), so each rule's strength and each output term's clip level `h_k` lies in a known
/// `[l_k, u_k]`, and the aggregate `A_h` between `A_l` and `A_u` pointwise. The centroid `c*` of
/// `A_h` is the root of `G(c) = integral (y - c) A_h(y) dy`, which decreases in `c`; and
/// `G(c) >= L(c) = integral_{y > c} (y - c) A_l + integral_{y < c} (y - c) A_u`,
/// `G(c) <= U(c)` likewise with `A_l` and `A_u` swapped. So `L(c) > 0` proves `c < c*` and
/// `U(c) < 0` proves `c > c*`: bisection on `L` and `U` (with a margin far above their
/// rounding) bounds `c*` for every input of the cell. If no rule need fire in the cell, the
/// engine's fallback value joins the bound. An interval's bound is the hull of its cells'
/// (a sparse table gives it in constant time).
#[derive(Clone, Debug)]
pub struct TrackerBound {
    in_lo: f64,
    in_hi: f64,
    cells: usize,
    /// `lo[k][i]`: the least lower bound of cells `i .. i + 2^k`; `hi` likewise.
    lo: Vec<Vec<f64>>,
    hi: Vec<Vec<f64>>,
}

/// Cell width of [`TrackerBound`] (exact in binary).
const CELL: f64 = 1.0 / 64.0;
/// Margin on the integrals `L`, `U`: their rounding is under 1e-11 for ranges of hundreds.
const MOMENT_EPS: f64 = 1e-8;

impl TrackerBound {
    /// The bound of `engine` (one input, rules on it alone, as FLC_C). `None` for another
    /// shape.
    pub fn new(engine: &Engine) -> Option<TrackerBound> {
        if engine.inputs().len() != 1 || engine.outputs().len() != 1 {
            return None;
        }
        let (in_lo, in_hi) = engine.inputs()[0].range();
        if !(in_lo.is_finite() && in_hi.is_finite() && in_lo < in_hi) {
            return None;
        }
        let cells = (((in_hi - in_lo) / CELL).ceil() as usize).max(1);
        let mut lo0 = Vec::with_capacity(cells);
        let mut hi0 = Vec::with_capacity(cells);
        for i in 0..cells {
            let g0 = in_lo + i as f64 * CELL;
            let g1 = (in_lo + (i + 1) as f64 * CELL).min(in_hi);
            let (l, h) = cell_bound(engine, g0, g1);
            lo0.push(l);
            hi0.push(h);
        }
        let (mut lo, mut hi) = (vec![lo0], vec![hi0]);
        let mut w = 1usize;
        while 2 * w <= cells {
            let (pl, ph) = (lo.last().unwrap(), hi.last().unwrap());
            let nl: Vec<f64> = (0..=cells - 2 * w).map(|i| pl[i].min(pl[i + w])).collect();
            let nh: Vec<f64> = (0..=cells - 2 * w).map(|i| ph[i].max(ph[i + w])).collect();
            lo.push(nl);
            hi.push(nh);
            w *= 2;
        }
        Some(TrackerBound {
            in_lo,
            in_hi,
            cells,
            lo,
            hi,
        })
    }

    /// `(lo, hi)` such that the engine's output for every input in `[a, b]` (inputs are
    /// clamped to the input range, as the engine does) lies in `[lo, hi]`.
    pub fn bound(&self, a: f64, b: f64) -> (f64, f64) {
        let a = a.clamp(self.in_lo, self.in_hi);
        let b = b.clamp(self.in_lo, self.in_hi).max(a);
        // Cells are closed: a point on a cell edge takes both neighbours.
        let fi = ((a - self.in_lo) / CELL - 1e-9).floor();
        let fj = ((b - self.in_lo) / CELL + 1e-9).floor();
        let i = (fi.max(0.0) as usize).min(self.cells - 1);
        let j = (fj.max(0.0) as usize).min(self.cells - 1);
        let k = (usize::BITS - 1 - (j - i + 1).leading_zeros()) as usize;
        let w = 1usize << k;
        (
            self.lo[k][i].min(self.lo[k][j + 1 - w]),
            self.hi[k][i].max(self.hi[k][j + 1 - w]),
        )
    }
}

/// Bounds of `engine`'s output over inputs `[g0, g1]` (within the input range).
fn cell_bound(engine: &Engine, g0: f64, g1: f64) -> (f64, f64) {
    let input = &engine.inputs()[0];
    let mu: Vec<(f64, f64)> = input
        .terms()
        .iter()
        .map(|t| {
            let mut l = t.membership(g0).min(t.membership(g1));
            let mut h = t.membership(g0).max(t.membership(g1));
            for p in t.shape().points() {
                if p > g0 && p < g1 {
                    l = l.min(t.membership(p));
                    h = h.max(t.membership(p));
                }
            }
            (l, h)
        })
        .collect();
    let out = engine.output();
    let n_out = out.terms().len();
    let (mut lv, mut uv) = (vec![0.0f64; n_out], vec![0.0f64; n_out]);
    for r in engine.rules() {
        let (mut l, mut u) = (1.0f64, 1.0f64);
        for &(_, t) in r.antecedents() {
            l = l.min(mu[t].0);
            u = u.min(mu[t].1);
        }
        let k = r.consequent();
        lv[k] = lv[k].max(l);
        uv[k] = uv[k].max(u);
    }
    let pts: Vec<[f64; 4]> = out.terms().iter().map(|t| t.shape().points()).collect();
    let (ylo, yhi) = out.range();
    let fallback = out.fallback();
    let am = |h: &[f64], a: f64, b: f64| -> (f64, f64) {
        if b <= a {
            return (0.0, 0.0);
        }
        area_moment_over(&pts, h, a, b).unwrap_or((0.0, 0.0))
    };
    let (area_u, _) = am(&uv, ylo, yhi);
    if area_u <= 0.0 {
        return (fallback, fallback);
    }
    let (area_l, _) = am(&lv, ylo, yhi);
    // G(c) >= L(c), G(c) <= U(c).
    let big_l = |c: f64| {
        let (a1, m1) = am(&lv, c, yhi);
        let (a2, m2) = am(&uv, ylo, c);
        (m1 - c * a1) + (m2 - c * a2)
    };
    let big_u = |c: f64| {
        let (a1, m1) = am(&uv, c, yhi);
        let (a2, m2) = am(&lv, ylo, c);
        (m1 - c * a1) + (m2 - c * a2)
    };
    // Lower bound: the largest c found with L(c) > eps (then c < c*).
    let lower = if big_l(ylo) > MOMENT_EPS {
        let (mut a, mut b) = (ylo, yhi);
        for _ in 0..48 {
            let m = 0.5 * (a + b);
            if big_l(m) > MOMENT_EPS {
                a = m;
            } else {
                b = m;
            }
        }
        a
    } else {
        ylo
    };
    let upper = if big_u(yhi) < -MOMENT_EPS {
        let (mut a, mut b) = (ylo, yhi);
        for _ in 0..48 {
            let m = 0.5 * (a + b);
            if big_u(m) < -MOMENT_EPS {
                b = m;
            } else {
                a = m;
            }
        }
        b
    } else {
        yhi
    };
    let (mut lo, mut hi) = (lower.max(ylo), upper.min(yhi));
    // Some input of the cell may fire no rule (or only terms without area): the fallback.
    let maybe_none = area_l <= 0.0 || lv.iter().all(|&l| l <= 0.0);
    if maybe_none {
        lo = lo.min(fallback);
        hi = hi.max(fallback);
    }
    (lo, hi)
}
