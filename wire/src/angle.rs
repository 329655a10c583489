//! Angles, one home for the service, the engine, the store and the CLI: the
//! wrapping to (-π, π] used by expressions (`wrap`), goal bearings, effects,
//! planners and the printed poses, and the heading difference ([`diff`]).

use std::f64::consts::{PI, TAU};

/// Maps an angle to (-π, π]: `wrap(π) = wrap(-π) = wrap(3π) = π`; exact for
/// an angle already in range, one rounding otherwise.
pub fn wrap(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a; // already in range: exact, and the common case
    }
    let r = a.rem_euclid(TAU); // [0, τ], exact remainder then one rounding
    if r > PI {
        r - TAU // exact (Sterbenz), lands in (-π, 0]
    } else {
        r
    }
}

/// |a − b| modulo 2π, in [0, π]: the heading difference of two poses or effects.
pub fn diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    if d > PI {
        TAU - d
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_into_the_half_open_interval() {
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), PI);
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap(-0.5 - 2.0 * PI) + 0.5).abs() < 1e-12);
        assert_eq!(wrap(-1e-300), -1e-300);
        assert!(wrap(-PI + 1e-15) > -PI);
    }

    #[test]
    fn the_difference_is_taken_across_plus_minus_pi() {
        assert_eq!(diff(0.5, 0.25), 0.25);
        assert!((diff(3.0, -3.0) - (TAU - 6.0)).abs() < 1e-12);
        assert!((diff(-3.0, 3.0) - (TAU - 6.0)).abs() < 1e-12);
        assert_eq!(diff(PI, -PI), 0.0);
        assert!(diff(0.0, PI) <= PI);
    }
}
