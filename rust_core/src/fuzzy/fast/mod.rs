//! The compiled fast path of [`super::Engine::infer_unchecked`], for engines with the common
//! structure (the shipped FLC_C and FLC_T have it). Detected once, when the engine is built.
//!
//! **Inputs: sparse memberships (same bits).** An input whose terms never put more than
//! three supports over one point (checked on the cells between the sorted support ends) gets
//! a lookup table: the cell of `x` (a branch-free count over at most 16 sorted ends, a binary
//! search beyond) names the at most three terms that can be positive there, and only those are
//! evaluated, with the same [`super::membership`]. Every other membership is exactly 0, as
//! the general path computes it, so the memberships, the firing strengths and the clip levels
//! are bit for bit the general path's (min and max are exact and order-free). An input
//! without the structure evaluates all its terms.
//!
//! **Output: the centroid in closed form (not the same bits).** If no point of the output
//! range is inside the supports of three output terms, the
//! aggregate `max_t min(h_t, mu_t)` is, by inclusion-exclusion, the sum of the clipped terms
//! less, for each overlapping pair, `min(h_i, h_j, mu_i, mu_j)`. Each clipped term is a
//! trapezoid in closed form (corners `a, a + h (b - a), d - h (d - c), d`, clamped to the
//! range for a term that reaches past it); each pair's
//! `min(mu_i, mu_j)` is a quasi-concave polyline built when the engine is, cut at the level
//! `min(h_i, h_j)` in closed form. No break sorting, no envelope walk. The result is the
//! exact centroid up to rounding, like the general path's, but the rounding differs: the two
//! agree within 1e-12 of the output range (the tests in `tests`). An aggregate with a tiny or
//! non-finite area (below [`TINY_AREA`]) is redone with the general path's centroid.
//!
//! **The direct path.** With every input sparse and the closed-form output, a table by the
//! combination of the inputs' cells ([`Direct`]) names the rules that can fire there, their
//! consequents and the overlapping pairs among them; a row then evaluates at most three
//! memberships per input (the general path's bits), those rules, and the closed-form centroid
//! over those consequents only.
//!
//! Here: the tables (built with the engine); `row`: the row paths that
//! [`super::Engine::infer_unchecked`] dispatches to (the direct path's entry, the small-scratch
//! path); `block`: the direct path over a block of rows, eight lanes at a time
//! ([`super::Engine::infer_block`]; the row path's bits).

mod block;
mod row;

pub(super) use block::Block;

/// The most candidate terms per input cell for the sparse-membership lookup.
const CANDS: usize = 3;
/// "No term" in a candidate slot.
pub(super) const NONE: u16 = u16::MAX;
/// Aggregates with less area than this (or a non-finite area or moment) take the general
/// path: their area and moment are near the subnormals, where the relative rounding of the
/// two methods is no longer comparable.
const TINY_AREA: f64 = 1e-250;
/// Output ranges and terms with a coordinate beyond this take the general path (which
/// rescales moments that overflow).
const MAX_COORD: f64 = 1e100;

/// One input's candidate table: `ends` sorted unique support ends; cell `k` (the number of
/// ends `<= x`) lists the terms (global indices) that can be positive in it.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SparseInput {
    ends: Vec<f64>,
    cands: Vec<[u16; CANDS]>,
}

impl SparseInput {
    /// The table for the terms `points` (global indices from `first`), if no cell has more
    /// than [`CANDS`] candidates.
    pub(super) fn new(points: &[[f64; 4]], first: usize) -> Option<SparseInput> {
        let mut ends: Vec<f64> = points.iter().flat_map(|p| [p[0], p[3]]).collect();
        ends.sort_by(f64::total_cmp);
        ends.dedup();
        let mut cands = Vec::with_capacity(ends.len() + 1);
        for k in 0..=ends.len() {
            // Cell k is [lo, hi): lo = ends[k - 1] (or -inf), hi = ends[k] (or +inf).
            let lo = if k == 0 {
                f64::NEG_INFINITY
            } else {
                ends[k - 1]
            };
            let hi = ends.get(k).copied().unwrap_or(f64::INFINITY);
            let mut c = [NONE; CANDS];
            let mut n = 0;
            for (t, &[a, b, cc, d]) in points.iter().enumerate() {
                // Positive on (a, d), at a if a == b, at d if c == d.
                let open = a < hi && d > lo;
                let at_a = a == b && lo <= a && a < hi;
                let at_d = cc == d && lo <= d && d < hi;
                if open || at_a || at_d {
                    if n == CANDS {
                        return None;
                    }
                    c[n] = (first + t) as u16;
                    n += 1;
                }
            }
            cands.push(c);
        }
        Some(SparseInput { ends, cands })
    }

