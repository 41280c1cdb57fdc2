//! Shading `N` points at once: [`Shader::shade`] on [`Lanes`].
//!
//! Every lane follows exactly the operations of [`Shader::shade`] in the same
//! order, so lane `i` is the scalar result for point `i` bit for bit (a test
//! holds it to that). Where the scalar code `continue`s for a light, the lane is
//! masked out and keeps its sum; a light that reaches no lane is skipped for the
//! whole packet, before its square root where the sign of `N.w` already decides.
//! Powers run on all lanes with the scalar algorithm (`powi`'s binary
//! exponentiation, multiply for multiply); lanes that do not need one get the
//! input 1 instead, so no lane pays for denormal arithmetic it will discard.

use super::shading::{Emitter, Exponent, PowerKind, Real, Shader};
use crate::lanes::{Lanes, Mask};

/// `x^n` as `powi` computes it (compiler-builtins' and libgcc's `__powi*f2`):
/// `r = 1; r *= x^(2^k)` for each set bit `k` of `|n|` in ascending order,
/// squaring `x` between bits; `1 / r` for negative `n`.
#[inline(always)]
fn powi_lanes<T: Real, const N: usize>(x: Lanes<T, N>, n: i32) -> Lanes<T, N> {
    let one = Lanes::splat(T::one());
    let mut base = x;
    let mut bits = n.unsigned_abs();
    let mut product = one;
    loop {
        if bits & 1 != 0 {
            product = product * base;
        }
        bits >>= 1;
        if bits == 0 {
            break;
        }
        base = base * base;
    }
    if n < 0 {
        one / product
    } else {
        product
    }
}

impl<T: Real> Exponent<T> {
    /// [`Exponent::pow`] on the lanes of `needed`; the other lanes give 1.
    #[inline(always)]
    fn pow_lanes<const N: usize>(self, needed: Mask<N>, x: Lanes<T, N>) -> Lanes<T, N> {
        let one = Lanes::splat(T::one());
        let x = Lanes::select(needed, x, one);
        match self.kind {
            PowerKind::One => x,
            PowerKind::Whole(n) => powi_lanes(x, n),
            PowerKind::Real(e) => x.map(|v| v.powf(e)),
        }
    }

    /// [`Exponent::negligible`], lane-wise.
    #[inline(always)]
    fn negligible_lanes<const N: usize>(self, x: Lanes<T, N>) -> Mask<N> {
        x.lt(Lanes::splat(self.negligible_below))
    }
}

