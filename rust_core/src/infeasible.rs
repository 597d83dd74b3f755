//! Infeasibility proofs: interval branch-and-bound over steering intervals on equations (2) to
//! (7), showing that **every** steering sequence from a start ends without docking (it leaves
//! the workspace or jackknifes) within a few steps.
//!
//! A proof is a tree over steering intervals, written in preorder as a string:
//! - `C`: every steering in the node's interval, applied to every state of the node's box,
//!   ends the episode without docking in this step (the box after the step lies entirely above
//!   the dock line and entirely past the jackknife limit or entirely outside the workspace);
//! - `S` followed by two trees: the interval is bisected at its midpoint, each half proved;
//! - `N` followed by a tree: the step with this interval keeps the rig running, and the next
//!   step, over the whole steering range (+-30 degrees), is proved from the box after it.
//!
//! The root's interval is the whole steering range. Steering is theta itself: any action mode
//! whose steering stays within +-30 degrees (steer, setpoint, residual) is covered.
//!
//! The interval arithmetic encloses the env's floating-point step: every operation's result
//! is the hull of its exact range at the bounds' values, and each step's box is widened by
//! `1e-9` (far above the rounding of a step, under 1e-12 here, and of `detmath`'s sines and
//! arcsines, under 1 ulp); the steering range is widened by 1e-6 degrees.
//! [`check`] rechecks a stored proof with the same arithmetic.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::control::MAX_ANGLE_DEG;
use crate::detmath;
use crate::dynamics::{Model, State};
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
    lim: Limits,
    nodes: u64,
}

impl Search<'_> {
    fn prove(&mut self, s: &BoxS, th: I, depth: u32, out: &mut String) -> bool {
        self.nodes += 1;
        if self.nodes > self.lim.nodes {
            return false;
        }
        let s1 = step_box(self.cfg, s, th);
        if closed(self.cfg, &s1) {
            out.push('C');
            return true;
        }
        let mark = out.len();
        // Narrow intervals first: a wide one gives a loose box.
        let wide = th.width() > full_range().width() / 8.0;
        if !wide && depth > 1 && s1.y.lo > 0.0 {
            out.push('N');
            if self.prove(&s1, full_range(), depth - 1, out) {
                return true;
            }
            out.truncate(mark);
        }
        if th.width() > self.lim.min_width {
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

/// A proof that no steering sequence docks from `s`, or `None` if none is found within
/// `lim`.
pub fn prove(cfg: &TaskConfig, s: &State, lim: Limits) -> Option<String> {
    let mut search = Search { cfg, lim, nodes: 0 };
    let mut out = String::new();
    search
        .prove(&start_box(s), full_range(), lim.depth, &mut out)
        .then_some(out)
}

/// Rechecks a stored proof from `s`: `true` only if the tree is well formed, complete and
/// every `C` leaf holds.
pub fn check(cfg: &TaskConfig, s: &State, proof: &str) -> bool {
    fn rec(cfg: &TaskConfig, s: &BoxS, th: I, p: &[u8], k: &mut usize, depth: u32) -> bool {
        if depth > 64 {
            return false;
        }
        let Some(&c) = p.get(*k) else { return false };
        *k += 1;
        match c {
            b'C' => closed(cfg, &step_box(cfg, s, th)),
            b'N' => {
                let s1 = step_box(cfg, s, th);
                s1.y.lo > 0.0 && rec(cfg, &s1, full_range(), p, k, depth + 1)
            }
            b'S' => {
                let (l, r) = halves(th);
                rec(cfg, s, l, p, k, depth + 1) && rec(cfg, s, r, p, k, depth + 1)
            }
            _ => false,
        }
    }
    let p = proof.as_bytes();
    let mut k = 0;
    rec(cfg, &start_box(s), full_range(), p, &mut k, 0) && k == p.len()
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
}
