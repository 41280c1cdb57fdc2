//! The batch of colours a PNG row hands over: each colour through
//! [`super::Aces2`]'s lane transform on the dispatched ISA, display-linear
//! out, for the encoding's exact quantiser (contract 8.2).

use super::lanes::{Exact, Fast, LaneMath, Precision, L3};
use super::{Aces2, Aces2Preset};
use crate::lanes::{self, Isa, LaneKernel, Simd, Single, Vector, MAX_LANES};

/// Up to `S::N` colours as three planes of lanes, lanes past the colours
/// 0. No closure returns a vector (see crate::lanes): loads go through
/// arrays.
#[inline(always)]
fn load_colours<S: Single>(colours: &[[f32; 3]]) -> L3<S> {
    let mut planes = [[0.0f32; MAX_LANES]; 3];
    for (i, p) in colours.iter().enumerate() {
        for c in 0..3 {
            planes[c][i] = p[c];
        }
    }
    [
        S::from_fn(|i| planes[0][i]),
        S::from_fn(|i| planes[1][i]),
        S::from_fn(|i| planes[2][i]),
    ]
}

/// The first `out.len()` lanes of three planes, as colours.
#[inline(always)]
fn store_colours(planes: &[[f32; MAX_LANES]; 3], out: &mut [[f32; 3]]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = [planes[0][i], planes[1][i], planes[2][i]];
    }
}

struct Display<'a> {
    transform: &'a Aces2,
    precision: Precision,
    ap0: &'a [[f32; 3]],
    out: &'a mut [[f32; 3]],
}

impl Display<'_> {
    #[inline(always)]
    fn apply<M: LaneMath>(self) {
        let n = M::S::N;
        // Two vectors of colours at a time (see Aces2::apply_lanes_pair).
        let mut pairs = self.ap0.chunks(2 * n).zip(self.out.chunks_mut(2 * n));
        for (ap0, out) in pairs.by_ref() {
            if ap0.len() <= n {
                for (ap0, out) in ap0.chunks(n).zip(out.chunks_mut(n)) {
                    let display = self.transform.apply_lanes::<M>(load_colours::<M::S>(ap0));
                    store_colours(&display.map(Simd::to_array), out);
                }
                continue;
            }
            let (x, y) = ap0.split_at(n);
            let (out_x, out_y) = out.split_at_mut(n);
            let [dx, dy] = self
                .transform
                .apply_lanes_pair::<M>(load_colours::<M::S>(x), load_colours::<M::S>(y));
            store_colours(&dx.map(Simd::to_array), out_x);
            store_colours(&dy.map(Simd::to_array), out_y);
        }
    }
}

impl LaneKernel for Display<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        match self.precision {
            Precision::Exact => self.apply::<Exact<V>>(),
            Precision::Fast => self.apply::<Fast<V::Single>>(),
        }
    }
}

