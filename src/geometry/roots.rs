//! Robust root finding for ray-surface equations.
//!
//! Two helpers, each written against a named failure of the textbook formula:
//! - [`quadratic`]: `(-b ± sqrt(b² - 4ac)) / 2a` loses the small root to
//!   cancellation when `b² ≫ 4ac` (a far camera); we use pbrt's
//!   `q = -(b + copysign(sqrt(disc), b)) / 2`, `t0 = q / a`, `t1 = c / q`,
//!   with the discriminant supplied by the caller in a cancellation-free form.
//! - [`polynomial_roots`]: the closed-form quartic (Ferrari) loses roots of the
//!   torus on grazing rays and far cameras, where its cubic resolvent is
//!   ill-conditioned. We isolate roots instead: the real roots of `p'` split the
//!   interval into pieces on which `p` is monotone, so each piece holds at most
//!   one root, found by safeguarded Newton (bisection whenever Newton leaves the
//!   bracket). Recursing on `p'`, `p''` … needs no root of any degree above one in
//!   closed form, so no root is lost to a resolvent, and a near-double root
//!   (grazing ray) is still bracketed by the critical point between its halves.

/// Roots of `a t² + 2 b_half t + c` given `disc_quarter = b_half² - a c`, computed
/// by the caller without cancellation. Returns `(t0, t1)` ascending, or `None`
/// when the discriminant is negative.
pub fn quadratic(a: f64, b_half: f64, c: f64, disc_quarter: f64) -> Option<(f64, f64)> {
    if disc_quarter < 0.0 || a == 0.0 {
        return None;
    }
    let q = -(b_half + disc_quarter.sqrt().copysign(b_half));
    if q == 0.0 {
        // b = 0 and disc = 0: the double root is 0.
        return Some((0.0, 0.0));
    }
    let (t0, t1) = (q / a, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// Evaluates `c[0] + c[1] x + … + c[n] x^n` (Horner) and its derivative.
fn eval_with_derivative(c: &[f64], x: f64) -> (f64, f64) {
    let mut p = 0.0;
    let mut dp = 0.0;
    for &k in c.iter().rev() {
        dp = dp * x + p;
        p = p * x + k;
    }
    (p, dp)
}

fn eval(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |p, &k| p * x + k)
}

/// The one root of a polynomial that is monotone on `[lo, hi]` and changes sign there.
fn refine_bracketed(c: &[f64], mut lo: f64, mut hi: f64, f_lo: f64) -> f64 {
    let lo_negative = f_lo < 0.0;
    let mut x = 0.5 * (lo + hi);
    for _ in 0..100 {
        let (f, df) = eval_with_derivative(c, x);
        if f == 0.0 {
            return x;
        }
        if (f < 0.0) == lo_negative {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - f / df;
        // Newton may leave the bracket (flat derivative, or a poor start): bisect then.
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 4.0 * f64::EPSILON * x.abs().max(f64::MIN_POSITIVE)
            || hi - lo <= f64::EPSILON * hi.abs()
        {
            return next;
        }
        x = next;
    }
    x
}

/// Up to 4 roots, ascending.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Roots {
    values: [f64; 4],
    len: usize,
}

impl Roots {
    fn push(&mut self, x: f64) {
        if self.len < 4 && (self.len == 0 || self.values[self.len - 1] < x) {
            self.values[self.len] = x;
            self.len += 1;
        }
    }

    /// The roots found, ascending.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// All real roots in `[lo, hi]` of the polynomial with coefficients `c` (lowest
/// degree first, degree 1 to 4, leading coefficient non-zero), ascending.
pub fn polynomial_roots(c: &[f64], lo: f64, hi: f64) -> Roots {
    let mut out = Roots::default();
    each_root(c, lo, hi, &mut |x| {
        out.push(x);
        true
    });
    out
}

/// The smallest real root in `[lo, hi]`, as [`polynomial_roots`] would give it
/// first, without the work of the roots after it (a ray needs only its
/// first hit).
pub fn first_polynomial_root(c: &[f64], lo: f64, hi: f64) -> Option<f64> {
    let mut first = None;
    each_root(c, lo, hi, &mut |x| {
        first = Some(x);
        false
    });
    first
}

/// Hands each real root in `[lo, hi]` to `emit`, ascending, until `emit`
/// returns false; returns whether every root was handed over.
///
/// Lazily: the critical points that bound the monotone pieces come from
/// the derivative's own `each_root` one at a time, so once the first root
/// is found nothing beyond it is refined (for a torus hit, the cubic's later
/// roots and the quartic's later pieces). Each root is computed exactly as
/// from the complete list of critical points (its bracket and its Newton
/// steps depend only on the pieces before it), so the roots are the same,
/// bit for bit; as [`Roots::push`] keeps them, a root not above the last
/// one handed over (a double root found twice) is skipped.
fn each_root(c: &[f64], lo: f64, hi: f64, emit: &mut dyn FnMut(f64) -> bool) -> bool {
    let degree = c.len().saturating_sub(1);
    if degree == 0 || lo.is_nan() || hi.is_nan() || lo > hi {
        return true;
    }
    let mut last: Option<f64> = None;
    let mut count = 0;
    let mut push = |x: f64| -> bool {
        if count < 4 && last.is_none_or(|l| l < x) {
            last = Some(x);
            count += 1;
            emit(x)
        } else {
            true
        }
    };
    if degree == 1 {
        if c[1] != 0.0 {
            let x = -c[0] / c[1];
            if x >= lo && x <= hi {
                return push(x);
            }
        }
        return true;
    }
    // Derivative coefficients: k * c[k] at degree k - 1.
    let mut d = [0.0; 4];
    for k in 1..=degree {
        d[k - 1] = k as f64 * c[k];
    }
    let mut a = lo;
    let mut fa = eval(c, a);
    if fa == 0.0 && !push(a) {
        return false;
    }
    // The piece from the last critical point (or `lo`) to `b`.
    let mut piece = |b: f64| -> bool {
        let fb = eval(c, b);
        let going = if fb == 0.0 {
            push(b)
        } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
            push(refine_bracketed(c, a, b, fa))
        } else {
            true
        };
        a = b;
        fa = fb;
        going
    };
    // Every critical point bounds a monotone piece, in order, then `hi`.
    each_root(&d[..degree], lo, hi, &mut piece) && piece(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn product(roots: &[f64]) -> Vec<f64> {
        // Expands prod (x - r) into coefficients, lowest degree first.
        let mut c = vec![1.0];
        for &r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (k, &ck) in c.iter().enumerate() {
                next[k + 1] += ck;
                next[k] -= r * ck;
            }
            c = next;
        }
        c
    }

    #[test]
    fn quadratic_keeps_the_small_root_when_b_dominates() {
        // x² - 1e8 x + 1 = 0: roots 1e8 and 1e-8 (to 1e-16); the textbook formula gives 0 or 7.45e-9.
        let (t0, t1) = quadratic(1.0, -0.5e8, 1.0, 0.25e16 - 1.0).expect("real roots");
        assert!((t0 - 1e-8).abs() < 1e-20, "{t0}");
        assert!((t1 - 1e8).abs() < 1e-6, "{t1}");
    }

    #[test]
    fn quartic_roots_are_isolated_including_close_pairs() {
        // A pair 1e-7 apart is only defined to ~1e-8 by f64 coefficients: rounding
        // them by eps moves such roots by about eps / (1e-7 * |p''|), hence its bound.
        for (roots, bound) in [
            (vec![0.1, 0.2, 0.7, 1.5], 1e-12),
            (vec![0.5, 0.5 + 1e-7, 1.0, 1.2], 1e-8),
            (vec![-0.3, 0.0, 0.9, 1.9], 1e-12),
        ] {
            let found = polynomial_roots(&product(&roots), -1.0, 2.0);
            assert_eq!(found.as_slice().len(), 4, "{roots:?} -> {found:?}");
            for (f, r) in found.as_slice().iter().zip(&roots) {
                assert!((f - r).abs() < bound, "{roots:?} -> {found:?}");
            }
        }
    }

    #[test]
    fn the_first_root_is_the_first_of_all_roots() {
        for roots in [
            vec![0.1, 0.2, 0.7, 1.5],
            vec![0.5, 0.5 + 1e-7, 1.0, 1.2],
            vec![1.5, 1.6, 3.0, 4.0],
        ] {
            let c = product(&roots);
            assert_eq!(
                first_polynomial_root(&c, 0.0, 2.0),
                polynomial_roots(&c, 0.0, 2.0).as_slice().first().copied()
            );
        }
        assert_eq!(
            first_polynomial_root(&product(&[3.0, 4.0, 5.0, 6.0]), 0.0, 2.0),
            None
        );
    }

    #[test]
    fn roots_outside_the_interval_are_not_reported() {
        let found = polynomial_roots(&product(&[0.1, 0.2, 3.0, 4.0]), 0.15, 2.0);
        assert_eq!(found.as_slice().len(), 1);
        assert!((found.as_slice()[0] - 0.2).abs() < 1e-12);
    }
}
