//! Floating-point error helpers, in one place (as pbrt-v4 keeps them in
//! `util/float.h`): the unit roundoff, `gamma(n)`, and the step to the next
//! float away from a surface.

/// `u = 2^-53`: the relative error of one correctly rounded f64 operation.
pub const UNIT_ROUNDOFF: f64 = f64::EPSILON * 0.5;

/// `2^-24`: the same for f32, as an f64.
pub const UNIT_ROUNDOFF_F32: f64 = f32::EPSILON as f64 * 0.5;

/// `gamma(n) = n u / (1 - n u)` with `u` the f64 unit roundoff: a bound on
/// the relative error of `n` chained f64 operations (pbrt-v4's `gamma`).
pub fn gamma(n: u32) -> f64 {
    let nu = f64::from(n) * UNIT_ROUNDOFF;
    nu / (1.0 - nu)
}

/// `p` one float further in the direction of `towards`' sign (`p` itself
/// for a zero `towards`): where an addition may have rounded back.
pub fn step_towards(p: f64, towards: f64) -> f64 {
    if towards > 0.0 {
        p.next_up()
    } else if towards < 0.0 {
        p.next_down()
    } else {
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_bounds_n_roundings_and_the_step_moves_one_float() {
        assert_eq!(gamma(0), 0.0);
        // n u (1 + n u + ...): just above n u for small n.
        let g = gamma(8);
        assert!(g > 8.0 * UNIT_ROUNDOFF && g < 8.0 * UNIT_ROUNDOFF * (1.0 + 1e-14));
        assert_eq!(step_towards(1.0, 1.0), 1.0 + f64::EPSILON);
        assert_eq!(step_towards(1.0, -2.0), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(step_towards(1.0, 0.0), 1.0);
        assert_eq!(UNIT_ROUNDOFF_F32, 2f64.powi(-24));
    }
}
