//! Reward constants. The per-step reward is potential-based shaping plus a terminal bonus:
//!
//! `r_t = phi(s_{t+1}) - phi(s_t) + bonus(outcome)`, with
//! `phi(s) = -(hypot(x, y) / 100 + |x| / 10 + |alpha| / 90)` (alpha in degrees), evaluated at
//! the interpolated dock-line crossing on the last step.
//!
//! Bonuses: Docked +10, Missed -5, Jackknifed -10, OutOfBounds -10, Truncated 0. The shaping
//! sums to `phi(final) - phi(initial)`. `phi <= 0` everywhere and a docked ending has
//! `phi >= -(0.03 + 0.3 + 10/90) > -0.45` (standard tolerances), so from the same start every
//! docked episode returns at least `9.55 - phi(initial)` and every other ending at most
//! `-phi(initial)`.

use super::Outcome;
use crate::dynamics::State;

pub const DOCKED: f64 = 10.0;
pub const MISSED: f64 = -5.0;
pub const JACKKNIFED: f64 = -10.0;
pub const OUT_OF_BOUNDS: f64 = -10.0;
pub const TRUNCATED: f64 = 0.0;
/// Distance scale of the potential.
pub const DISTANCE_SCALE: f64 = 100.0;
/// Lateral scale of the potential: an offset from the dock's line of approach costs ten
/// times more than distance along it, so the first thing to fix is x.
pub const LATERAL_SCALE: f64 = 10.0;
/// Angle scale of the potential, degrees.
pub const ANGLE_SCALE_DEG: f64 = 90.0;

#[inline]
pub fn potential(s: &State) -> f64 {
    // sqrt(x^2 + y^2) rather than hypot: the workspace is far from overflow and glibc's
    // hypot costs a sixth of a batch step. Multiplications by the scales' reciprocals (folded
    // at compile time) rather than divisions: a division costs as much as the rest together
    // in the batch's vectorised loop.
    -((s.x * s.x + s.y * s.y).sqrt() * (1.0 / DISTANCE_SCALE)
        + s.x.abs() * (1.0 / LATERAL_SCALE)
        + s.alpha.abs().to_degrees() * (1.0 / ANGLE_SCALE_DEG))
}

#[inline]
pub fn terminal_bonus(o: Outcome) -> f64 {
    match o {
        Outcome::Docked => DOCKED,
        Outcome::Missed => MISSED,
        Outcome::Jackknifed => JACKKNIFED,
        Outcome::OutOfBounds => OUT_OF_BOUNDS,
        Outcome::Truncated => TRUNCATED,
        Outcome::Running => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn docking_beats_every_other_ending_from_the_same_start() {
        // The worst docked ending (at the edge of the standard tolerances) against the best
        // conceivable other ending (phi = 0, the largest non-docking bonus).
        let worst_docked_phi = potential(&State::from_degrees(3.0, 0.0, 10.0, 0.0));
        assert!(worst_docked_phi > -0.45, "{worst_docked_phi}");
        let best_other_bonus = [Outcome::Missed, Outcome::Jackknifed, Outcome::OutOfBounds]
            .into_iter()
            .chain([Outcome::Truncated])
            .map(terminal_bonus)
            .fold(f64::MIN, f64::max);
        assert!(worst_docked_phi + DOCKED > 0.0 + best_other_bonus);
        // phi is never positive.
        for s in [
            State::from_degrees(0.0, 0.0, 0.0, 0.0),
            State::from_degrees(-50.0, 10.0, 170.0, 0.0),
        ] {
            assert!(potential(&s) <= 0.0);
        }
    }
}
