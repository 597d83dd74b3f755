//! The direct path over a block of rows (FLC_C's and FLC_T's shapes): the rows of a block are
//! grouped by the combination of their inputs' cells, and each group runs eight lanes side
//! by side through its combination's plan (its candidates, rules, consequents and
//! overlapping pairs, known for the whole group), in loops without branches that the
//! compiler turns into vector code. The same arithmetic as [`Direct::infer`] row by row, so
//! the same bits.
//!
//! Why the bits are the same: per lane, every value the row path computes is computed by the
//! same IEEE operations in the same order (`min`, `max` and selects are exact), and what a
//! lane computes that the row path does not is left out by a select; the vertex searches of
//! [`Pair::clipped`] become counts, which give the same index on a polyline that rises to its
//! peak and then falls.

use crate::isa::KernelIsa;

use super::{
    piece, Direct, FastOutput, OutTerm, Pair, SparseInput, CANDS, DIRECT_INPUTS, NONE, SIXTH,
    TINY_AREA,
};

/// Rows evaluated side by side.
const W: usize = 8;
/// Rows grouped at a time: the more, the larger the groups (FLC_T's inputs on random states
/// scatter over its cell combinations; in chunks of 64, a third of its rows were in groups
/// too small for the lanes). Callers pass blocks of up to this many rows.
pub(in crate::fuzzy) const CHUNK: usize = super::super::BLOCK_ROWS;
/// Groups smaller than this go back to the caller for the row path: a lane pass costs about
/// as much as three rows of it (in the fused cascade's episodes, FLC_C and FLC_T; 3 ran
/// faster there than 2, 4 or 5), and scattered inputs (FLC_T's on random states) make many
/// groups of one or two rows.
const MIN_GROUP: usize = 3;
/// The most cell combinations the block path takes (its rows are grouped by a count per
/// combination).
const HIST: usize = 1024;
/// The most consequents per combination the block path takes.
const MAX_OUTS: usize = 8;
/// Membership slots: `CANDS` per input.
const SLOTS: usize = CANDS * DIRECT_INPUTS;

/// `Scratch::cursor` of a combination with no row placed yet.
const UNSEEN: u16 = u16::MAX;

/// What `Block::rows` works in, one per thread (`SCRATCH`): 40 KB that a call would
/// otherwise zero on its stack every time, whatever its length (`memset` was a tenth of the
/// fused cascade's profile, and the setpoint step calls it per 64 envs). Between calls,
/// `count` is all 0 and `cursor` all `UNSEEN` (each chunk resets the entries it used);
/// `dirty` says a call unwound first.
struct Scratch {
    x: [[f64; CHUNK]; DIRECT_INPUTS],
    combo: [u16; CHUNK],
    cell: [u16; CHUNK],
    count: [u16; HIST],
    cursor: [u16; HIST],
    /// The rows of each group in turn, and one place more for the rows of small groups.
    order: [u16; CHUNK + 1],
    /// (combination, start in `order`, rows)
    groups: [(u16, u16, u16); HIST],
    dirty: bool,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Box<Scratch>> = std::cell::RefCell::new(Box::new(Scratch {
        x: [[0.0; CHUNK]; DIRECT_INPUTS],
        combo: [0; CHUNK],
        cell: [0; CHUNK],
        count: [0; HIST],
        cursor: [UNSEEN; HIST],
        order: [0; CHUNK + 1],
        groups: [(0, 0, 0); HIST],
        dirty: false,
    }));
}

/// A direct path as one plan per combination of input cells.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::fuzzy) struct Block {
    /// Per input: its range (inputs are clamped to it), its sorted support ends, its stride
    /// in the combination index.
    inputs: Vec<(f64, f64, Vec<f64>, usize)>,
    combos: Vec<Plan>,
    out_lo: f64,
    out_hi: f64,
    /// The output's overlapping pairs (`FastOutput::pairs`), once: the plans index them.
    pairs: Vec<Pair>,
}

/// What can fire in one combination of input cells: the candidates' points by slot
/// (`CANDS i + s` for input `i`; `None`: an empty slot, membership 0), the rules (antecedent
/// slots, consequent slot), the consequents' terms (`OutTerm`: the clipped trapezoid, and
/// for a term past the output range its clamp) and the overlapping pairs (slot, slot,
/// polyline), all in the row path's order.
#[derive(Clone, Debug, PartialEq)]
struct Plan {
    cands: Vec<Option<[f64; 4]>>,
    rules: Vec<(Vec<usize>, usize)>,
    outs: Vec<OutTerm>,
    /// (slot, slot, index in `Block::pairs`)
    pairs: Vec<(usize, usize, usize)>,
}

