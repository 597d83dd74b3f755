//! Infeasibility proofs: interval branch-and-bound over steering intervals on equations (2) to
//! (7), showing that **every** action sequence from a start ends without docking (it leaves
//! the workspace or jackknifes) within a few steps.
//!
//! A proof is a tree over steering intervals, written in preorder as a string:
//! - `C`: every steering in the node's interval that the mode can produce from the node's box,
//!   applied to every state of the box, ends the episode without docking in this step (the box
//!   after the step lies entirely above the dock line and entirely past the jackknife limit or
//!   entirely outside the workspace); vacuously so if the mode can produce no steering in the
//!   interval from that box;
//! - `S` followed by two trees: the interval is bisected at its midpoint, each half proved;
//! - `N` followed by a tree: the step with this interval keeps the rig running, and the next
//!   step, over the whole steering range (+-30 degrees), is proved from the box after it.
//!
//! The root's interval is the whole steering range, and every node's interval is intersected
//! with the steering the action mode can produce from the node's box ([`Steering`]):
//! - [`Steering::Free`] (`steer` mode): theta is the action, any angle within +-30 degrees. A
//!   proof under it covers every mode whose steering stays within +-30 degrees.
//! - [`Steering::Setpoint`] (`setpoint` mode, and `residual`, whose clamped setpoint is one of
//!   setpoint mode's): theta = FLC_C(beta' - beta) with beta' within +-30 degrees, so from a box
//!   with hitch angles in `[b0, b1]` theta lies in FLC_C's image of `[-30 - b1, 30 - b0]`,
//!   bounded soundly by [`TrackerBound`]. Near |beta| = 30 that forbids steering further out:
//!   the hitch angle, and so the turning radius, is capped.
//!
//! A `Free` proof is also a `Setpoint` proof (intersecting only shrinks the intervals).
//!
//! The interval arithmetic encloses the env's floating-point step: every operation's result
//! is the hull of its exact range at the bounds' values, and each step's box is widened by
//! `1e-9` (far above the rounding of a step, under 1e-12 here, and of `detmath`'s sines and
//! arcsines, under 1 ulp); the steering range is widened by 1e-6 degrees, and so is FLC_C's
//! bound (above the rounding of its centroid, under 1e-12 degrees).
//! [`check`] rechecks a stored proof with the same arithmetic.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::control::MAX_ANGLE_DEG;
use crate::detmath;
use crate::dynamics::{Model, State};
use crate::fuzzy::centroid::area_moment_over;
use crate::fuzzy::Engine;
use crate::task::TaskConfig;

#[derive(Clone, Copy, Debug, PartialEq)]
struct I {
    lo: f64,
    hi: f64,
}

const WIDEN: f64 = 1e-9;

