//! The fast path's row paths, which [`Engine::infer_unchecked`] and [`Engine::infer_block`]
//! dispatch to: the direct path's entry (`Engine::infer_direct`, see [`super::Direct`]) and the
//! small-scratch path (`Engine::infer_small`) for engines of at most `SMALL_OUT` output terms
//! and `SMALL_IN` input terms.

use super::NONE;
use crate::fuzzy::{centroid, membership, Engine, Inference};

/// Engines with at most this many output terms and input terms take the small-scratch path:
/// up to the clip levels the general path's arithmetic, so its bits; the centroid is then the
/// closed form where the output has the structure (`FastOutput`: not the same bits, within
/// 1e-12 of the output range), else the general path's, on scratch sized by these (the same
/// bits). See `Engine::infer_unchecked`.
const SMALL_OUT: usize = 8;
const SMALL_IN: usize = 32;
const SMALL_BREAKS: usize = 4 * SMALL_OUT + 2;

impl Engine {
    /// One row of `infer_block` on an engine with the direct path: its centroid, else what
    /// `infer_unchecked` falls back to (the small path's value, or the general path's on an
    /// engine too large for the small path's scratch).
    #[inline(always)]
    pub(in crate::fuzzy) fn infer_direct_row(&self, row: &[f64]) -> f64 {
        match self.infer_direct(row) {
            Some(v) => v,
            None if self.is_small() => self.infer_small::<true>(row).value,
            None => self.infer_general(row).value,
        }
    }

    /// The direct path's centroid, if the engine has it and the row's aggregate has an area
    /// (see `fast::Direct`).
    #[inline(always)]
    pub(in crate::fuzzy) fn infer_direct(&self, inputs: &[f64]) -> Option<f64> {
        let c = &self.compiled;
        let d = c.direct.as_ref()?;
        let fo = c.fast_out.as_ref()?;
        d.infer(&c.sparse, &c.inputs, &c.in_points, fo, inputs)
    }

    #[inline(always)]
    pub(in crate::fuzzy) fn is_small(&self) -> bool {
        let c = &self.compiled;
        c.out_points.len() <= SMALL_OUT && c.in_points.len() <= SMALL_IN
    }

    /// The small-scratch path of [`Engine::infer_unchecked`] (see there): sparse memberships,
    /// only the rules that can fire, then with `CLOSED` the closed-form centroid where the
    /// output has it (falling back to the general path's centroid when that gives `None`),
    /// without `CLOSED` the general path's centroid, so the general path's bits
    /// ([`Engine::infer_same_bits`]). Only for engines where `is_small` holds.
    #[inline]
    pub(in crate::fuzzy) fn infer_small<const CLOSED: bool>(&self, inputs: &[f64]) -> Inference {
        let c = &self.compiled;
        let mut mu = [0.0f64; SMALL_IN];
        // Input 0's candidate terms (local indices), or all of them.
        let mut pivot = [NONE; SMALL_IN];
        let mut n_pivot = 0usize;
        for (i, &(lo, hi, start, end)) in c.inputs.iter().enumerate() {
            let x = inputs[i].clamp(lo, hi);
            match &c.sparse[i] {
                Some(sp) => {
                    for &t in sp.cands(x) {
                        if t != NONE {
                            let t = t as usize;
                            mu[t] = membership(&c.in_points[t], x);
                            if i == 0 {
                                pivot[n_pivot] = t as u16;
                                n_pivot += 1;
                            }
                        }
                    }
                }
                None => {
                    for (m, p) in mu[start..end].iter_mut().zip(&c.in_points[start..end]) {
                        *m = membership(p, x);
                    }
                    if i == 0 {
                        for t in start..end {
                            pivot[n_pivot] = t as u16;
                            n_pivot += 1;
                        }
                    }
                }
            }
        }
        let mut heights = [0.0f64; SMALL_OUT];
        let mut fire = |r: u16| {
            let r = r as usize;
            let mut s = 1.0f64;
            for &a in &c.ante[c.rule_start[r] as usize..c.rule_end[r] as usize] {
                s = s.min(mu[a as usize]);
            }
            let t = c.consequent[r] as usize;
            if s > heights[t] {
                heights[t] = s;
            }
        };
        // Input 0 starts at global term 0: its candidates index `pivot_rules` directly.
        for &t in &pivot[..n_pivot] {
            let t = t as usize;
            if mu[t] > 0.0 {
                for &r in &c.pivot_rules[t] {
                    fire(r);
                }
            }
        }
        for &r in &c.free_rules {
            fire(r);
        }
        if let (true, Some(fo)) = (CLOSED, &c.fast_out) {
            if let Some(value) = fo.centroid(&heights[..c.out_points.len()]) {
                return Inference { value, fired: true };
            }
        }
        // Only the terms with a positive clip level, in order: the centroid skips the others
        // anyway, so this is the same arithmetic, with scratch sized for what fired.
        let mut pts = [[0.0f64; 4]; SMALL_OUT];
        let mut hts = [0.0f64; SMALL_OUT];
        let mut n = 0usize;
        for (p, &h) in c.out_points.iter().zip(&heights) {
            if h > 0.0 {
                pts[n] = *p;
                hts[n] = h;
                n += 1;
            }
        }
        let (lo, hi) = c.out_range;
        let (pts, hts) = (&pts[..n], &hts[..n]);
        let value = match n {
            0 => None,
            1 | 2 => centroid::centroid_cap::<2, 10>(pts, hts, lo, hi),
            3 | 4 => centroid::centroid_cap::<4, 18>(pts, hts, lo, hi),
            _ => centroid::centroid_cap::<SMALL_OUT, SMALL_BREAKS>(pts, hts, lo, hi),
        };
        match value {
            Some(value) => Inference { value, fired: true },
            None => Inference {
                value: c.fallback,
                fired: false,
            },
        }
    }
}
