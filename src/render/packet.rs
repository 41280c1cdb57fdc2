//! Shading several points at once: [`Shader::shade`] on f64 [`Vector`] lanes.
//!
//! Every lane follows exactly the operations of [`Shader::shade`] in the same
//! order, so lane `i` is the scalar result for point `i` bit for bit (a test
//! holds it to that on every instruction set). Where the scalar code
//! `continue`s for a light, the lane is masked out and keeps its sum; a light
//! that reaches no lane is skipped for the whole packet, before its square root
//! where the sign of `N.w` already decides. Powers run on all lanes with the
//! scalar algorithm (`powi`'s binary exponentiation, multiply for multiply);
//! lanes that do not need one get the input 1 instead, so no lane pays for
//! denormal arithmetic it will discard.

use super::shading::{Emitter, Exponent, PowerKind, Shader};
use crate::lanes::{Vector, VectorMask};

/// `x^n` as `powi` computes it (compiler-builtins' and libgcc's `__powidf2`):
/// `r = 1; r *= x^(2^k)` for each set bit `k` of `|n|` in ascending order,
/// squaring `x` between bits; `1 / r` for negative `n`.
#[inline(always)]
fn powi_lanes<V: Vector>(x: V, n: i32) -> V {
    let one = V::splat(1.0);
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

impl Exponent<f64> {
    /// [`Exponent::pow`] on the lanes of `needed`; the other lanes give 1.
    #[inline(always)]
    fn pow_lanes<V: Vector>(self, needed: V::Mask, x: V) -> V {
        let x = V::select(needed, x, V::splat(1.0));
        match self.kind {
            PowerKind::One => x,
            PowerKind::Whole(n) => powi_lanes(x, n),
            PowerKind::Real(e) => x.map(|v| v.powf(e)),
        }
    }

    /// [`Exponent::negligible`], lane-wise.
    #[inline(always)]
    fn negligible_lanes<V: Vector>(self, x: V) -> V::Mask {
        x.lt(V::splat(self.negligible_below))
    }
}

impl Shader<f64> {
    /// [`Shader::shade`] for the lanes of `active`; other lanes hold the ambient
    /// term or partial sums and are for the caller to discard.
    #[inline(always)]
    pub fn shade_lanes<V: Vector>(
        &self,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
    ) -> [V; 3] {
        let s = V::splat;
        let (zero, one) = (s(0.0), s(1.0));
        let mut sum = V::splat3(self.ambient);
        for term in &self.terms {
            let (to_light, n_dot_l, mut factor, mut lit) = match term.emitter {
                Emitter::Point { position } | Emitter::Spot { position, .. } => {
                    let w = V::sub3(V::splat3(position), point);
                    let n_dot_w = V::dot(normal, w);
                    let mut lit = active & n_dot_w.gt(zero);
                    if !lit.any() {
                        continue;
                    }
                    let d = V::dot(w, w).sqrt();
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
                                inv_d = V::select(finite, inv_d, one / d);
                                radial = V::select(finite, radial, s(f64::MAX));
                            }
                            (inv_d, radial)
                        }
                    };
                    (V::scale3(w, inv_d), n_dot_w * inv_d, radial, lit)
                }
                Emitter::Directional { to_light } => {
                    let l = V::splat3(to_light);
                    let n_dot_l = V::dot(normal, l);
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
                let cos_phi = -V::dot(to_light, V::splat3(axis));
                lit = lit & !(cos_phi.lt(s(cos_cutoff)) | exponent.negligible_lanes(cos_phi));
                if !lit.any() {
                    continue;
                }
                factor = factor * exponent.pow_lanes(lit, cos_phi);
            }
            let mut light = V::scale3(V::splat3(term.diffuse), n_dot_l);
            if let Some(ks_is) = term.specular {
                let two_nl = n_dot_l + n_dot_l;
                let reflected = V::scaled_sub3(two_nl, normal, to_light);
                let v_dot_r = V::dot(to_eye, reflected);
                let shiny = lit & v_dot_r.gt(zero) & !self.ns.negligible_lanes(v_dot_r);
                if shiny.any() {
                    let highlight = self.ns.pow_lanes(shiny, v_dot_r);
                    for c in 0..3 {
                        light[c] = V::select(shiny, light[c] + s(ks_is[c]) * highlight, light[c]);
                    }
                }
            }
            for c in 0..3 {
                sum[c] = V::select(lit, sum[c] + factor * light[c], sum[c]);
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{dispatch, Isa, LaneKernel};

    type Case = ([f64; 3], [f64; 3], [f64; 3], bool);

    /// Random shading inputs compared lane by lane with the scalar shader.
    struct Compare<'a> {
        shader: &'a Shader<f64>,
        cases: &'a [Case],
    }

    impl LaneKernel for Compare<'_> {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let mut compared = 0;
            for chunk in self.cases.chunks_exact(V::N) {
                let lane = |f: &dyn Fn(&Case) -> f64| V::from_fn(|i| f(&chunk[i]));
                let p = [0, 1, 2].map(|a| lane(&|c| c.0[a]));
                let n = [0, 1, 2].map(|a| lane(&|c| c.1[a]));
                let v = [0, 1, 2].map(|a| lane(&|c| c.2[a]));
                let active = lane(&|c| f64::from(u8::from(c.3))).gt(V::splat(0.0));
                let out = self.shader.shade_lanes(active, p, n, v);
                for (i, &(p, n, v, on)) in chunk.iter().enumerate() {
                    if on {
                        let lanes = [out[0].lane(i), out[1].lane(i), out[2].lane(i)];
                        assert_eq!(lanes, self.shader.shade(p, n, v), "lane {i} of {}", V::N);
                        compared += 1;
                    }
                }
            }
            compared
        }
    }

    fn cases() -> Vec<Case> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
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
                (p.to_array(), n.to_array(), v.to_array(), k % 5 != 2)
            })
            .collect()
    }

    #[test]
    fn lanes_equal_scalar_shades_bit_for_bit_on_every_isa() {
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
        let cases = cases();
        for ns in [37.0, 500.0, 2.5, 0.0] {
            let mut material = scene.material;
            material.ns = ns;
            let shader = Shader::<f64>::new(&material, scene.ambient, &scene.lights);
            for isa in [Isa::Avx512, Isa::Avx2, Isa::Baseline] {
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
    fn powi_lanes_is_powi() {
        use crate::lanes::Lanes;
        for n in [0, 1, 2, 3, 7, 64, 500, 1023, -3] {
            for x in [0.0, 0.3, 0.999_999, 1.0, 0.5f64.powi(9)] {
                assert_eq!(powi_lanes(Lanes([x; 4]), n).0[0], x.powi(n), "{x}^{n}");
            }
        }
    }
}