impl I {
    fn point(v: f64) -> I {
        I { lo: v, hi: v }
    }
    fn add(self, o: I) -> I {
        I {
            lo: self.lo + o.lo,
            hi: self.hi + o.hi,
        }
    }
    fn neg(self) -> I {
        I {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
    fn mul(self, o: I) -> I {
        let c = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        I {
            lo: c.iter().copied().fold(f64::INFINITY, f64::min),
            hi: c.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
    fn scale(self, k: f64) -> I {
        self.mul(I::point(k))
    }
    fn widen(self, e: f64) -> I {
        I {
            lo: self.lo - e,
            hi: self.hi + e,
        }
    }
    fn width(self) -> f64 {
        self.hi - self.lo
    }
}

/// Whether `[lo, hi]` contains `c + 2 k pi` for some integer k.
fn contains_periodic(i: I, c: f64) -> bool {
    let k = ((i.lo - c) / TAU).ceil();
    c + k * TAU <= i.hi
}

fn sin_i(i: I) -> I {
    if i.width() >= TAU {
        return I { lo: -1.0, hi: 1.0 };
    }
    let (a, b) = (detmath::sin_cos(i.lo).0, detmath::sin_cos(i.hi).0);
    let mut r = I {
        lo: a.min(b),
        hi: a.max(b),
    }
    .widen(1e-15);
    if contains_periodic(i, FRAC_PI_2) {
        r.hi = 1.0;
    }
    if contains_periodic(i, -FRAC_PI_2) {
        r.lo = -1.0;
    }
    r
}

fn cos_i(i: I) -> I {
    if i.width() >= TAU {
        return I { lo: -1.0, hi: 1.0 };
    }
    let (a, b) = (detmath::sin_cos(i.lo).1, detmath::sin_cos(i.hi).1);
    let mut r = I {
        lo: a.min(b),
        hi: a.max(b),
    }
    .widen(1e-15);
    if contains_periodic(i, 0.0) {
        r.hi = 1.0;
    }
    if contains_periodic(i, PI) {
        r.lo = -1.0;
    }
    r
}

/// asin of the argument clamped to [-1, 1], as the step does (monotone).
fn asin_i(i: I) -> I {
    let lo = detmath::asin(i.lo.clamp(-1.0, 1.0));
    let hi = detmath::asin(i.hi.clamp(-1.0, 1.0));
    I { lo, hi }.widen(1e-15)
}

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

/// The steering an action can produce from a box, by action mode (see the module's doc).
#[derive(Clone, Copy, Debug)]
pub enum Steering<'a> {
    /// `steer` mode: any theta within +-30 degrees.
    Free,
    /// `setpoint` (and `residual`) mode: theta = FLC_C(beta' - beta), beta' within +-30.
    Setpoint(&'a TrackerBound),
}

impl Steering<'_> {
    /// The steering (radians) the mode can produce from any state whose hitch angle lies in
    /// `b` (radians).
    fn range(&self, b: I) -> I {
        match self {
            Steering::Free => full_range(),
            Steering::Setpoint(t) => {
                let b0 = b.lo.to_degrees() - 1e-9;
                let b1 = b.hi.to_degrees() + 1e-9;
                let m = MAX_ANGLE_DEG;
                let (lo, hi) = t.bound(-m - b1 - 1e-9, m - b0 + 1e-9);
                let lo = lo.clamp(-m, m) - 1e-6;
                let hi = hi.clamp(-m, m) + 1e-6;
                I {
                    lo: lo.to_radians(),
                    hi: hi.to_radians(),
                }
            }
        }
    }

    /// The part of `th` the mode can produce from box `s`; `None` if none.
    fn effective(&self, th: I, s: &BoxS) -> Option<I> {
        let r = self.range(s.b);
        let e = I {
            lo: th.lo.max(r.lo),
            hi: th.hi.min(r.hi),
        };
        (e.lo <= e.hi).then_some(e)
    }
}

/// The table's headings, degrees: from, to (headings outside move away from the +x wall and
/// get no bound).
const TABLE_ALPHA: (f64, f64) = (-190.0, 10.0);
/// The table's hitch angles, degrees: +-extent.
const TABLE_BETA: f64 = 48.0;

/// The grid and horizon of a [`ValueTable`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableSpec {
    /// Steps the table looks ahead (`K`).
    pub steps: u32,
    /// Cell widths, degrees: heading, hitch angle.
    pub cell_alpha: f64,
    pub cell_beta: f64,
    /// Width of the steering pieces per cell, degrees.
    pub piece: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        TableSpec {
            steps: 32,
            cell_alpha: 0.1,
            cell_beta: 0.25,
            piece: 1.0,
        }
    }
}

impl TableSpec {
    /// Whether the spec makes a table of at most 20 million cells and 200 steps.
    pub fn is_valid(&self) -> bool {
        let ok = |w: f64| w.is_finite() && w >= 1e-3;
        ok(self.cell_alpha)
            && ok(self.cell_beta)
            && ok(self.piece)
            && self.steps <= 200
            && (TABLE_ALPHA.1 - TABLE_ALPHA.0) / self.cell_alpha * (2.0 * TABLE_BETA)
                / self.cell_beta
                <= 2e7
    }
}

/// A lower bound, per cell of headings and hitch angles, on how far toward the `+x` wall
/// every action sequence takes the rig within `K` steps ([`TableSpec`]):
/// `V(a, b) <= min over actions of max_{1 <= j <= K} (x_j - x_0)` for every state with heading
/// in cell `a` and hitch angle in cell `b`, whatever its position (the heading and hitch angle
/// evolve without it, and `x` moves by `-v cos(theta) cos(beta) sin(alpha)` per step).
///
/// Built by `K` rounds of interval value iteration from `V_0 = -inf`:
/// `V_{n+1}(c) = min over steering pieces P of [dx_lo(c, P) + max(0, min V_n over the cells the
/// image box of (c, P) touches)]`, cells off the grid counting `-inf`; by induction each round
/// bounds the `n`-step maximum from below. The steering of a cell is the mode's ([`Steering`])
/// for its hitch angles, symmetrised (`theta` or `-theta` of the mirrored cell), so the mirror
/// image (`x, alpha, beta -> -x, -alpha, -beta`) of the table bounds the way toward the `-x`
/// wall too. A box of states whose `x` plus its bound exceeds the workspace, and which cannot
/// reach the dock line within `K` steps, cannot dock: every sequence leaves the workspace
/// within `K` steps unless the episode ends otherwise first.
#[derive(Clone, Debug)]
pub struct ValueTable {
    spec: TableSpec,
    na: usize,
    nb: usize,
    v: Vec<f64>,
}

struct Piece {
    /// `dx = f sin(alpha)`.
    f: I,
    /// The cells the image touches: headings `ia + da0 ..= ia + da1` of a cell `ia`, hitch
    /// angles `b0 ..= b1` (`None` if off the grid).
    da0: i64,
    da1: i64,
    b: Option<(usize, usize)>,
}

impl ValueTable {
    /// The table for `cfg`'s dynamics under `steering` (`spec` must be valid,
    /// [`TableSpec::is_valid`]).
    pub fn new(cfg: &TaskConfig, steering: Steering<'_>, spec: TableSpec) -> ValueTable {
        use rayon::prelude::*;
        let (a0, a1) = TABLE_ALPHA;
        let (bx, wa, wb) = (TABLE_BETA, spec.cell_alpha, spec.cell_beta);
        let na = ((a1 - a0) / wa).round() as usize;
        let nb = (2.0 * bx / wb).round() as usize;
        let wa_r = wa.to_radians();
        let p = &cfg.params;
        let pieces: Vec<Vec<Piece>> = (0..nb)
            .map(|ib| {
                let b = Self::beta_cell(&spec, ib);
                let r = steering.range(b);
                let m = steering.range(b.neg()).neg();
                let th = I {
                    lo: r.lo.min(m.lo),
                    hi: r.hi.max(m.hi),
                };
                let w = spec.piece.to_radians();
                let k = ((th.width() / w).ceil() as usize).max(1);
                (0..k)
                    .map(|j| {
                        let lo = th.lo + th.width() * j as f64 / k as f64;
                        let hi = if j + 1 == k {
                            th.hi
                        } else {
                            th.lo + th.width() * (j + 1) as f64 / k as f64
                        };
                        let t = I { lo, hi };
                        let (st, ct) = (sin_i(t), cos_i(t));
                        let d_c = ct.scale(-p.v);
                        let d_alpha = asin_i(d_c.mul(sin_i(b)).scale(1.0 / p.trailer_length)).neg();
                        let d_beta = asin_i(st.scale(-p.v).scale(1.0 / p.cab_length)).neg();
                        let beta = match cfg.model {
                            Model::Paper => b.add(d_beta),
                            Model::Kinematic => b.add(d_beta).add(d_alpha.neg()),
                        }
                        .widen(WIDEN);
                        // The heading image of cell ia lies within
                        // [lo_ia + d_alpha.lo - e, hi_ia + d_alpha.hi + e]: whole cells from
                        // ia + da0 to ia + da1 (a cell more is harmless: a lower bound).
                        let e = WIDEN + 1e-11;
                        let da0 = ((d_alpha.lo - e) / wa_r).floor() as i64;
                        let da1 = ((d_alpha.hi + e) / wa_r).ceil() as i64;
                        let fb = |v: f64| ((v + bx.to_radians()) / wb.to_radians()).floor();
                        let (j0, j1) = (fb(beta.lo), fb(beta.hi));
                        let cells =
                            (j0 >= 0.0 && j1 < nb as f64).then_some((j0 as usize, j1 as usize));
                        Piece {
                            f: d_c.mul(cos_i(b)),
                            da0,
                            da1,
                            b: cells,
                        }
                    })
                    .collect()
            })
            .collect();
        let mut v = vec![f64::NEG_INFINITY; na * nb];
        for _ in 0..spec.steps {
            let prev = &v;
            let mut next = vec![0.0f64; na * nb];
            next.par_chunks_mut(nb).enumerate().for_each(|(ia, row)| {
                let sa = sin_i(Self::alpha_cell(&spec, ia));
                for (ib, out) in row.iter_mut().enumerate() {
                    let mut best = f64::INFINITY;
                    for pc in &pieces[ib] {
                        let dx = pc.f.mul(sa).lo - WIDEN;
                        let (r0, r1) = (ia as i64 + pc.da0, ia as i64 + pc.da1);
                        let m = match pc.b {
                            Some((j0, j1)) if r0 >= 0 && r1 < na as i64 => {
                                let mut m = f64::INFINITY;
                                for r in r0 as usize..=r1 as usize {
                                    for &x in &prev[r * nb + j0..=r * nb + j1] {
                                        m = m.min(x);
                                    }
                                }
                                m
                            }
                            _ => f64::NEG_INFINITY,
                        };
                        best = best.min(dx + m.max(0.0));
                    }
                    *out = best;
                }
            });
            let done = next == v;
            v = next;
            if done {
                break;
            }
        }
        ValueTable { spec, na, nb, v }
    }

