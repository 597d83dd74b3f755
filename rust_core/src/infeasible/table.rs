//! A table, per cell of heading and hitch angle, bounding from below how far toward a side
//! wall every action sequence takes the rig ([`ValueTable`]): the `V` leaves of a proof.

use std::f64::consts::TAU;

use super::interval::{asin_i, cos_i, sin_i, I};
use super::{BoxS, Steering, WIDEN};
use crate::dynamics::Model;
use crate::task::TaskConfig;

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
    pub(super) fn min_over(&self, a: I, b: I) -> f64 {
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
    pub(super) fn closes(&self, cfg: &TaskConfig, s: &BoxS) -> bool {
        if s.y.lo <= self.spec.steps as f64 * cfg.params.v.abs() + 1e-6 {
            return false;
        }
        s.x.lo + self.min_over(s.a, s.b) > cfg.x_limit
            || -s.x.hi + self.min_over(s.a.neg(), s.b.neg()) > cfg.x_limit
    }
}
