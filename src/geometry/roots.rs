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

use crate::lanes::{Simd, Vector, VectorMask};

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

/// [`quadratic`] on lanes, each lane the scalar operations in the scalar
/// order (so each lane is the scalar roots, bit for bit): `(t0, t1)`
/// ascending, both 0 for the double root at 0, meaningful only where
/// `disc_quarter >= 0` and `a > 0` (the caller's mask). `a: None` is a monic
/// quadratic (a = 1), whose division `q / 1` is exact and left out: the
/// sphere's, the hot one.
#[inline(always)]
pub fn quadratic_lanes<V: Simd>(a: Option<V>, b_half: V, c: V, disc_quarter: V) -> (V, V) {
    let zero = V::splat(<V::Scalar as num_traits::Zero>::zero());
    // As the scalar form: no cancellation between b and the root's sqrt.
    let q = -(b_half + disc_quarter.sqrt().copysign(b_half));
    let double_zero = q.equals(zero);
    let t0 = match a {
        Some(a) => q / a,
        None => q,
    };
    let t1 = c / q;
    let ordered = t0.le(t1);
    let lo = V::select(double_zero, zero, V::select(ordered, t0, t1));
    let hi = V::select(double_zero, zero, V::select(ordered, t1, t0));
    (lo, hi)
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

/// The first root of `N` quartics at once: [`first_polynomial_root`] of each
/// lane's `c` (lowest degree first) in `[lo, hi]`, bit for bit, where
/// `wanted`; the mask says which lanes have one.
///
/// The scalar recursion unrolled: the linear third derivative's root, the
/// quadratic's, the cubic's and the quartic's pieces, each level taking the
/// critical points below it in order, as fixed slots with masks (a lane's
/// slot is live where the scalar code would have produced that point), and
/// each bracketed refinement run on the lanes that need it until every one
/// of them has stopped. Every lane performs the scalar operations in the
/// scalar order, so it stops where the scalar code stops, with its bits.
#[inline(always)]
pub fn first_quartic_root_lanes<V: Vector>(
    c: &[V; 5],
    lo: V,
    hi: V,
    wanted: V::Mask,
) -> (V::Mask, V) {
    // As `each_root`'s guard (the same at every level).
    let ok = wanted & lo.equals(lo) & hi.equals(hi) & !lo.gt(hi);
    let none = V::Mask::splat(false);
    // Derivatives: k * c[k] at degree k - 1.
    let d3 = [
        V::splat(1.0) * c[1],
        V::splat(2.0) * c[2],
        V::splat(3.0) * c[3],
        V::splat(4.0) * c[4],
    ];
    let d2 = [
        V::splat(1.0) * d3[1],
        V::splat(2.0) * d3[2],
        V::splat(3.0) * d3[3],
    ];
    let d1 = [V::splat(1.0) * d2[1], V::splat(2.0) * d2[2]];

    // Level 1: the linear root, if within [lo, hi].
    let x1 = -d1[0] / d1[1];
    let m1 = ok & !d1[1].equals(V::splat(0.0)) & x1.ge(lo) & x1.le(hi);
    let mut l2 = Level::new(&d2, lo);
    let q0 = l2.start(lo, ok);
    let q1 = l2.piece(&d2, x1, m1);
    let q2 = l2.piece(&d2, hi, ok);
    let quadratic = [q0, q1, q2];

    let mut l3 = Level::new(&d3, lo);
    let mut cubic = [(none, lo); 5];
    cubic[0] = l3.start(lo, ok);
    for (slot, &(m, b)) in cubic[1..4].iter_mut().zip(&quadratic) {
        *slot = l3.piece(&d3, b, m);
    }
    cubic[4] = l3.piece(&d3, hi, ok);

    let mut l4 = Level::new(c, lo);
    let (mut found, mut root) = l4.start(lo, ok);
    for &(m, b) in &cubic {
        let (m, x) = l4.piece(c, b, m & !found);
        root = V::select(m, x, root);
        found = found | m;
    }
    let (m, x) = l4.piece(c, hi, ok & !found);
    root = V::select(m, x, root);
    (found | m, root)
}

/// One level of [`first_quartic_root_lanes`]: the start of the current
/// monotone piece (`a`, `fa`) and [`Roots::push`]'s filter (`last`, `count`).
struct Level<V: Vector> {
    a: V,
    fa: V,
    last: V,
    has_last: V::Mask,
    count: V,
}

impl<V: Vector> Level<V> {
    #[inline(always)]
    fn new(c: &[V], lo: V) -> Level<V> {
        Level {
            a: lo,
            fa: eval_lanes(c, lo),
            last: lo,
            has_last: V::Mask::splat(false),
            count: V::splat(0.0),
        }
    }

    /// `lo` itself, where the polynomial is 0 there.
    #[inline(always)]
    fn start(&mut self, lo: V, ok: V::Mask) -> (V::Mask, V) {
        let zero = ok & self.fa.equals(V::splat(0.0));
        (self.push(lo, zero), lo)
    }

    /// The piece from `a` to `b` where `live`: `b` if the polynomial is 0
    /// there, else the refined root if the sign changes; then `a = b`.
    #[inline(always)]
    fn piece(&mut self, c: &[V], b: V, live: V::Mask) -> (V::Mask, V) {
        let zero = V::splat(0.0);
        let fb = eval_lanes(c, b);
        let at_b = live & fb.equals(zero);
        let (a_neg, b_neg) = (self.fa.lt(zero), fb.lt(zero));
        let flips = (a_neg & !b_neg) | (!a_neg & b_neg);
        let change = live & !at_b & !self.fa.equals(zero) & flips;
        let refined = refine_lanes(c, self.a, b, self.fa, change);
        let x = V::select(at_b, b, refined);
        let accepted = self.push(x, at_b | change);
        self.a = V::select(live, b, self.a);
        self.fa = V::select(live, fb, self.fa);
        (accepted, x)
    }

    /// [`Roots::push`]: kept if fewer than 4 and above the last kept.
    #[inline(always)]
    fn push(&mut self, x: V, live: V::Mask) -> V::Mask {
        let accepted = live & self.count.lt(V::splat(4.0)) & (!self.has_last | self.last.lt(x));
        self.last = V::select(accepted, x, self.last);
        self.has_last = self.has_last | accepted;
        self.count = V::select(accepted, self.count + V::splat(1.0), self.count);
        accepted
    }
}

/// [`eval`] on lanes.
#[inline(always)]
fn eval_lanes<V: Vector>(c: &[V], x: V) -> V {
    let mut p = V::splat(0.0);
    for &k in c.iter().rev() {
        p = p * x + k;
    }
    p
}

/// [`refine_bracketed`] on the lanes of `active`, each until it stops as the
/// scalar loop would (the others' values are unspecified).
#[inline(always)]
fn refine_lanes<V: Vector>(c: &[V], mut lo: V, mut hi: V, f_lo: V, mut active: V::Mask) -> V {
    let (zero, half) = (V::splat(0.0), V::splat(0.5));
    let (ulps, floor) = (V::splat(4.0 * f64::EPSILON), V::splat(f64::MIN_POSITIVE));
    if !active.any() {
        return lo;
    }
    let lo_negative = f_lo.lt(zero);
    let mut x = half * (lo + hi);
    let mut result = x;
    for _ in 0..100 {
        if !active.any() {
            return result;
        }
        // `eval_with_derivative`.
        let (mut f, mut df) = (zero, zero);
        for &k in c.iter().rev() {
            df = df * x + f;
            f = f * x + k;
        }
        let exact = active & f.equals(zero);
        result = V::select(exact, x, result);
        active = active & !exact;
        let negative = f.lt(zero);
        let same = (negative & lo_negative) | (!negative & !lo_negative);
        lo = V::select(active & same, x, lo);
        hi = V::select(active & !same, x, hi);
        let newton = x - f / df;
        let inside = newton.gt(lo) & newton.lt(hi);
        let next = V::select(inside, newton, half * (lo + hi));
        // `(next - x).abs() <= 4 ε · max(|x|, MIN_POSITIVE)`.
        let scale = x.abs();
        let scale = scale.max(floor);
        let step = (next - x).abs();
        let close = step.le(ulps * scale) | (hi - lo).le(V::splat(f64::EPSILON) * hi.abs());
        let done = active & close;
        result = V::select(done, next, result);
        active = active & !done;
        x = V::select(active, next, x);
    }
    V::select(active, x, result)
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