    /// The candidate terms for `x` (already clamped; NaN gives some cell, whose terms then
    /// have membership 0 as everywhere).
    #[inline(always)]
    pub(super) fn cands(&self, x: f64) -> &[u16; CANDS] {
        &self.cands[self.cell(x)]
    }

    /// The cell of `x`: the number of ends `<= x`.
    #[inline(always)]
    fn cell(&self, x: f64) -> usize {
        if self.ends.len() <= 16 {
            self.ends.iter().map(|&e| (e <= x) as usize).sum::<usize>()
        } else {
            self.ends.partition_point(|&e| e <= x)
        }
    }
}

/// A clipped output term: its corners and the two edge widths; a term reaching past the
/// output range (`cut`) also keeps the range and its edges' slopes (0 for a vertical edge).
#[derive(Clone, Copy, Debug, PartialEq)]
struct OutTerm {
    a: f64,
    d: f64,
    ba: f64,
    dc: f64,
    cut: bool,
    sl: f64,
    sr: f64,
    lo: f64,
    hi: f64,
}

impl OutTerm {
    /// Area and moment over the output range of `min(h, mu)` for `0 <= h <= 1` (0 and 0 for
    /// `h = 0`).
    #[inline(always)]
    fn clipped(&self, h: f64) -> (f64, f64) {
        if self.cut {
            return self.clipped_cut(h);
        }
        let t = self;
        let yl = t.a + h * t.ba;
        let yr = t.d - h * t.dc;
        let (wl, wm, wr) = (yl - t.a, yr - yl, t.d - yr);
        (
            h * (0.5 * (wl + wr) + wm),
            h * (SIXTH * (wl * (t.a + 2.0 * yl) + wr * (2.0 * yr + t.d)) + wm * (0.5 * (yl + yr))),
        )
    }

    /// [`OutTerm::clipped`] for a term past the range: every corner clamped to it, each edge
    /// integrated between its clamped ends.
    fn clipped_cut(&self, h: f64) -> (f64, f64) {
        let t = self;
        let yl = t.a + h * t.ba;
        let yr = t.d - h * t.dc;
        let c = |v: f64| v.clamp(t.lo, t.hi);
        let (pa, pl, pr, pd) = (c(t.a), c(yl), c(yr), c(t.d));
        let gl = |y: f64| ((y - t.a) * t.sl).min(h);
        let gr = |y: f64| ((t.d - y) * t.sr).min(h);
        let (a1, m1) = piece(pa, pl, gl(pa), gl(pl));
        let (a3, m3) = piece(pr, pd, gr(pr), gr(pd));
        let w = pr - pl;
        (a1 + a3 + h * w, m1 + m3 + h * w * (0.5 * (pl + pr)))
    }
}

/// `min(mu_i, mu_j)` of an overlapping pair as a polyline `(y, g)`: `g` rises (not strictly)
/// to `peak` at vertex `top`, then falls; vertical edges are two vertices with the same `y`.
/// `cum[k]` is the area and moment from vertex 0 to `k`, `rcum[k]` from `k` to the end.
#[derive(Clone, Debug, PartialEq)]
struct Pair {
    i: u16,
    j: u16,
    y: Vec<f64>,
    g: Vec<f64>,
    top: usize,
    peak: f64,
    /// Per segment k (vertices k, k + 1): `dy / dg` (0 for a flat one, never used).
    inv: Vec<f64>,
    cum: Vec<(f64, f64)>,
    rcum: Vec<(f64, f64)>,
}