    pub fn spec(&self) -> TableSpec {
        self.spec
    }

    fn alpha_cell(spec: &TableSpec, ia: usize) -> I {
        let (a0, wa) = (TABLE_ALPHA.0, spec.cell_alpha);
        I {
            lo: (a0 + ia as f64 * wa).to_radians(),
            hi: (a0 + (ia + 1) as f64 * wa).to_radians(),
        }
        .widen(1e-12)
    }

    fn beta_cell(spec: &TableSpec, ib: usize) -> I {
        let (bx, wb) = (TABLE_BETA, spec.cell_beta);
        I {
            lo: (-bx + ib as f64 * wb).to_radians(),
            hi: (-bx + (ib + 1) as f64 * wb).to_radians(),
        }
        .widen(1e-12)
    }

    /// The least bound over the cells that boxes `a` (heading) by `b` (hitch angle) touch;
    /// `-inf` if it reaches off the grid.
    fn min_over(&self, a: I, b: I) -> f64 {
        let (a0, wa) = (TABLE_ALPHA.0, self.spec.cell_alpha);
        let (bx, wb) = (TABLE_BETA, self.spec.cell_beta);
        let a0 = a0.to_radians();
        let shift = ((a.lo - a0) / TAU).floor() * TAU;
        let fa = |v: f64| ((v - shift - a0) / wa.to_radians()).floor();
        let fb = |v: f64| ((v + bx.to_radians()) / wb.to_radians()).floor();
        let (i0, i1, j0, j1) = (fa(a.lo), fa(a.hi), fb(b.lo), fb(b.hi));
        if !(i0 >= 0.0 && i1 < self.na as f64 && j0 >= 0.0 && j1 < self.nb as f64) {
            return f64::NEG_INFINITY;
        }
        let mut m = f64::INFINITY;
        for i in i0 as usize..=i1 as usize {
            for &v in &self.v[i * self.nb + j0 as usize..=i * self.nb + j1 as usize] {
                m = m.min(v);
            }
        }
        m
    }

