//! The direct path of a one-input engine (FLC_C's shape) over a block of rows: the rows of a
//! block are grouped by the cell of their input (a counting sort), and each group runs
//! eight lanes side by side through its cell's plan (its candidates, rules, consequents and
//! overlapping pairs, known for the whole group), in loops without branches that the
//! compiler turns into vector code. The same arithmetic as [`Direct::infer`] row by row, so
//! the same bits.
//!
//! Why the bits are the same: per lane, every value the row path computes is computed by the
//! same IEEE operations in the same order (`min`, `max` and selects are exact), and what a
//! lane computes that the row path does not is left out by a select; the vertex searches of
//! [`Pair::clipped`] become counts, which give the same index on a polyline that rises to its
//! peak and then falls.

use super::{piece, Direct, FastOutput, Pair, SparseInput, CANDS, NONE, SIXTH, TINY_AREA};

/// Rows evaluated side by side.
const W: usize = 8;
/// Rows grouped at a time.
const CHUNK: usize = 64;
/// The most input cells (support ends + 1) the block path takes.
const MAX_CELLS: usize = 33;
/// The most consequents per cell the block path takes.
const MAX_OUTS: usize = 8;

/// A one-input engine's direct path as one plan per input cell.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::fuzzy) struct Block1 {
    lo: f64,
    hi: f64,
    ends: Vec<f64>,
    cells: Vec<Plan>,
    out_lo: f64,
    out_hi: f64,
}

/// What can fire in one input cell: the candidates' points by slot (`None`: an empty slot,
/// membership 0), the rules (antecedent slot, consequent slot), the consequents' clipped
/// trapezoids (`a`, `b - a`, `d`, `d - c`) and the overlapping pairs (slot, slot, polyline),
/// all in the row path's order.
#[derive(Clone, Debug, PartialEq)]
struct Plan {
    cands: [Option<[f64; 4]>; CANDS],
    rules: Vec<(usize, usize)>,
    outs: Vec<[f64; 4]>,
    pairs: Vec<(usize, usize, Pair)>,
}

impl Block1 {
    /// The plans of a one-input direct path, if its output has no term past the range (those
    /// take `clipped_cut`), every rule has one antecedent and the cells fit `MAX_CELLS` and
    /// `MAX_OUTS`.
    pub(in crate::fuzzy) fn new(
        sparse: &SparseInput,
        range: (f64, f64),
        in_points: &[[f64; 4]],
        d: &Direct,
        out: &FastOutput,
    ) -> Option<Block1> {
        let n = sparse.cands.len();
        if d.stride.len() != 1 || d.combos.len() != n || n > MAX_CELLS {
            return None;
        }
        if out.terms.iter().any(|t| t.cut) {
            return None;
        }
        let mut cells = Vec::with_capacity(n);
        for (k, c) in d.combos.iter().enumerate() {
            if c.outs.len() > MAX_OUTS {
                return None;
            }
            let mut cands = [None; CANDS];
            for (s, &t) in sparse.cands[k].iter().enumerate() {
                if t != NONE {
                    cands[s] = Some(in_points[t as usize]);
                }
            }
            let mut rules = Vec::with_capacity(c.rules.len());
            for r in &c.rules {
                let a = r.ante[0] as usize;
                if r.n_ante != 1 || a >= CANDS || cands[a].is_none() {
                    return None;
                }
                rules.push((a, r.out as usize));
            }
            let outs = c
                .outs
                .iter()
                .map(|&t| {
                    let t = &out.terms[t as usize];
                    [t.a, t.ba, t.d, t.dc]
                })
                .collect();
            let pairs = c
                .pairs
                .iter()
                .map(|&(i, j, q)| (i as usize, j as usize, out.pairs[q as usize].clone()))
                .collect();
            cells.push(Plan {
                cands,
                rules,
                outs,
                pairs,
            });
        }
        Some(Block1 {
            lo: range.0,
            hi: range.1,
            ends: sparse.ends.clone(),
            cells,
            out_lo: out.lo,
            out_hi: out.hi,
        })
    }