/// Area and first moment of the linear function through `(y0, g0)` and `(y1, g1)`.
#[inline(always)]
fn piece(y0: f64, y1: f64, g0: f64, g1: f64) -> (f64, f64) {
    let w = y1 - y0;
    (
        0.5 * w * (g0 + g1),
        SIXTH * w * (y0 * (2.0 * g0 + g1) + y1 * (g0 + 2.0 * g1)),
    )
}

/// 1/6, rounded (the fast path multiplies where the general path divides).
const SIXTH: f64 = 1.0 / 6.0;

impl Pair {
    /// The pair's polyline over the intersection of the supports and `[lo, hi]` (a cut end
    /// is a vertical edge).
    fn new(i: usize, j: usize, p: &[f64; 4], q: &[f64; 4], lo: f64, hi: f64) -> Option<Pair> {
        let (lo, hi) = (p[0].max(q[0]).max(lo), p[3].min(q[3]).min(hi));
        if lo >= hi {
            return None;
        }
        // Every corner inside, and every crossing of two edges' lines.
        let lines = |r: &[f64; 4]| {
            let mut v = Vec::new();
            if r[1] > r[0] {
                v.push((r[0], r[1], true));
            }
            if r[3] > r[2] {
                v.push((r[2], r[3], false));
            }
            v
        };
        let mut ys: Vec<f64> = p
            .iter()
            .chain(q)
            .copied()
            .filter(|&y| y > lo && y < hi)
            .collect();
        ys.push(lo);
        ys.push(hi);
        for &(a0, a1, ua) in &lines(p) {
            for &(b0, b1, ub) in &lines(q) {
                // f(y) = (y - a0) / (a1 - a0) or (a1 - y) / (a1 - a0); same for g; solve f = g.
                let (sa, ia) = if ua {
                    (1.0 / (a1 - a0), -a0 / (a1 - a0))
                } else {
                    (-1.0 / (a1 - a0), a1 / (a1 - a0))
                };
                let (sb, ib) = if ub {
                    (1.0 / (b1 - b0), -b0 / (b1 - b0))
                } else {
                    (-1.0 / (b1 - b0), b1 / (b1 - b0))
                };
                if sa != sb {
                    let y = (ib - ia) / (sa - sb);
                    if y > lo && y < hi {
                        ys.push(y);
                    }
                }
            }
        }
        ys.sort_by(f64::total_cmp);
        ys.dedup();
        // One-sided limits at each point (memberships jump only at vertical edges).
        let mu_l = |r: &[f64; 4], y: f64| {
            // Limit from the left.
            let [a, b, c, d] = *r;
            if y <= a || y > d {
                0.0
            } else if y <= b {
                (y - a) / (b - a)
            } else if y <= c {
                1.0
            } else {
                (d - y) / (d - c)
            }
        };
        let mu_r = |r: &[f64; 4], y: f64| {
            let [a, b, c, d] = *r;
            if y < a || y >= d {
                0.0
            } else if y < b {
                (y - a) / (b - a)
            } else if y < c {
                1.0
            } else {
                (d - y) / (d - c)
            }
        };
        let (mut y, mut g) = (Vec::new(), Vec::new());
        for (k, &v) in ys.iter().enumerate() {
            let l = if k == 0 {
                0.0
            } else {
                mu_l(p, v).min(mu_l(q, v))
            };
            let r = if k + 1 == ys.len() {
                0.0
            } else {
                mu_r(p, v).min(mu_r(q, v))
            };
            y.push(v);
            g.push(l);
            if r != l {
                y.push(v);
                g.push(r);
            }
        }
        // Quasi-concave: non-decreasing to the peak, then non-increasing.
        let top = (0..g.len()).fold(0, |m, k| if g[k] > g[m] { k } else { m });
        let peak = g[top];
        let rising = g[..=top].windows(2).all(|w| w[0] <= w[1]);
        let falling = g[top..].windows(2).all(|w| w[0] >= w[1]);
        if !(rising && falling && peak > 0.0) {
            return None;
        }
        let n = y.len();
        let mut cum = vec![(0.0, 0.0); n];
        for k in 1..n {
            let (da, dm) = piece(y[k - 1], y[k], g[k - 1], g[k]);
            cum[k] = (cum[k - 1].0 + da, cum[k - 1].1 + dm);
        }
        let mut rcum = vec![(0.0, 0.0); n];
        for k in (0..n - 1).rev() {
            let (da, dm) = piece(y[k], y[k + 1], g[k], g[k + 1]);
            rcum[k] = (rcum[k + 1].0 + da, rcum[k + 1].1 + dm);
        }
        if cum
            .iter()
            .chain(&rcum)
            .any(|&(a, m)| !(a.is_finite() && m.is_finite()))
        {
            return None;
        }
        let inv = (0..n - 1)
            .map(|k| {
                let dg = g[k + 1] - g[k];
                if dg == 0.0 {
                    0.0
                } else {
                    (y[k + 1] - y[k]) / dg
                }
            })
            .collect();
        Some(Pair {
            inv,
            i: i as u16,
            j: j as u16,
            y,
            g,
            top,
            peak,
            cum,
            rcum,
        })
    }