/// ACES 2.0 of each ACES2065-1 colour of `ap0` into `out`: display-linear
/// in the preset's primaries (1.0 = 100 cd/m², in [0, peak / 100]), what
/// [`Aces2::apply`] gives, on the lanes of `isa` with the functions of
/// `precision` (see `lanes.rs` for how the two relate).
pub fn display_batch(
    preset: Aces2Preset,
    isa: Isa,
    precision: Precision,
    ap0: &[[f32; 3]],
    out: &mut [[f32; 3]],
) {
    assert_eq!(ap0.len(), out.len(), "one output per colour");
    lanes::dispatch(
        isa,
        Display {
            transform: Aces2::shared(preset),
            precision,
            ap0,
            out,
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::for_each_isa;
    use crate::test_rng::XorShift;

    /// Colours over 14 decades and every hue, negatives, the edges.
    fn colours() -> Vec<[f32; 3]> {
        let mut rng = XorShift::new(25);
        let mut out: Vec<[f32; 3]> = (0..30_000)
            .map(|_| {
                let scale = 10f64.powf(rng.signed_unit() * 7.0);
                [0, 1, 2].map(|_| ((rng.signed_unit() * 0.6 + 0.4) * scale) as f32)
            })
            .collect();
        for v in [0.0, 1e-30, 0.18, 1.0, 100.0, 1e30, f32::MAX, -1.0, f32::NAN] {
            out.push([v; 3]);
            out.push([v, 0.0, 0.0]);
            out.push([0.0, v, 1.0]);
        }
        out
    }

    /// The hue lookups of every hue in `hues` on `V::Single`: the bits of
    /// the cusp J, M, upper gamma, focus J, threshold and reach M.
    struct HueLookups<'a> {
        transform: &'a Aces2,
        hues: &'a [f32],
    }

    impl LaneKernel for HueLookups<'_> {
        type Output = Vec<[u32; 6]>;
        #[inline(always)]
        fn run<V: Vector>(self) -> Vec<[u32; 6]> {
            let t = self.transform;
            let mut out = Vec::new();
            for chunk in self.hues.chunks(V::Single::N) {
                let h = V::Single::from_fn(|i| chunk.get(i).copied().unwrap_or(0.0));
                let p = super::super::lanes::hue_lanes(h, t.limit_j_max, &t.gamut);
                let reach = super::super::lanes::reach_m_lanes(h, &t.reach_m_table);
                let values = [
                    p.cusp_j,
                    p.cusp_m,
                    p.gamma_top_inv,
                    p.focus_j,
                    p.analytical_threshold,
                    reach,
                ]
                .map(Simd::to_array);
                out.extend((0..chunk.len()).map(|i| values.map(|v| v[i].to_bits())));
            }
            out
        }
    }

    /// The lanes' hue lookups (a masked search and gathers) give the scalar
    /// lookups' bits on every ISA: every hundredth of a degree, and each
    /// table hue with its f32 neighbours (the intervals' edges).
    #[test]
    fn hue_lookups_on_lanes_are_the_scalar_ones() {
        use super::super::chroma::Resolved;
        use super::super::gamut::{hue_params, reach_m_from_table};
        for preset in [
            Aces2Preset::Sdr100Rec709,
            Aces2Preset::Sdr100P3D65,
            Aces2Preset::Hdr1000Rec2020,
        ] {
            let t = Aces2::shared(preset);
            let mut hues: Vec<f32> = (0..36_000).map(|k| k as f32 / 100.0).collect();
            for &h in &t.gamut.hue_table {
                hues.extend([h.next_down(), h, h.next_up()]);
            }
            hues.retain(|h| (0.0..360.0).contains(h));
            hues.push(360.0);
            let r = Resolved {
                limit_j_max: t.limit_j_max,
                model_gamma_inv: t.model_gamma_inv,
                reach_max_m: 0.0,
            };
            let scalar: Vec<[u32; 6]> = hues
                .iter()
                .map(|&h| {
                    let p = hue_params(h, &r, &t.gamut);
                    [
                        p.jm_cusp[0],
                        p.jm_cusp[1],
                        p.gamma_top_inv,
                        p.focus_j,
                        p.analytical_threshold,
                        reach_m_from_table(h, &t.reach_m_table),
                    ]
                    .map(f32::to_bits)
                })
                .collect();
            for (isa, lanes) in for_each_isa(|isa| {
                lanes::dispatch(
                    isa,
                    HueLookups {
                        transform: t,
                        hues: &hues,
                    },
                )
            }) {
                for ((a, b), h) in lanes.iter().zip(&scalar).zip(&hues) {
                    assert_eq!(a, b, "{isa:?} {preset:?}: hue {h}");
                }
            }
        }
    }

    /// Contract 8.2's encoded value of a display-linear `v`, in f64.
    fn encoded(preset: Aces2Preset, v: f32) -> f64 {
        let x = preset.curve_input(v).clamp(0.0, 1.0);
        match preset {
            Aces2Preset::Hdr1000Rec2020 => crate::colour::pq_encode(x),
            _ => crate::colour::srgb_encode(x),
        }
    }

    fn code(e: f64, max: f64) -> i64 {
        (e * max + 0.5).floor() as i64
    }

    #[test]
    fn exact_lanes_match_the_scalar_transform() {
        let colours = colours();
        for preset in [
            Aces2Preset::Sdr100Rec709,
            Aces2Preset::Sdr100P3D65,
            Aces2Preset::Hdr1000Rec2020,
        ] {
            let scalar = Aces2::shared(preset);
            let exact: Vec<[f32; 3]> = colours.iter().map(|&c| scalar.apply(c)).collect();
            for (isa, lanes) in for_each_isa(|isa| {
                let mut out = vec![[0.0; 3]; colours.len()];
                display_batch(preset, isa, Precision::Exact, &colours, &mut out);
                out
            }) {
                let (mut same, mut worst, mut codes_off) = (0usize, 0.0f64, 0usize);
                for (e, f) in exact.iter().zip(&lanes) {
                    for (&a, &b) in e.iter().zip(f) {
                        assert!(b.is_finite(), "{isa:?} {preset:?}");
                        same += usize::from(a.to_bits() == b.to_bits());
                        let (x, y) = (encoded(preset, a), encoded(preset, b));
                        worst = worst.max((x - y).abs());
                        codes_off += usize::from(code(x, 65535.0) != code(y, 65535.0));
                    }
                }
                let total = exact.len() * 3;
                eprintln!(
                    "{isa:?} {preset:?}: {same} of {total} bit-identical, worst encoded {worst:e}, {codes_off} 16-bit codes differ"
                );
                // libm's f32 functions are within 0.82 ulp, not always
                // correctly rounded: a few per cent of values differ by
                // an ulp carried through.
                assert!(
                    same as f64 >= 0.95 * total as f64,
                    "{isa:?} {preset:?}: {same}/{total}"
                );
                // Under one 16-bit step (1.5e-5).
                assert!(worst <= 1.5e-5, "{isa:?} {preset:?}: {worst:e}");
                assert!(
                    codes_off <= total / 1_000,
                    "{isa:?} {preset:?}: {codes_off}"
                );
            }
        }
    }

    /// The fast lanes against the exact ones in the codes that take them:
    /// 8-bit sRGB, and 16-bit PQ (where over these 14 decades, every hue and
    /// the edges, PQ's steep stretches turn the fast lanes' few ulps into up
    /// to 9 codes: contract 7.1 allows 32 from the reference, whose own PQ
    /// table is up to 4 codes off).
    #[test]
    fn fast_lanes_stay_within_a_code_of_the_exact_lanes() {
        let colours = colours();
        for preset in [
            Aces2Preset::Sdr100Rec709,
            Aces2Preset::Sdr100P3D65,
            Aces2Preset::Hdr1000Rec2020,
        ] {
            let (max, bound) = match preset {
                Aces2Preset::Hdr1000Rec2020 => (65535.0, 12),
                _ => (255.0, 1),
            };
            let mut exact = vec![[0.0; 3]; colours.len()];
            display_batch(
                preset,
                Isa::detect(),
                Precision::Exact,
                &colours,
                &mut exact,
            );
            let runs = for_each_isa(|isa| {
                let mut out = vec![[0.0; 3]; colours.len()];
                display_batch(preset, isa, Precision::Fast, &colours, &mut out);
                out
            });
            for (isa, fast) in &runs {
                // Every ISA computes the fast lanes' bits alike.
                let same_bits = fast
                    .iter()
                    .zip(&runs[0].1)
                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
                assert!(same_bits, "{isa:?} {preset:?}: bits differ between ISAs");
                let (mut worst, mut codes_off, mut worst_code) = (0.0f64, 0usize, 0i64);
                for (e, f) in exact.iter().zip(fast) {
                    for (&a, &b) in e.iter().zip(f) {
                        assert!(b.is_finite(), "{isa:?} {preset:?}");
                        let (x, y) = (encoded(preset, a), encoded(preset, b));
                        worst = worst.max((x - y).abs());
                        let d = (code(x, max) - code(y, max)).abs();
                        codes_off += usize::from(d != 0);
                        worst_code = worst_code.max(d);
                    }
                }
                let total = exact.len() * 3;
                eprintln!(
                    "{isa:?} {preset:?} fast: worst encoded {worst:e}, {codes_off} of {total} codes differ (worst {worst_code})"
                );
                if max < 256.0 {
                    assert!(worst <= 2e-5, "{isa:?} {preset:?}: {worst:e}");
                }
                assert!(
                    worst_code <= bound,
                    "{isa:?} {preset:?}: {worst_code} codes"
                );
                if max < 256.0 {
                    assert!(
                        codes_off <= total / 5_000,
                        "{isa:?} {preset:?}: {codes_off}"
                    );
                }
            }
        }
    }
}
