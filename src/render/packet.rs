//! Shading four points at once, lane by lane, so the compiler can keep the four
//! in one vector register (AVX2 where the CPU has it, chosen at run time).
//!
//! Every lane follows exactly the operations of [`Shader::shade`] in the same
//! order; a light that does not reach a lane is masked out by selecting `+0`
//! where the scalar code `continue`s, and `x + 0 = x` for the non-negative sums.
//! So a packet gives the scalar result bit for bit (a test holds it to that).
//! Powers stay scalar per lane and are evaluated only for lanes that need them.
//! Lane conditions combine with `&` and `|`, never `&&`/`||`: short-circuiting
//! is control flow, which stops the compiler from vectorising the loop.

// Lane loops index several arrays by the same lane: iterator chains would hide
// the uniform shape the vectoriser looks for.
#![allow(clippy::needless_range_loop)]

use super::shading::{Emitter, Real, Shader, V3};

/// Four points in structure-of-arrays form.
#[derive(Clone, Copy, Debug)]
pub struct Packet<T> {
    /// Which lanes hold a point to shade.
    pub active: [bool; 4],
    /// Points, per axis.
    pub point: [[T; 4]; 3],
    /// Unit normals, per axis.
    pub normal: [[T; 4]; 3],
    /// Unit directions to the eye, per axis.
    pub to_eye: [[T; 4]; 3],
}

impl<T: Real> Packet<T> {
    /// An empty packet (no active lane).
    pub fn new() -> Self {
        let zero = [[T::zero(); 4]; 3];
        Packet {
            active: [false; 4],
            point: zero,
            normal: zero,
            to_eye: zero,
        }
    }

    /// Puts a point into lane `i`.
    pub fn set(&mut self, i: usize, point: V3<T>, normal: V3<T>, to_eye: V3<T>) {
        self.active[i] = true;
        for a in 0..3 {
            self.point[a][i] = point[a];
            self.normal[a][i] = normal[a];
            self.to_eye[a][i] = to_eye[a];
        }
    }
}