impl<T: Real> Shader<T> {
    /// [`Shader::shade`] for the lanes of `active`; other lanes hold the ambient
    /// term or partial sums and are for the caller to discard.
    #[inline(always)]
    pub fn shade_lanes<const N: usize>(
        &self,
        active: Mask<N>,
        point: [Lanes<T, N>; 3],
        normal: [Lanes<T, N>; 3],
        to_eye: [Lanes<T, N>; 3],
    ) -> [Lanes<T, N>; 3] {
        let s = Lanes::<T, N>::splat;
        let (zero, one) = (s(T::zero()), s(T::one()));
        let mut sum = self.ambient.map(s);
        for term in &self.terms {
            let (to_light, n_dot_l, mut factor, mut lit) = match term.emitter {
                Emitter::Point { position } | Emitter::Spot { position, .. } => {
                    let w = [0, 1, 2].map(|a| s(position[a]) - point[a]);
                    let n_dot_w = Lanes::dot(normal, w);
                    let mut lit = active & n_dot_w.gt(zero);
                    if !lit.any() {
                        continue;
                    }
                    let d = Lanes::dot(w, w).sqrt();
                    lit = lit & d.gt(zero);
                    let (inv_d, radial) = match term.attenuation {
                        None => (one / d, one),
                        Some([a0, a1, a2]) => {
                            let denominator = s(a0) + s(a1) * d + s(a2) * d * d;
                            let q = one / (d * denominator);
                            let finite = q.is_finite();
                            let (mut inv_d, mut radial) = (q * denominator, q * d);
                            if !(finite | !lit).all() {
                                // A light on the surface with a0 = 0: as the scalar code.
                                inv_d = Lanes::select(finite, inv_d, one / d);
                                radial = Lanes::select(finite, radial, s(T::max_value()));
                            }
                            (inv_d, radial)
                        }
                    };
                    (w.map(|c| c * inv_d), n_dot_w * inv_d, radial, lit)
                }
                Emitter::Directional { to_light } => {
                    let l = to_light.map(s);
                    let n_dot_l = Lanes::dot(normal, l);
                    let lit = active & n_dot_l.gt(zero);
                    if !lit.any() {
                        continue;
                    }
                    (l, n_dot_l, one, lit)
                }
            };
            if let Emitter::Spot {
                axis,
                cos_cutoff,
                exponent,
                ..
            } = term.emitter
            {
                let cos_phi = -Lanes::dot(to_light, axis.map(s));
                lit = lit & !(cos_phi.lt(s(cos_cutoff)) | exponent.negligible_lanes(cos_phi));
                if !lit.any() {
                    continue;
                }
                factor = factor * exponent.pow_lanes(lit, cos_phi);
            }
            let mut light = term.diffuse.map(|kd_is| s(kd_is) * n_dot_l);
            if let Some(ks_is) = term.specular {
                let two_nl = n_dot_l + n_dot_l;
                let reflected = [0, 1, 2].map(|a| two_nl * normal[a] - to_light[a]);
                let v_dot_r = Lanes::dot(to_eye, reflected);
                let shiny = lit & v_dot_r.gt(zero) & !self.ns.negligible_lanes(v_dot_r);
                if shiny.any() {
                    let highlight = self.ns.pow_lanes(shiny, v_dot_r);
                    for c in 0..3 {
                        light[c] = Lanes::select(shiny, light[c] + s(ks_is[c]) * highlight, light[c]);
                    }
                }
            }
            for c in 0..3 {
                sum[c] = Lanes::select(lit, sum[c] + factor * light[c], sum[c]);
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{dispatch, Isa, LaneKernel};

    /// Random shading inputs compared lane by lane with the scalar shader.
    struct Compare<'a, T> {
        shader: &'a Shader<T>,
        cases: &'a [([T; 3], [T; 3], [T; 3], bool)],
    }

    impl<T: Real> LaneKernel for Compare<'_, T> {
        type Output = usize;
        #[inline(always)]
        fn run<const N: usize>(self) -> usize {
            let mut compared = 0;
            for chunk in self.cases.chunks_exact(N) {
                let lane = |f: &dyn Fn(usize) -> T| Lanes::<T, N>(std::array::from_fn(f));
                let p = [0, 1, 2].map(|a| lane(&|i| chunk[i].0[a]));
                let n = [0, 1, 2].map(|a| lane(&|i| chunk[i].1[a]));
                let v = [0, 1, 2].map(|a| lane(&|i| chunk[i].2[a]));
                let active = Mask(std::array::from_fn(|i| chunk[i].3));
                let out = self.shader.shade_lanes(active, p, n, v);
                for (i, &(p, n, v, on)) in chunk.iter().enumerate() {
                    if on {
                        let lanes = [out[0].0[i], out[1].0[i], out[2].0[i]];
                        assert_eq!(lanes, self.shader.shade(p, n, v), "lane {i} of {N}");
                        compared += 1;
                    }
                }
            }
            compared
        }
    }

    fn cases<T: Real>() -> Vec<([T; 3], [T; 3], [T; 3], bool)> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let t = |v: glam::DVec3| v.to_array().map(T::of);
        (0..4000)
            .map(|k| {
                let n = glam::DVec3::new(next(), next(), next()).normalize();
                let v = (n + 0.8 * glam::DVec3::new(next(), next(), next())).normalize();
                // Some points exactly on the attenuated light (the a0 = 0 guard).
                let p = if k % 97 == 0 {
                    glam::DVec3::new(-3.0, 1.0, 2.0)
                } else {
                    n
                };
                (t(p), t(n), t(v), k % 5 != 2)
            })
            .collect()
    }

    fn check<T: Real>() {
        let scene = crate::scene::parse(
            br#"{"material": {"ka": 0.3, "kd": [0.7, 0.4, 0.2], "ks": 0.6, "ns": 37},
            "ambient": 0.05,
            "lights": [
              {"kind": "point", "position": [2, 3, 4], "intensity": 1.5},
              {"kind": "point", "position": [-3, 1, 2], "attenuation": [0, 0.2, 0.1]},
              {"kind": "spot", "position": [0, 4, 1], "direction": [0, -1, -0.2], "cutoff_deg": 40, "exponent": 7.5},
              {"kind": "spot", "position": [1, 0, 3], "direction": [-0.3, 0, -1], "cutoff_deg": 70, "exponent": 3},
              {"kind": "directional", "direction": [1, -1, -1], "intensity": [0.2, 0.3, 0.4]}
            ]}"#,
        )
        .expect("valid");
        let cases = cases::<T>();
        for ns in [37.0, 500.0, 2.5] {
            let mut material = scene.material;
            material.ns = ns;
            let shader = Shader::<T>::new(&material, scene.ambient, &scene.lights);
            for isa in [Isa::detect(), Isa::Avx2, Isa::Baseline] {
                let compared = dispatch(
                    isa,
                    Compare {
                        shader: &shader,
                        cases: &cases,
                    },
                );
                assert!(compared > 3000, "{compared}");
            }
        }
    }

    #[test]
    fn lanes_equal_scalar_shades_bit_for_bit_in_f64() {
        check::<f64>();
    }

    #[test]
    fn lanes_equal_scalar_shades_bit_for_bit_in_f32() {
        check::<f32>();
    }

    #[test]
    fn powi_lanes_is_powi() {
        for n in [0, 1, 2, 3, 7, 64, 500, 1023, -3] {
            for x in [0.0, 0.3, 0.999_999, 1.0, 0.5f64.powi(9)] {
                assert_eq!(powi_lanes(Lanes([x; 4]), n).0[0], x.powi(n), "{x}^{n}");
            }
        }
    }
}