    /// Every state of `s` leaves the workspace within the table's steps (or ends otherwise
    /// without docking): it cannot reach the dock line in that many steps, and its `x` plus
    /// the bound exceeds the workspace on one side.
    fn closes(&self, cfg: &TaskConfig, s: &BoxS) -> bool {
        if s.y.lo <= self.spec.steps as f64 * cfg.params.v.abs() + 1e-6 {
            return false;
        }
        s.x.lo + self.min_over(s.a, s.b) > cfg.x_limit
            || -s.x.hi + self.min_over(s.a.neg(), s.b.neg()) > cfg.x_limit
    }
}

#[derive(Clone, Copy, Debug)]
struct BoxS {
    x: I,
    y: I,
    a: I,
    b: I,
}

fn step_box(cfg: &TaskConfig, s: &BoxS, th: I) -> BoxS {
    let p = &cfg.params;
    let (st, ct) = (sin_i(th), cos_i(th));
    let d_c = ct.scale(-p.v);
    let d_t = d_c.mul(cos_i(s.b));
    let x = s.x.add(d_t.mul(sin_i(s.a)));
    let y = s.y.add(d_t.mul(cos_i(s.a)));
    let d_alpha = asin_i(d_c.mul(sin_i(s.b)).scale(1.0 / p.trailer_length)).neg();
    let d_beta = asin_i(st.scale(-p.v).scale(1.0 / p.cab_length)).neg();
    let b = match cfg.model {
        Model::Paper => s.b.add(d_beta),
        Model::Kinematic => s.b.add(d_beta).add(d_alpha.neg()),
    };
    BoxS {
        x: x.widen(WIDEN),
        y: y.widen(WIDEN),
        a: s.a.add(d_alpha).widen(WIDEN),
        b: b.widen(WIDEN),
    }
}

/// Every state of the box (after a step) ends the episode without docking.
fn closed(cfg: &TaskConfig, s: &BoxS) -> bool {
    if s.y.lo <= 0.0 {
        return false; // it might reach the dock line
    }
    let jk = cfg.jackknife_deg.to_radians() + WIDEN;
    let jackknifed = s.b.lo > jk || s.b.hi < -jk;
    let out = s.x.lo > cfg.x_limit || s.x.hi < -cfg.x_limit || s.y.lo > cfg.y_max;
    jackknifed || out
}

fn full_range() -> I {
    let t = (MAX_ANGLE_DEG + 1e-6).to_radians();
    I { lo: -t, hi: t }
}

fn halves(th: I) -> (I, I) {
    let m = 0.5 * (th.lo + th.hi);
    (I { lo: th.lo, hi: m }, I { lo: m, hi: th.hi })
}

fn start_box(s: &State) -> BoxS {
    BoxS {
        x: I::point(s.x),
        y: I::point(s.y),
        a: I::point(s.alpha),
        b: I::point(s.beta),
    }
}

/// Limits of the search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most steps a proof looks ahead.
    pub depth: u32,
    /// Most nodes visited.
    pub nodes: u64,
    /// Narrowest steering interval split, radians.
    pub min_width: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            depth: 8,
            nodes: 200_000,
            min_width: 0.05f64.to_radians(),
        }
    }
}