    /// Area and moment of `min(h, g)`.
    #[inline]
    fn clipped(&self, h: f64) -> (f64, f64) {
        if h >= self.peak {
            return self.cum[self.y.len() - 1];
        }
        let (y, g) = (&self.y, &self.g);
        // Left: the first vertex with g >= h (k >= 1, since g[0] = 0 < h).
        let mut k = 1;
        while g[k] < h {
            k += 1;
        }
        let yl = y[k - 1] + (h - g[k - 1]) * self.inv[k - 1];
        let (pa, pm) = piece(y[k - 1], yl, g[k - 1], h);
        let (la, lm) = (self.cum[k - 1].0 + pa, self.cum[k - 1].1 + pm);
        // Right: the last vertex with g >= h.
        let mut m = y.len() - 2;
        while g[m] < h {
            m -= 1;
        }
        let yr = y[m + 1] + (h - g[m + 1]) * self.inv[m];
        let (qa, qm) = piece(yr, y[m + 1], h, g[m + 1]);
        let (ra, rm) = (self.rcum[m + 1].0 + qa, self.rcum[m + 1].1 + qm);
        let w = yr - yl;
        (la + ra + h * w, lm + rm + h * w * (0.5 * (yl + yr)))
    }
}

/// The closed-form centroid's compiled output.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct FastOutput {
    terms: Vec<OutTerm>,
    pairs: Vec<Pair>,
    lo: f64,
    hi: f64,
}

