//! Closed intervals of `f64` with the operations the box step needs: each result is the hull of
//! the exact range at the bounds' values; the sine, cosine and arcsine (through `detmath`, as
//! the env's step) are widened by 1e-15, above their rounding (under 1 ulp).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::detmath;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct I {
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl I {
    pub(super) fn point(v: f64) -> I {
        I { lo: v, hi: v }
    }
    pub(super) fn add(self, o: I) -> I {
        I {
            lo: self.lo + o.lo,
            hi: self.hi + o.hi,
        }
    }
    pub(super) fn neg(self) -> I {
        I {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
    pub(super) fn mul(self, o: I) -> I {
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
    pub(super) fn scale(self, k: f64) -> I {
        self.mul(I::point(k))
    }
    pub(super) fn widen(self, e: f64) -> I {
        I {
            lo: self.lo - e,
            hi: self.hi + e,
        }
    }
    pub(super) fn width(self) -> f64 {
        self.hi - self.lo
    }
}

/// Whether `[lo, hi]` contains `c + 2 k pi` for some integer k.
fn contains_periodic(i: I, c: f64) -> bool {
    let k = ((i.lo - c) / TAU).ceil();
    c + k * TAU <= i.hi
}

pub(super) fn sin_i(i: I) -> I {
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

pub(super) fn cos_i(i: I) -> I {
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
pub(super) fn asin_i(i: I) -> I {
    let lo = detmath::asin(i.lo.clamp(-1.0, 1.0));
    let hi = detmath::asin(i.hi.clamp(-1.0, 1.0));
    I { lo, hi }.widen(1e-15)
}