struct Search<'a> {
    cfg: &'a TaskConfig,
    steering: Steering<'a>,
    table: Option<&'a ValueTable>,
    lim: Limits,
    nodes: u64,
}

impl Search<'_> {
    fn prove(&mut self, s: &BoxS, th: I, depth: u32, out: &mut String) -> bool {
        self.nodes += 1;
        if self.nodes > self.lim.nodes {
            return false;
        }
        if th == full_range() {
            if let Some(t) = self.table {
                if t.closes(self.cfg, s) {
                    out.push('V');
                    return true;
                }
            }
        }
        let Some(eff) = self.steering.effective(th, s) else {
            out.push('C');
            return true;
        };
        let s1 = step_box(self.cfg, s, eff);
        if closed(self.cfg, &s1) {
            out.push('C');
            return true;
        }
        let mark = out.len();
        // Narrow intervals first: a wide one gives a loose box.
        let wide = eff.width() > full_range().width() / 8.0;
        if !wide && depth > 1 && s1.y.lo > 0.0 {
            out.push('N');
            if self.prove(&s1, full_range(), depth - 1, out) {
                return true;
            }
            out.truncate(mark);
        }
        if eff.width() > self.lim.min_width {
            let (l, r) = halves(th);
            out.push('S');
            if self.prove(s, l, depth, out) && self.prove(s, r, depth, out) {
                return true;
            }
            out.truncate(mark);
        }
        false
    }
}

/// A proof that no steering sequence within +-30 degrees docks from `s` (`steer` mode), or
/// `None` if none is found within `lim`.
pub fn prove(cfg: &TaskConfig, s: &State, lim: Limits) -> Option<String> {
    prove_with(cfg, s, lim, Steering::Free, None)
}

/// A proof that no action sequence of the mode `steering` stands for docks from `s`, or `None`
/// if none is found within `lim`; with `table` (built for the same `cfg` and `steering`) a
/// box the table closes is a leaf `V`.
pub fn prove_with(
    cfg: &TaskConfig,
    s: &State,
    lim: Limits,
    steering: Steering<'_>,
    table: Option<&ValueTable>,
) -> Option<String> {
    let mut search = Search {
        cfg,
        steering,
        table,
        lim,
        nodes: 0,
    };
    let mut out = String::new();
    search
        .prove(&start_box(s), full_range(), lim.depth, &mut out)
        .then_some(out)
}