    /// `out[r]`: [`Direct::infer`] of row `xs[r]` (the same bits); `redo[r]` set where it
    /// gives `None` (nothing fired, or an area too small), for the caller's general path.
    ///
    /// # Panics
    /// If the lengths differ.
    pub(in crate::fuzzy) fn infer_rows(&self, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        assert!(xs.len() == out.len() && xs.len() == redo.len());
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx512bw") {
                // SAFETY: the CPU has the features, checked just above.
                return unsafe { self.rows_avx512(xs, out, redo) };
            }
            if has!("avx2") {
                // SAFETY: as above.
                return unsafe { self.rows_avx2(xs, out, redo) };
            }
        }
        self.rows(xs, out, redo)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
    unsafe fn rows_avx512(&self, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        self.rows(xs, out, redo)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn rows_avx2(&self, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        self.rows(xs, out, redo)
    }

    /// Chunks of rows: their cells, grouped by cell, each group through its plan.
    #[inline(always)]
    fn rows(&self, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        for ((xs, out), redo) in xs
            .chunks(CHUNK)
            .zip(out.chunks_mut(CHUNK))
            .zip(redo.chunks_mut(CHUNK))
        {
            let m = xs.len();
            let mut x = [0.0f64; CHUNK];
            for (v, &s) in x.iter_mut().zip(xs) {
                *v = s.clamp(self.lo, self.hi);
            }
            // The cell: the number of ends <= x (`SparseInput::cell`).
            let mut cell = [0usize; CHUNK];
            if self.ends.len() <= 16 {
                for &e in &self.ends {
                    for r in 0..CHUNK {
                        cell[r] += (e <= x[r]) as usize;
                    }
                }
            } else {
                for r in 0..m {
                    cell[r] = self.ends.partition_point(|&e| e <= x[r]);
                }
            }
            // A counting sort of the rows by cell.
            let mut count = [0usize; MAX_CELLS + 1];
            for &c in &cell[..m] {
                count[c + 1] += 1;
            }
            for c in 0..MAX_CELLS {
                count[c + 1] += count[c];
            }
            let mut order = [0usize; CHUNK];
            let mut next = count;
            for (r, &c) in cell[..m].iter().enumerate() {
                order[next[c]] = r;
                next[c] += 1;
            }
            for (c, plan) in self.cells.iter().enumerate() {
                let rows = &order[count[c]..count[c + 1]];
                for lanes in rows.chunks(W) {
                    let mut xl = [x[lanes[0]]; W];
                    for (v, &r) in xl.iter_mut().zip(lanes) {
                        *v = x[r];
                    }
                    let (mut val, mut ok) = ([0.0f64; W], [false; W]);
                    self.lanes(plan, &xl, &mut val, &mut ok);
                    for (l, &r) in lanes.iter().enumerate() {
                        out[r] = val[l];
                        redo[r] = !ok[l];
                    }
                }
            }
        }
    }

    /// Eight rows of one cell: the direct path's values and whether each has one.
    #[inline(always)]
    fn lanes(&self, p: &Plan, x: &[f64; W], val: &mut [f64; W], ok: &mut [bool; W]) {
        // Memberships of the cell's candidates (`super::super::membership`, as selects).
        let mut cm = [[0.0f64; W]; CANDS];
        for (cms, c) in cm.iter_mut().zip(&p.cands) {
            let Some([a, b, c, d]) = *c else { continue };
            for l in 0..W {
                let xl = x[l];
                // One division per lane: the rising edge's or the falling one's operands.
                let rising = xl < b;
                let num = if rising { xl - a } else { d - xl };
                let den = if rising { b - a } else { d - c };
                let edge = num / den;
                let v = if xl < d { edge } else { 0.0 };
                let v = if xl <= c { 1.0 } else { v };
                let v = if rising { edge } else { v };
                cms[l] = if xl < a || xl > d { 0.0 } else { v };
            }
        }
        // Rules: each consequent slot's clip level, the max of its rules' memberships.
        let mut h = [[0.0f64; W]; MAX_OUTS];
        for &(a, o) in &p.rules {
            let (cms, hs) = (&cm[a], &mut h[o]);
            for l in 0..W {
                let m = cms[l];
                let s = if m < 1.0 { m } else { 1.0 };
                hs[l] = if s > hs[l] { s } else { hs[l] };
            }
        }
        // The clipped consequents (`OutTerm::clipped`), in slot order.
        let mut area = [0.0f64; W];
        let mut moment = [0.0f64; W];
        for (&[a, ba, d, dc], hs) in p.outs.iter().zip(&h) {
            for l in 0..W {
                let hh = hs[l].min(1.0);
                let yl = a + hh * ba;
                let yr = d - hh * dc;
                let (wl, wm, wr) = (yl - a, yr - yl, d - yr);
                area[l] += hh * (0.5 * (wl + wr) + wm);
                moment[l] += hh
                    * (SIXTH * (wl * (a + 2.0 * yl) + wr * (2.0 * yr + d))
                        + wm * (0.5 * (yl + yr)));
            }
        }
        // Less the overlapping pairs (`Pair::clipped`), in slot order.
        for (i, j, q) in &p.pairs {
            let (hi_, hj) = (&h[*i], &h[*j]);
            let mut hh = [0.0f64; W];
            let mut on = [false; W];
            for l in 0..W {
                on[l] = hi_[l] > 0.0 && hj[l] > 0.0;
                // A lane that is off computes at level 1 (any level works) and drops it.
                hh[l] = if on[l] {
                    hi_[l].min(hj[l]).min(1.0)
                } else {
                    1.0
                };
            }
            self.pair_lanes(q, &hh, &on, &mut area, &mut moment);
        }
        // `FastOutput::finish`.
        for l in 0..W {
            let (a, m) = (area[l], moment[l]);
            ok[l] = a >= TINY_AREA && a.is_finite() && m.is_finite();
            val[l] = (m / a).clamp(self.out_lo, self.out_hi);
        }
    }

    /// `Pair::clipped` at the levels `hh`, taken from `area` and `moment` where `on`.
    #[inline(always)]
    fn pair_lanes(
        &self,
        q: &Pair,
        hh: &[f64; W],
        on: &[bool; W],
        area: &mut [f64; W],
        moment: &mut [f64; W],
    ) {
        let last = q.y.len() - 1;
        let top = q.top;
        // `k - 1` (the vertex before the first with g >= h, from 1) and `m + 1` (the vertex
        // after the last with g >= h, from last - 1), as counts of the vertices below h.
        let mut km1 = [0usize; W];
        let mut mp1 = [last; W];
        for v in 1..=top {
            let g = q.g[v];
            for l in 0..W {
                km1[l] += (g < hh[l]) as usize;
            }
        }
        for v in top..last {
            let g = q.g[v];
            for l in 0..W {
                mp1[l] -= (g < hh[l]) as usize;
            }
        }
        let (mut y0, mut g0, mut inv0, mut ca, mut cmo) =
            ([0.0f64; W], [0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        let (mut y1, mut g1, mut inv1, mut ra, mut rmo) =
            ([0.0f64; W], [0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        for v in 0..=last {
            let (y, g, c, r) = (q.y[v], q.g[v], q.cum[v], q.rcum[v]);
            // `inv` of segment v - 1 (the one that ends at v) for the right side.
            let inv_r = if v > 0 { q.inv[v - 1] } else { 0.0 };
            let inv_l = if v < last { q.inv[v] } else { 0.0 };
            for l in 0..W {
                let lk = km1[l] == v;
                y0[l] = if lk { y } else { y0[l] };
                g0[l] = if lk { g } else { g0[l] };
                inv0[l] = if lk { inv_l } else { inv0[l] };
                ca[l] = if lk { c.0 } else { ca[l] };
                cmo[l] = if lk { c.1 } else { cmo[l] };
                let rk = mp1[l] == v;
                y1[l] = if rk { y } else { y1[l] };
                g1[l] = if rk { g } else { g1[l] };
                inv1[l] = if rk { inv_r } else { inv1[l] };
                ra[l] = if rk { r.0 } else { ra[l] };
                rmo[l] = if rk { r.1 } else { rmo[l] };
            }
        }
        let full = q.cum[last];
        for l in 0..W {
            let h = hh[l];
            let yl = y0[l] + (h - g0[l]) * inv0[l];
            let (pa, pm) = piece(y0[l], yl, g0[l], h);
            let (la, lm) = (ca[l] + pa, cmo[l] + pm);
            let yr = y1[l] + (h - g1[l]) * inv1[l];
            let (qa, qm) = piece(yr, y1[l], h, g1[l]);
            let (rra, rrm) = (ra[l] + qa, rmo[l] + qm);
            let w = yr - yl;
            let part_a = la + rra + h * w;
            let part_m = lm + rrm + h * w * (0.5 * (yl + yr));
            let full_l = h >= q.peak;
            let da = if full_l { full.0 } else { part_a };
            let dm = if full_l { full.1 } else { part_m };
            area[l] = if on[l] { area[l] - da } else { area[l] };
            moment[l] = if on[l] { moment[l] - dm } else { moment[l] };
        }
    }
}