impl FastOutput {
    /// The compiled form, if every term lies inside `[lo, hi]` and no point is inside three
    /// terms' supports.
    pub(super) fn new(points: &[[f64; 4]], lo: f64, hi: f64) -> Option<FastOutput> {
        // Moments of coordinates beyond this could overflow: the general path scales those.
        let big = |v: f64| v.is_nan() || v.abs() > MAX_COORD;
        if big(lo) || big(hi) || points.iter().flatten().any(|&v| big(v)) {
            return None;
        }
        let n = points.len();
        // Supports cut to the range.
        let l = |i: usize| points[i][0].max(lo);
        let r = |i: usize| points[i][3].min(hi);
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    if l(i).max(l(j)).max(l(k)) < r(i).min(r(j)).min(r(k)) {
                        return None;
                    }
                }
            }
        }
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if l(i).max(l(j)) < r(i).min(r(j)) {
                    pairs.push(Pair::new(i, j, &points[i], &points[j], lo, hi)?);
                }
            }
        }
        let inv = |w: f64| if w > 0.0 { 1.0 / w } else { 0.0 };
        let terms = points
            .iter()
            .map(|&[a, b, c, d]| OutTerm {
                a,
                d,
                ba: b - a,
                dc: d - c,
                cut: a < lo || d > hi,
                sl: inv(b - a),
                sr: inv(d - c),
                lo,
                hi,
            })
            .collect();
        Some(FastOutput {
            terms,
            pairs,
            lo,
            hi,
        })
    }

    /// The centroid `moment / area` within the output range; `None` when the area is too
    /// small to trust or either sum is not finite.
    #[inline(always)]
    fn finish(&self, area: f64, moment: f64) -> Option<f64> {
        if area >= TINY_AREA && area.is_finite() && moment.is_finite() {
            Some((moment / area).clamp(self.lo, self.hi))
        } else {
            None
        }
    }

    /// [`FastOutput::centroid`] for the terms `outs` with clip levels `h` (slot by slot) and
    /// the overlapping pairs `pairs` among them (slots and pair index).
    #[inline(always)]
    fn centroid_sparse(&self, outs: &[u16], h: &[f64], pairs: &[(u8, u8, u16)]) -> Option<f64> {
        let (mut area, mut moment) = (0.0f64, 0.0f64);
        for (&o, &h) in outs.iter().zip(h) {
            let (da, dm) = self.terms[o as usize].clipped(h.min(1.0));
            area += da;
            moment += dm;
        }
        for &(i, j, k) in pairs {
            let (hi_, hj) = (h[i as usize], h[j as usize]);
            if hi_ > 0.0 && hj > 0.0 {
                let (da, dm) = self.pairs[k as usize].clipped(hi_.min(hj).min(1.0));
                area -= da;
                moment -= dm;
            }
        }
        self.finish(area, moment)
    }

    /// The centroid for the clip levels `heights` (one per term, `<= 1`, 0 for a term that
    /// did not fire); `None` if nothing fired or the area is too small to trust (the caller
    /// then takes the general path).
    #[inline]
    pub(super) fn centroid(&self, heights: &[f64]) -> Option<f64> {
        let (mut area, mut moment) = (0.0f64, 0.0f64);
        for (t, &h) in self.terms.iter().zip(heights) {
            if h > 0.0 {
                let (da, dm) = t.clipped(h.min(1.0));
                area += da;
                moment += dm;
            }
        }
        for p in &self.pairs {
            let (hi_, hj) = (heights[p.i as usize], heights[p.j as usize]);
            if hi_ > 0.0 && hj > 0.0 {
                let (da, dm) = p.clipped(hi_.min(hj).min(1.0));
                area -= da;
                moment -= dm;
            }
        }
        self.finish(area, moment)
    }
}

/// Inputs the direct path handles at most.
const DIRECT_INPUTS: usize = 4;
/// Most cell combinations (the product of the inputs' cell counts) the direct path tables.
const DIRECT_COMBOS: usize = 4096;
/// Most rules and distinct consequents one cell combination may have.
const DIRECT_RULES: usize = 16;
const DIRECT_OUTS: usize = 8;

/// One rule that can fire in a cell combination: its antecedents as slots (`CANDS i + s`: input
/// `i`'s candidate `s`) and its consequent as a slot in the combination's `outs`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DirectRule {
    ante: [u8; DIRECT_INPUTS],
    n_ante: u8,
    out: u8,
}

/// What can fire in one combination of input cells.
#[derive(Clone, Debug, PartialEq)]
struct Combo {
    rules: Vec<DirectRule>,
    /// The distinct consequents (output term indices).
    outs: Vec<u16>,
    /// Overlapping pairs among `outs`: (slot, slot, index in `FastOutput::pairs`).
    pairs: Vec<(u8, u8, u16)>,
}

/// The direct path: for engines whose every input is sparse and whose output has the
/// closed-form centroid, a table from the combination of input cells to the rules that can
/// fire there, their consequents and the overlapping pairs among those. Per call: the cells,
/// at most three memberships per input (the general path's bits), the rules of the
/// combination, the closed-form centroid over its consequents only.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Direct {
    stride: Vec<usize>,
    combos: Vec<Combo>,
}

