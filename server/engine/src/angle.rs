//! Angles: the one wrapping to (-π, π] used by expressions (`wrap`), goal
//! bearings, effects and planners.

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
}