impl Block {
    /// The plans of a direct path, if it has at most `HIST` combinations and none has more
    /// than `MAX_OUTS` consequents.
    pub(in crate::fuzzy) fn new(
        sparse: &[&SparseInput],
        ranges: &[(f64, f64, usize, usize)],
        in_points: &[[f64; 4]],
        d: &Direct,
        out: &FastOutput,
    ) -> Option<Block> {
        let k = sparse.len();
        if k == 0 || k > DIRECT_INPUTS || d.stride.len() != k || ranges.len() != k {
            return None;
        }
        if d.combos.len() > HIST {
            return None;
        }
        let inputs = (0..k)
            .map(|i| {
                (
                    ranges[i].0,
                    ranges[i].1,
                    sparse[i].ends.clone(),
                    d.stride[i],
                )
            })
            .collect();
        let mut combos = Vec::with_capacity(d.combos.len());
        for (idx, c) in d.combos.iter().enumerate() {
            if c.outs.len() > MAX_OUTS {
                return None;
            }
            let mut cands = vec![None; CANDS * k];
            for (i, sp) in sparse.iter().enumerate() {
                let cell = (idx / d.stride[i]) % sp.cands.len();
                for (s, &t) in sp.cands[cell].iter().enumerate() {
                    if t != NONE {
                        cands[CANDS * i + s] = Some(in_points[t as usize]);
                    }
                }
            }
            let mut rules = Vec::with_capacity(c.rules.len());
            for r in &c.rules {
                let ante: Vec<usize> = r.ante[..r.n_ante as usize]
                    .iter()
                    .map(|&a| a as usize)
                    .collect();
                if ante.iter().any(|&a| a >= CANDS * k || cands[a].is_none()) {
                    return None;
                }
                rules.push((ante, r.out as usize));
            }
            let outs = c.outs.iter().map(|&t| out.terms[t as usize]).collect();
            let pairs = c
                .pairs
                .iter()
                .map(|&(i, j, q)| (i as usize, j as usize, q as usize))
                .collect();
            combos.push(Plan {
                cands,
                rules,
                outs,
                pairs,
            });
        }
        Some(Block {
            inputs,
            combos,
            out_lo: out.lo,
            out_hi: out.hi,
            pairs: out.pairs.clone(),
        })
    }

    /// `out[r]`: [`Direct::infer`] of row `r` of `xs` (`k` inputs per row, row-major; the
    /// same bits); `redo[r]` set for the rows the caller takes the row path for: those whose
    /// group of one cell combination is smaller than `MIN_GROUP`, and those the direct path
    /// gives `None` (nothing fired, or an area too small).
    ///
    /// # Panics
    /// If the lengths do not match.
    pub(in crate::fuzzy) fn infer_rows(&self, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        self.infer_rows_on(KernelIsa::detect(), xs, out, redo);
    }