impl<T: Real> Default for Packet<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Shader<T> {
    /// [`Shader::shade`] for the active lanes of `packet`; inactive lanes give 0.
    pub fn shade4(&self, packet: &Packet<T>) -> [V3<T>; 4] {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.shade4_avx2(packet) };
            }
        }
        self.shade4_lanes(packet)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn shade4_avx2(&self, packet: &Packet<T>) -> [V3<T>; 4] {
        self.shade4_lanes(packet)
    }

    #[inline(always)]
    fn shade4_lanes(&self, packet: &Packet<T>) -> [V3<T>; 4] {
        let zero = T::zero();
        let [px, py, pz] = packet.point;
        let [nx, ny, nz] = packet.normal;
        let [vx, vy, vz] = packet.to_eye;
        let mut sum = [[zero; 4]; 3];
        for c in 0..3 {
            sum[c] = [self.ambient[c]; 4];
        }
        for term in &self.terms {
            let mut lit = packet.active;
            let (mut lx, mut ly, mut lz) = ([zero; 4], [zero; 4], [zero; 4]);
            let mut n_dot_l = [zero; 4];
            let mut factor = [T::one(); 4];
            match term.emitter {
                Emitter::Point { position } | Emitter::Spot { position, .. } => {
                    let mut d = [zero; 4];
                    let (mut wx, mut wy, mut wz) = ([zero; 4], [zero; 4], [zero; 4]);
                    let mut n_dot_w = [zero; 4];
                    for i in 0..4 {
                        wx[i] = position[0] - px[i];
                        wy[i] = position[1] - py[i];
                        wz[i] = position[2] - pz[i];
                        d[i] = (wx[i] * wx[i] + wy[i] * wy[i] + wz[i] * wz[i]).sqrt();
                        n_dot_w[i] = nx[i] * wx[i] + ny[i] * wy[i] + nz[i] * wz[i];
                        lit[i] &= (d[i] > zero) & (n_dot_w[i] > zero);
                    }
                    let mut inv_d = [zero; 4];
                    match term.attenuation {
                        None => {
                            for i in 0..4 {
                                inv_d[i] = T::one() / d[i];
                            }
                        }
                        Some([a0, a1, a2]) => {
                            for i in 0..4 {
                                let denominator = a0 + a1 * d[i] + a2 * d[i] * d[i];
                                let q = T::one() / (d[i] * denominator);
                                let finite = q.is_finite();
                                inv_d[i] = if finite {
                                    q * denominator
                                } else {
                                    T::one() / d[i]
                                };
                                factor[i] = if finite { q * d[i] } else { T::max_value() };
                            }
                        }
                    }
                    for i in 0..4 {
                        lx[i] = wx[i] * inv_d[i];
                        ly[i] = wy[i] * inv_d[i];
                        lz[i] = wz[i] * inv_d[i];
                        n_dot_l[i] = n_dot_w[i] * inv_d[i];
                    }
                }
                Emitter::Directional { to_light } => {
                    for i in 0..4 {
                        lx[i] = to_light[0];
                        ly[i] = to_light[1];
                        lz[i] = to_light[2];
                        n_dot_l[i] =
                            nx[i] * to_light[0] + ny[i] * to_light[1] + nz[i] * to_light[2];
                        lit[i] &= n_dot_l[i] > zero;
                    }
                }
            }
            if let Emitter::Spot {
                axis,
                cos_cutoff,
                exponent,
                ..
            } = term.emitter
            {
                for i in 0..4 {
                    let cos_phi = -(lx[i] * axis[0] + ly[i] * axis[1] + lz[i] * axis[2]);
                    lit[i] &= !((cos_phi < cos_cutoff) | exponent.negligible(cos_phi));
                    if lit[i] {
                        factor[i] = factor[i] * exponent.pow(cos_phi);
                    }
                }
            }
            if !lit.iter().any(|&l| l) {
                continue;
            }
            let mut light = [[zero; 4]; 3];
            for c in 0..3 {
                for i in 0..4 {
                    light[c][i] = term.diffuse[c] * n_dot_l[i];
                }
            }
            if let Some(ks_is) = term.specular {
                let mut v_dot_r = [zero; 4];
                for i in 0..4 {
                    let two_nl = n_dot_l[i] + n_dot_l[i];
                    let rx = two_nl * nx[i] - lx[i];
                    let ry = two_nl * ny[i] - ly[i];
                    let rz = two_nl * nz[i] - lz[i];
                    v_dot_r[i] = vx[i] * rx + vy[i] * ry + vz[i] * rz;
                }
                for i in 0..4 {
                    if lit[i] && v_dot_r[i] > zero && !self.ns.negligible(v_dot_r[i]) {
                        let highlight = self.ns.pow(v_dot_r[i]);
                        for c in 0..3 {
                            light[c][i] = light[c][i] + ks_is[c] * highlight;
                        }
                    }
                }
            }
            for c in 0..3 {
                for i in 0..4 {
                    let add = factor[i] * light[c][i];
                    sum[c][i] = if lit[i] { sum[c][i] + add } else { sum[c][i] };
                }
            }
        }
        let mut out = [[zero; 3]; 4];
        for (i, o) in out.iter_mut().enumerate() {
            if packet.active[i] {
                *o = [sum[0][i], sum[1][i], sum[2][i]];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_packet_equals_four_scalar_shades_bit_for_bit() {
        let scene = crate::scene::parse(
            br#"{"material": {"ka": 0.3, "kd": [0.7, 0.4, 0.2], "ks": 0.6, "ns": 37.5},
            "ambient": 0.05,
            "lights": [
              {"kind": "point", "position": [2, 3, 4], "intensity": 1.5},
              {"kind": "point", "position": [-3, 1, 2], "attenuation": [0.5, 0.2, 0.1]},
              {"kind": "spot", "position": [0, 4, 1], "direction": [0, -1, -0.2], "cutoff_deg": 40, "exponent": 7},
              {"kind": "directional", "direction": [1, -1, -1], "intensity": [0.2, 0.3, 0.4]}
            ]}"#,
        )
        .expect("valid");
        let shader = Shader::<f64>::new(&scene.material, scene.ambient, &scene.lights);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let mut packet = Packet::new();
            let mut inputs = Vec::new();
            for i in 0..4 {
                let n = glam::DVec3::new(next(), next(), next()).normalize();
                let v = (n + 0.8 * glam::DVec3::new(next(), next(), next())).normalize();
                let p = n;
                if i != 2 || next() > 0.0 {
                    packet.set(i, p.to_array(), n.to_array(), v.to_array());
                    inputs.push((i, p.to_array(), n.to_array(), v.to_array()));
                }
            }
            let out = shader.shade4(&packet);
            for (i, p, n, v) in inputs {
                assert_eq!(out[i], shader.shade(p, n, v), "lane {i}");
            }
        }
    }
}
