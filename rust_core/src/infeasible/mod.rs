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
//!   step, over the whole steering range (+-30 degrees), is proved from the box after it;
//! - `V` (only with a [`ValueTable`], see [`prove_with`]): the table closes the node's box:
//!   no state of it can reach the dock line within the table's steps, and every action
//!   sequence takes it out of the workspace within them (unless the episode ends otherwise
//!   first).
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
//!
//! Here: the search and the recheck over the box step, and the steering of each mode; by
//! job, `interval` (the interval type and its sine, cosine and arcsine), `tracker`
//! ([`TrackerBound`], the sound bound of FLC_C's output) and `table` ([`ValueTable`], the
//! bound on the way to a side wall behind the `V` leaves).

mod interval;
mod table;
mod tracker;

pub use table::{TableSpec, ValueTable};
pub use tracker::TrackerBound;

use crate::control::MAX_ANGLE_DEG;
use crate::dynamics::{Model, State};
use crate::task::TaskConfig;
use interval::{asin_i, cos_i, sin_i, I};

/// How much each step's box is widened (see the module's doc).
const WIDEN: f64 = 1e-9;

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
    use crate::fuzzy::Engine;
    use std::f64::consts::{PI, TAU};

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