    /// [`Block::infer_rows`] in the SIMD build `isa` (the tests run every build the CPU has;
    /// all give the same bits).
    ///
    /// # Panics
    /// If the lengths do not match, or the CPU lacks `isa`.
    pub(in crate::fuzzy) fn infer_rows_on(
        &self,
        isa: KernelIsa,
        xs: &[f64],
        out: &mut [f64],
        redo: &mut [bool],
    ) {
        assert!(xs.len() == out.len() * self.inputs.len() && out.len() == redo.len());
        assert!(isa.supported(), "this CPU has no {} build", isa.name());
        SCRATCH.with_borrow_mut(|s| {
            #[cfg(target_arch = "x86_64")]
            {
                match isa {
                    // SAFETY: checked above that the CPU supports `isa`.
                    KernelIsa::Avx512 => return unsafe { self.rows_avx512(s, xs, out, redo) },
                    KernelIsa::Avx2 => return unsafe { self.rows_avx2(s, xs, out, redo) },
                    KernelIsa::Baseline => {}
                }
            }
            self.rows(s, xs, out, redo)
        })
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
    unsafe fn rows_avx512(&self, s: &mut Scratch, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        self.rows(s, xs, out, redo)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn rows_avx2(&self, s: &mut Scratch, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        self.rows(s, xs, out, redo)
    }

    /// Chunks of rows: their combinations of cells, grouped, each group through its plan.
    #[inline(always)]
    fn rows(&self, s: &mut Scratch, xs: &[f64], out: &mut [f64], redo: &mut [bool]) {
        let k = self.inputs.len();
        if s.dirty {
            // A call that did not finish (it unwound): the counts and cursors, afresh.
            s.count.fill(0);
            s.cursor.fill(UNSEEN);
        }
        let Scratch {
            x,
            combo,
            cell,
            count,
            cursor,
            order,
            groups,
            dirty,
        } = s;
        for ((xs, out), redo) in xs
            .chunks(CHUNK * k)
            .zip(out.chunks_mut(CHUNK))
            .zip(redo.chunks_mut(CHUNK))
        {
            *dirty = true;
            let m = out.len();
            // The rows the loops below run over: whole vectors (past `m`, what an earlier
            // chunk left, never read).
            let mv = m.next_multiple_of(W).min(CHUNK);
            // Per input: the clamped values and the cells (`SparseInput::cell`).
            combo[..mv].fill(0);
            for (i, (lo, hi, ends, stride)) in self.inputs.iter().enumerate() {
                let xi = &mut x[i];
                for (r, v) in xi.iter_mut().enumerate().take(m) {
                    *v = xs[r * k + i].clamp(*lo, *hi);
                }
                cell[..mv].fill(0);
                if ends.len() <= 16 {
                    for &e in ends {
                        for r in 0..mv {
                            cell[r] += (e <= xi[r]) as u16;
                        }
                    }
                } else {
                    for r in 0..m {
                        cell[r] = ends.partition_point(|&e| e <= xi[r]) as u16;
                    }
                }
                // `stride` times a cell is below `HIST` (checked when built).
                let stride = *stride as u16;
                for r in 0..mv {
                    combo[r] = combo[r].wrapping_add(cell[r].wrapping_mul(stride));
                }
            }
            // The rows grouped by combination without a branch on the data (the inputs of a
            // chunk scatter, and a scan per group mispredicted about every other row): a
            // count per combination, then each row's place in `order`, the groups of at
            // least `MIN_GROUP` rows one after the other in the order of their first rows,
            // each group's rows ascending. The rows of smaller groups take the row path.
            // `count` is all 0 and `cursor` all `UNSEEN` here, as each chunk leaves them.
            for &c in &combo[..m] {
                count[c as usize % HIST] += 1;
            }
            let (mut n_groups, mut next) = (0usize, 0u16);
            for (r, &c) in combo[..m].iter().enumerate() {
                let c = c as usize % HIST;
                let n = count[c];
                let big = n as usize >= MIN_GROUP;
                let first = cursor[c] == UNSEEN;
                let opens = big & first;
                groups[n_groups % HIST] = (c as u16, next, n);
                n_groups += opens as usize;
                let at = if first { next } else { cursor[c] };
                next += if opens { n } else { 0 };
                // One place past the rows, where the rows of small groups are put.
                order[if big { at as usize } else { CHUNK }] = r as u16;
                cursor[c] = if big { at + 1 } else { cursor[c] };
                redo[r] = !big;
            }
            for &c in &combo[..m] {
                count[c as usize % HIST] = 0;
                cursor[c as usize % HIST] = UNSEEN;
            }
            for &(c, start, n) in &groups[..n_groups] {
                let group = &order[start as usize..start as usize + n as usize];
                let plan = &self.combos[c as usize];
                for lanes in group.chunks(W) {
                    let mut xl = [[0.0f64; W]; DIRECT_INPUTS];
                    for i in 0..k {
                        xl[i] = [x[i][lanes[0] as usize]; W];
                        for (v, &r) in xl[i].iter_mut().zip(lanes) {
                            *v = x[i][r as usize];
                        }
                    }
                    let (mut val, mut ok) = ([0.0f64; W], [false; W]);
                    self.lanes(plan, &xl[..k], &mut val, &mut ok);
                    for (l, &r) in lanes.iter().enumerate() {
                        out[r as usize] = val[l];
                        redo[r as usize] = !ok[l];
                    }
                }
            }
            *dirty = false;
        }
    }

    /// Eight rows of one combination: the direct path's values and whether each has one.
    #[inline(always)]
    fn lanes(&self, p: &Plan, x: &[[f64; W]], val: &mut [f64; W], ok: &mut [bool; W]) {
        // Memberships of the candidates (`super::super::membership`, as selects).
        let mut cm = [[0.0f64; W]; SLOTS];
        for (slot, (cms, c)) in cm.iter_mut().zip(&p.cands).enumerate() {
            let Some([a, b, c, d]) = *c else { continue };
            let xs = &x[slot / CANDS];
            // One division per lane: the rising edge's or the falling one's operands. The
            // operands are chosen in a loop of their own, so the divisions are one vector
            // division (in one loop with the selects, the compiler turned the choice into
            // branches on the data, each with its own scalar division).
            let (mut num, mut den) = ([0.0f64; W], [0.0f64; W]);
            for l in 0..W {
                let rising = xs[l] < b;
                num[l] = if rising { xs[l] - a } else { d - xs[l] };
                den[l] = if rising { b - a } else { d - c };
            }
            let mut edge = [0.0f64; W];
            for l in 0..W {
                edge[l] = num[l] / den[l];
            }
            for l in 0..W {
                let xl = xs[l];
                let rising = xl < b;
                let v = if xl < d { edge[l] } else { 0.0 };
                let v = if xl <= c { 1.0 } else { v };
                let v = if rising { edge[l] } else { v };
                cms[l] = if (xl < a) | (xl > d) { 0.0 } else { v };
            }
        }
        // Rules: each consequent slot's clip level, the max of its rules' memberships.
        let mut h = [[0.0f64; W]; MAX_OUTS];
        for (ante, o) in &p.rules {
            let mut s = [1.0f64; W];
            for &a in ante {
                let cms = &cm[a];
                for l in 0..W {
                    let m = cms[l];
                    s[l] = if m < s[l] { m } else { s[l] };
                }
            }
            let hs = &mut h[*o];
            for l in 0..W {
                hs[l] = if s[l] > hs[l] { s[l] } else { hs[l] };
            }
        }
        // The clipped consequents (`OutTerm::clipped`), in slot order.
        let mut area = [0.0f64; W];
        let mut moment = [0.0f64; W];
        for (t, hs) in p.outs.iter().zip(&h) {
            let (a, ba, d, dc) = (t.a, t.ba, t.d, t.dc);
            if t.cut {
                // `OutTerm::clipped_cut`: every corner clamped to the range, each edge
                // integrated between its clamped ends.
                for l in 0..W {
                    let hh = hs[l].min(1.0);
                    let yl = a + hh * ba;
                    let yr = d - hh * dc;
                    let c = |v: f64| v.clamp(t.lo, t.hi);
                    let (pa, pl, pr, pd) = (c(a), c(yl), c(yr), c(d));
                    let gl = |y: f64| ((y - a) * t.sl).min(hh);
                    let gr = |y: f64| ((d - y) * t.sr).min(hh);
                    let (a1, m1) = piece(pa, pl, gl(pa), gl(pl));
                    let (a3, m3) = piece(pr, pd, gr(pr), gr(pd));
                    let w = pr - pl;
                    area[l] += a1 + a3 + hh * w;
                    moment[l] += m1 + m3 + hh * w * (0.5 * (pl + pr));
                }
                continue;
            }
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
                // `&`, not `&&`, and the level taken unconditionally: no branch per lane.
                on[l] = (hi_[l] > 0.0) & (hj[l] > 0.0);
                let level = hi_[l].min(hj[l]).min(1.0);
                // A lane that is off computes at level 1 (any level works) and drops it.
                hh[l] = if on[l] { level } else { 1.0 };
            }
            self.pair_lanes(&self.pairs[*q], &hh, &on, &mut area, &mut moment);
        }
        // `FastOutput::finish`.
        for l in 0..W {
            let (a, m) = (area[l], moment[l]);
            ok[l] = (a >= TINY_AREA) & a.is_finite() & m.is_finite();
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
        // The two vertices' values, loaded by index (the counts are at most `last`): the
        // same values a select per vertex picks, with no pass over the vertices.
        let (y, g, cum, rcum) = (
            &q.y[..=last],
            &q.g[..=last],
            &q.cum[..=last],
            &q.rcum[..=last],
        );
        // `inv` of the segment that starts at a vertex (0 at the last one) and of the one that
        // ends at it (0 at the first one); `last >= 1`, as a pair's first vertex is at level 0
        // and its peak above it.
        let inv = &q.inv[..last];
        let (mut y0, mut g0, mut inv0, mut ca, mut cmo) =
            ([0.0f64; W], [0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        let (mut y1, mut g1, mut inv1, mut ra, mut rmo) =
            ([0.0f64; W], [0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        for l in 0..W {
            let k = km1[l].min(last);
            y0[l] = y[k];
            g0[l] = g[k];
            let iv = inv[k.min(last - 1)];
            inv0[l] = if k < last { iv } else { 0.0 };
            (ca[l], cmo[l]) = cum[k];
            let m = mp1[l].min(last);
            y1[l] = y[m];
            g1[l] = g[m];
            let iv = inv[m.max(1) - 1];
            inv1[l] = if m > 0 { iv } else { 0.0 };
            (ra[l], rmo[l]) = rcum[m];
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