impl Direct {
    /// `rules`: per rule its antecedents (input, global term) and its consequent.
    pub(super) fn new(
        sparse: &[Option<SparseInput>],
        rules: &[(Vec<(usize, usize)>, usize)],
        out: &FastOutput,
    ) -> Option<Direct> {
        if sparse.len() > DIRECT_INPUTS {
            return None;
        }
        let sp: Vec<&SparseInput> = sparse.iter().map(|s| s.as_ref()).collect::<Option<_>>()?;
        let mut stride = Vec::with_capacity(sp.len());
        let mut total = 1usize;
        for s in &sp {
            stride.push(total);
            total = total.checked_mul(s.cands.len())?;
            if total > DIRECT_COMBOS {
                return None;
            }
        }
        let mut combos = Vec::with_capacity(total);
        for idx in 0..total {
            let cells: Vec<&[u16; CANDS]> = sp
                .iter()
                .zip(&stride)
                .map(|(s, &st)| &s.cands[(idx / st) % s.cands.len()])
                .collect();
            let mut c = Combo {
                rules: Vec::new(),
                outs: Vec::new(),
                pairs: Vec::new(),
            };
            'rule: for (ante, cons) in rules {
                let mut r = DirectRule {
                    ante: [0; DIRECT_INPUTS],
                    n_ante: 0,
                    out: 0,
                };
                let mut slots = Vec::new();
                for &(vi, g) in ante {
                    match cells[vi].iter().position(|&t| t as usize == g) {
                        Some(s) => slots.push((CANDS * vi + s) as u8),
                        None => continue 'rule,
                    }
                }
                // Duplicates change nothing (min is idempotent); keep at most one per input
                // slot so that the antecedents fit.
                slots.sort_unstable();
                slots.dedup();
                if slots.len() > DIRECT_INPUTS {
                    return None;
                }
                r.ante[..slots.len()].copy_from_slice(&slots);
                r.n_ante = slots.len() as u8;
                let o = match c.outs.iter().position(|&o| o as usize == *cons) {
                    Some(o) => o,
                    None => {
                        c.outs.push(*cons as u16);
                        c.outs.len() - 1
                    }
                };
                r.out = o as u8;
                c.rules.push(r);
            }
            if c.rules.len() > DIRECT_RULES || c.outs.len() > DIRECT_OUTS {
                return None;
            }
            for (k, p) in out.pairs.iter().enumerate() {
                let si = c.outs.iter().position(|&o| o == p.i);
                let sj = c.outs.iter().position(|&o| o == p.j);
                if let (Some(si), Some(sj)) = (si, sj) {
                    c.pairs.push((si as u8, sj as u8, k as u16));
                }
            }
            combos.push(c);
        }
        Some(Direct { stride, combos })
    }

    /// The centroid, or `None` if nothing fired or the area is too small (the caller then
    /// takes another path). `inputs` are clamped here to `ranges`.
    #[inline(always)]
    pub(super) fn infer(
        &self,
        sparse: &[Option<SparseInput>],
        ranges: &[(f64, f64, usize, usize)],
        in_points: &[[f64; 4]],
        out: &FastOutput,
        inputs: &[f64],
    ) -> Option<f64> {
        let mut cm = [0.0f64; CANDS * DIRECT_INPUTS];
        let mut idx = 0usize;
        for (i, (s, &(lo, hi, _, _))) in sparse.iter().zip(ranges).enumerate() {
            // Every input is sparse (checked when built).
            let Some(s) = s else { return None };
            let x = inputs[i].clamp(lo, hi);
            let k = s.cell(x);
            idx += k * self.stride[i];
            for (m, &t) in cm[CANDS * i..CANDS * (i + 1)].iter_mut().zip(&s.cands[k]) {
                if t != NONE {
                    *m = super::membership(&in_points[t as usize], x);
                }
            }
        }
        let c = &self.combos[idx];
        let mut h = [0.0f64; DIRECT_OUTS];
        for r in &c.rules {
            let mut s = 1.0f64;
            for &a in &r.ante[..r.n_ante as usize] {
                let m = cm[a as usize];
                s = if m < s { m } else { s };
            }
            let o = &mut h[r.out as usize];
            *o = if s > *o { s } else { *o };
        }
        out.centroid_sparse(&c.outs, &h, &c.pairs)
    }
}

#[cfg(test)]
mod tests;