/// Rechecks a stored `steer`-mode proof from `s`: `true` only if the tree is well formed,
/// complete and every `C` leaf holds.
pub fn check(cfg: &TaskConfig, s: &State, proof: &str) -> bool {
    check_with(cfg, s, proof, Steering::Free, None)
}

/// Nesting a stored proof may have (splits and steps together).
const MAX_NESTING: u32 = 4096;

/// Rechecks a stored proof from `s` under `steering` (and `table`, which must be the one built
/// for `cfg` and `steering`, for `V` leaves): `true` only if the tree is well formed, complete
/// and every leaf holds.
pub fn check_with(
    cfg: &TaskConfig,
    s: &State,
    proof: &str,
    steering: Steering<'_>,
    table: Option<&ValueTable>,
) -> bool {
    #[allow(clippy::too_many_arguments)]
    fn rec(
        cfg: &TaskConfig,
        st: Steering<'_>,
        table: Option<&ValueTable>,
        s: &BoxS,
        th: I,
        p: &[u8],
        k: &mut usize,
        depth: u32,
    ) -> bool {
        if depth > MAX_NESTING {
            return false;
        }
        let Some(&c) = p.get(*k) else { return false };
        *k += 1;
        match c {
            b'V' => table.is_some_and(|t| t.closes(cfg, s)),
            b'C' => match st.effective(th, s) {
                None => true,
                Some(e) => closed(cfg, &step_box(cfg, s, e)),
            },
            b'N' => {
                let Some(e) = st.effective(th, s) else {
                    // Vacuous: the mode cannot steer so; the subtree need only be well formed.
                    return skip(p, k, depth + 1);
                };
                let s1 = step_box(cfg, s, e);
                s1.y.lo > 0.0 && rec(cfg, st, table, &s1, full_range(), p, k, depth + 1)
            }
            b'S' => {
                let (l, r) = halves(th);
                rec(cfg, st, table, s, l, p, k, depth + 1)
                    && rec(cfg, st, table, s, r, p, k, depth + 1)
            }
            _ => false,
        }
    }
    /// Steps over one well-formed tree.
    fn skip(p: &[u8], k: &mut usize, depth: u32) -> bool {
        if depth > MAX_NESTING {
            return false;
        }
        let Some(&c) = p.get(*k) else { return false };
        *k += 1;
        match c {
            b'C' | b'V' => true,
            b'N' => skip(p, k, depth + 1),
            b'S' => skip(p, k, depth + 1) && skip(p, k, depth + 1),
            _ => false,
        }
    }
    let p = proof.as_bytes();
    let mut k = 0;
    rec(
        cfg,
        steering,
        table,
        &start_box(s),
        full_range(),
        p,
        &mut k,
        0,
    ) && k == p.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::step;

    #[test]
    fn the_box_encloses_the_step() {
        let cfg = TaskConfig::default();
        let s = State::from_degrees(-20.0, 80.0, 170.0, 60.0);
        for model in [Model::Paper, Model::Kinematic] {
            let cfg = TaskConfig { model, ..cfg };
            let th = I { lo: -0.3, hi: 0.1 };
            let b = step_box(&cfg, &start_box(&s), th);
            for k in 0..=20 {
                let t = th.lo + (th.hi - th.lo) * k as f64 / 20.0;
                let n = step(model, &cfg.params, &s, t);
                assert!(b.x.lo <= n.x && n.x <= b.x.hi);
                assert!(b.y.lo <= n.y && n.y <= b.y.hi);
                assert!(b.b.lo <= n.beta && n.beta <= b.b.hi);
                // alpha is wrapped by the step, not by the box.
                let a = s.alpha + (n.alpha - s.alpha + PI).rem_euclid(TAU) - PI;
                assert!(b.a.lo <= a && a <= b.a.hi, "{a} {:?}", b.a);
            }
        }
    }

    #[test]
    fn a_start_at_the_wall_heading_out_is_proved_and_rechecked() {
        let cfg = TaskConfig::default();
        // 0.55 from the wall: every steering leaves in the first step.
        let s = State::from_degrees(-99.45, 50.81, 51.55, -1.2);
        assert_eq!(prove(&cfg, &s, Limits::default()).as_deref(), Some("C"));
        // 2.59 from the wall: it takes a deeper tree.
        let s = State::from_degrees(97.41, 78.02, -78.52, 8.34);
        let proof = prove(&cfg, &s, Limits::default()).expect("a proof");
        assert!(proof.len() > 1 && proof.contains('N'), "{proof}");
        assert!(check(&cfg, &s, &proof));
        // A cut or foreign proof fails, and so does the proof from another start.
        assert!(!check(&cfg, &s, &proof[..proof.len() - 1]));
        assert!(!check(&cfg, &s, "C"));
        assert!(!check(&cfg, &s, &format!("{proof}C")));
        let inside = State::from_degrees(90.0, 78.02, -78.52, 8.34);
        assert!(!check(&cfg, &inside, &proof));
    }

    #[test]
    fn a_dockable_start_has_no_proof() {
        let cfg = TaskConfig::default();
        let s = State::from_degrees(0.0, 100.0, 0.0, 0.0);
        let lim = Limits {
            nodes: 2000,
            ..Limits::default()
        };
        assert!(prove(&cfg, &s, lim).is_none());
    }

    fn setpoint_engine() -> Engine {
        crate::control::default_flc_c()
    }

    #[test]
    fn the_flc_c_bound_contains_flc_c_on_its_interval() {
        let e = setpoint_engine();
        let t = TrackerBound::new(&e).expect("FLC_C has one input");
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = |lo: f64, hi: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        let mut worst_gap = 0.0f64;
        for k in 0..3000 {
            let a = rnd(-80.0, 80.0);
            // Narrow to wide intervals, some beyond the input range (clamped).
            let w = [1e-6, 0.01, 0.3, 3.0, 40.0][k % 5] * rnd(0.0, 1.0);
            let (lo, hi) = t.bound(a, a + w);
            assert!(lo <= hi, "{a} {w}: {lo} {hi}");
            for j in 0..=20 {
                let g = a + w * j as f64 / 20.0;
                let v = e.infer_unchecked(&[g]).value;
                assert!(lo <= v && v <= hi, "FLC_C({g}) = {v} outside [{lo}, {hi}]");
            }
            if w < 0.02 {
                let v = e.infer_unchecked(&[a]).value;
                worst_gap = worst_gap.max((hi - v).max(v - lo));
            }
        }
        // Tight on narrow intervals: FLC_C's slope is at most about 4.
        assert!(worst_gap < 0.3, "{worst_gap}");
        // The saturation: every gamma beyond 19 gives the same full lock.
        let (lo, hi) = t.bound(25.0, 200.0);
        let full = e.infer_unchecked(&[30.0]).value;
        assert!(
            lo <= full && full <= hi && hi - lo < 1e-6,
            "{lo} {hi} {full}"
        );
    }

    #[test]
    fn setpoint_steering_is_capped_near_thirty_degrees_of_hitch() {
        let e = setpoint_engine();
        let t = TrackerBound::new(&e).unwrap();
        let st = Steering::Setpoint(&t);
        // beta = 40: every setpoint asks for less hitch, so theta is negative (steers back).
        let b = I::point(40f64.to_radians());
        let r = st.range(b);
        assert!(r.hi < 0.0, "{r:?}");
        // beta = 0: both ways, up to FLC_C's full lock (about 26.4 degrees), not 30.
        let r = st.range(I::point(0.0));
        assert!(
            r.lo < -0.4 && r.hi > 0.4 && r.hi < 27f64.to_radians(),
            "{r:?}"
        );
    }

    /// Coarse, so that it builds in a test; the shipped one is finer.
    fn coarse() -> TableSpec {
        TableSpec {
            steps: 12,
            cell_alpha: 0.5,
            cell_beta: 1.0,
            piece: 2.0,
        }
    }

    #[test]
    fn the_value_table_bounds_random_action_sequences() {
        use crate::control::{controls, ActionMode, FlcC, SetpointTracker};
        use crate::dynamics::step;
        let e = setpoint_engine();
        let t = TrackerBound::new(&e).unwrap();
        let flc = FlcC::default();
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = |lo: f64, hi: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        for model in [Model::Paper, Model::Kinematic] {
            let cfg = TaskConfig {
                model,
                ..TaskConfig::default()
            };
            let spec = coarse();
            let table = ValueTable::new(&cfg, Steering::Setpoint(&t), spec);
            let mut finite = 0;
            for _ in 0..4000 {
                let s0 = State::from_degrees(0.0, 100.0, rnd(-150.0, 0.0), rnd(-40.0, 40.0));
                let b = start_box(&s0);
                let bound = table.min_over(b.a, b.b);
                if bound.is_finite() {
                    finite += 1;
                }
                // A random policy of setpoints: constant, bang-bang or noise.
                let kind = rnd(0.0, 3.0) as u32;
                let mut s = s0;
                let mut best = f64::NEG_INFINITY;
                for j in 0..spec.steps {
                    let sp = match kind {
                        0 => 30.0,
                        1 => {
                            if j % 4 < 2 {
                                30.0
                            } else {
                                -30.0
                            }
                        }
                        _ => rnd(-30.0, 30.0),
                    };
                    let (theta, _) = controls(
                        ActionMode::Setpoint,
                        Some(&flc as &dyn SetpointTracker),
                        &s,
                        sp,
                    );
                    s = step(model, &cfg.params, &s, theta.to_radians());
                    best = best.max(s.x - s0.x);
                }
                assert!(best >= bound, "{model:?} {s0:?}: {best} < {bound}");
            }
            assert!(finite > 1000, "{finite}");
        }
    }

    #[test]
    fn a_setpoint_proof_is_rechecked_and_a_tampered_one_fails() {
        let e = setpoint_engine();
        let t = TrackerBound::new(&e).unwrap();
        let st = Steering::Setpoint(&t);
        let cfg = TaskConfig::default();
        // hard-2000 case 1000: 2.6 from the wall heading out at 69 degrees with the hitch at
        // -22; steer mode has no proof within these limits, setpoint mode has one.
        let s = State::from_degrees(
            -97.398_465_325_022_94,
            66.308_366_987_426_77,
            69.336_759_956_193_9,
            -22.004_801_057_438_75,
        );
        let lim = Limits::default();
        assert!(prove(&cfg, &s, lim).is_none());
        let proof = prove_with(&cfg, &s, lim, st, None).expect("a setpoint proof");
        assert!(check_with(&cfg, &s, &proof, st, None));
        // Not a steer-mode proof; cut, extended or rewritten it fails.
        assert!(!check(&cfg, &s, &proof));
        assert!(!check_with(&cfg, &s, &proof[..proof.len() - 1], st, None));
        assert!(!check_with(&cfg, &s, &format!("{proof}C"), st, None));
        let flipped: String = proof
            .chars()
            .map(|c| if c == 'N' { 'C' } else { c })
            .collect();
        assert!(!check_with(&cfg, &s, &flipped, st, None));
        // A steer-mode proof holds in setpoint mode too.
        let wall = State::from_degrees(97.41, 78.02, -78.52, 8.34);
        let p = prove(&cfg, &wall, lim).unwrap();
        assert!(check_with(&cfg, &wall, &p, st, None));
        // A `V` leaf needs the table.
        assert!(!check_with(&cfg, &s, "V", st, None));
    }

    #[test]
    fn a_value_table_leaf_is_checked_against_the_table() {
        let e = setpoint_engine();
        let t = TrackerBound::new(&e).unwrap();
        let st = Steering::Setpoint(&t);
        let cfg = TaskConfig::default();
        let table = ValueTable::new(&cfg, st, coarse());
        // 4 from the wall heading straight at it: every sequence leaves.
        let s = State::from_degrees(96.0, 100.0, -85.0, 0.0);
        let proof = prove_with(&cfg, &s, Limits::default(), st, Some(&table)).unwrap();
        assert!(proof.contains('V'), "{proof}");
        assert!(check_with(&cfg, &s, &proof, st, Some(&table)));
        // Mirrored, the table covers the other wall.
        let m = State::from_degrees(-96.0, 100.0, 85.0, 0.0);
        let pm = prove_with(&cfg, &m, Limits::default(), st, Some(&table)).unwrap();
        assert!(check_with(&cfg, &m, &pm, st, Some(&table)));
        // Not from the middle, nor from too near the dock line (the table's horizon).
        let mid = State::from_degrees(0.0, 100.0, -85.0, 0.0);
        assert!(!check_with(&cfg, &mid, "V", st, Some(&table)));
        let low = State::from_degrees(96.0, 11.0, -85.0, 0.0);
        assert!(!check_with(&cfg, &low, "V", st, Some(&table)));
    }
}
