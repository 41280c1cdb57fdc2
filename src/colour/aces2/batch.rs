//! The lanes' display encodings after the transform, and the batch of
//! colours a PNG row hands over: each colour through [`super::Aces2`]'s
//! lane transform and its preset's encoding, on the dispatched ISA.

use super::display::{
    ocio_pq_encode, srgb_parameters, SRGB_INVERSE_GAMMA, SRGB_OFFSET, SRGB_SCALE,
};
use super::lanes::{sp, Exact, Fast, LaneMath, Precision, L3};
use super::{Aces2, Aces2Preset};
use crate::lanes::{self, math32, Isa, LaneKernel, Simd, Single, Vector, MAX_LANES};

/// `ocio_srgb_encode` of lanes: OCIO's `ssePower` polynomials in f32, the
/// exponent split and 2^n read and built from the bits (exact).
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
#[inline(always)]
fn srgb_encode<S: Single>(v: S) -> S {
    let (break_point, slope) = srgb_parameters();
    let positive = v.gt(sp(0.0));
    let x = S::select(positive, v, sp(1.0));
    // e_log2: the f32's mantissa in [1, 2) and exponent (the same split for
    // every normal f32, which every value past the break point is).
    let (mantissa, exponent) = x.split_exponent();
    let mut l = sp::<S>(4.487361286440374006195e-2_f64 as f32) * mantissa
        + sp(-4.165637071209677112635e-1_f64 as f32);
    l = l * mantissa + sp(1.631148826119436277100_f64 as f32);
    l = l * mantissa + sp(-3.550793018041176193407_f64 as f32);
    l = l * mantissa + sp(5.091710879305474367557_f64 as f32);
    l = l * mantissa + sp(-2.800364054395965731506_f64 as f32);
    let y = sp::<S>(SRGB_INVERSE_GAMMA) * (l + exponent);
    // e_exp2: "floor" as OCIO's truncation minus one for negatives (so a
    // negative integer takes one less), exact in f32 for |y| < 2^22.
    let truncated = math32::floor(y.abs()).copysign(y);
    let floor = truncated - S::select(y.lt(sp(0.0)), sp(1.0), sp(0.0));
    let zf = S::select(y.lt(sp(-126.0)), sp(0.0), floor.exp2_int());
    let fraction = y - floor;
    let mut m = sp::<S>(1.353416792833547468620e-2_f64 as f32) * fraction
        + sp(5.201146058412685018921e-2_f64 as f32);
    m = m * fraction + sp(2.414427569091865207710e-1_f64 as f32);
    m = m * fraction + sp(6.930038344665415134202e-1_f64 as f32);
    m = m * fraction + sp(1.000002593370603213644_f64 as f32);
    let power = S::select(positive, zf * m, sp(0.0));
    let curve = power * sp(SRGB_SCALE) - sp(SRGB_OFFSET);
    S::select(v.gt(sp(break_point)), curve, v * sp(slope))
}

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

struct Encode<'a> {
    transform: &'a Aces2,
    preset: Aces2Preset,
    precision: Precision,
    ap0: &'a [[f32; 3]],
    out: &'a mut [[f32; 3]],
}

impl Encode<'_> {
    #[inline(always)]
    fn encode<M: LaneMath>(self) {
        let n = M::S::N;
        for (ap0, out) in self.ap0.chunks(n).zip(self.out.chunks_mut(n)) {
            let input = load_colours::<M::S>(ap0);
            let display = self.transform.apply_lanes::<M>(input);
            let encoded = match self.preset {
                Aces2Preset::Hdr1000Rec2020 => {
                    // OCIO's half-float table: a lookup per value.
                    let mut lanes = [
                        display[0].to_array(),
                        display[1].to_array(),
                        display[2].to_array(),
                    ];
                    for plane in &mut lanes {
                        for v in plane.iter_mut().take(n) {
                            *v = ocio_pq_encode(*v);
                        }
                    }
                    lanes
                }
                Aces2Preset::Sdr100Rec709 | Aces2Preset::Sdr100P3D65 => [
                    srgb_encode(display[0]).to_array(),
                    srgb_encode(display[1]).to_array(),
                    srgb_encode(display[2]).to_array(),
                ],
            };
            store_colours(&encoded, out);
        }
    }
}

impl LaneKernel for Encode<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        match self.precision {
            Precision::Exact => self.encode::<Exact<V>>(),
            Precision::Fast => self.encode::<Fast<V::Single>>(),
        }
    }
}

/// ACES 2.0 of each ACES2065-1 colour of `ap0` through `preset`'s display
/// encoding, into `out`: the value `aces2_encoded` gives before its clamp
/// to [0, 1], on the lanes of `isa` with the functions of `precision` (see
/// the module comment for how it relates to the scalar transform).
pub fn encode_batch(
    preset: Aces2Preset,
    isa: Isa,
    precision: Precision,
    ap0: &[[f32; 3]],
    out: &mut [[f32; 3]],
) {
    assert_eq!(ap0.len(), out.len(), "one output per colour");
    let transform = Aces2::shared(preset);
    lanes::dispatch(
        isa,
        Encode {
            transform,
            preset,
            precision,
            ap0,
            out,
        },
    );
}

#[cfg(test)]
mod tests {
    use super::super::display::ocio_srgb_encode;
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

    #[test]
    fn lanes_match_the_scalar_transform_and_encoding() {
        let colours = colours();
        for preset in [
            Aces2Preset::Sdr100Rec709,
            Aces2Preset::Sdr100P3D65,
            Aces2Preset::Hdr1000Rec2020,
        ] {
            let scalar = Aces2::shared(preset);
            let exact: Vec<[f32; 3]> = colours
                .iter()
                .map(|&c| {
                    scalar.apply(c).map(|v| match preset {
                        Aces2Preset::Hdr1000Rec2020 => ocio_pq_encode(v),
                        _ => ocio_srgb_encode(v),
                    })
                })
                .collect();
            for (isa, fast) in for_each_isa(|isa| {
                let mut out = vec![[0.0; 3]; colours.len()];
                encode_batch(preset, isa, Precision::Exact, &colours, &mut out);
                out
            }) {
                let (mut same, mut worst, mut codes_off) = (0usize, 0.0f32, 0usize);
                for (e, f) in exact.iter().zip(&fast) {
                    for (a, b) in e.iter().zip(f) {
                        assert!(b.is_finite(), "{isa:?} {preset:?}");
                        same += usize::from(a.to_bits() == b.to_bits());
                        worst = worst.max((a - b).abs());
                        let code = |v: f32| (f64::from(v).clamp(0.0, 1.0) * 255.0 + 0.5) as u16;
                        codes_off += usize::from(code(*a) != code(*b));
                    }
                }
                let total = exact.len() * 3;
                eprintln!(
                    "{isa:?} {preset:?}: {same} of {total} bit-identical, worst {worst:e}, {codes_off} 8-bit codes differ"
                );
                // libm's f32 functions are within 0.82 ulp, not always
                // correctly rounded: a few per cent of values differ by
                // an ulp carried through.
                assert!(
                    same as f64 >= 0.95 * total as f64,
                    "{isa:?} {preset:?}: {same}/{total}"
                );
                assert!(worst <= 1e-5, "{isa:?} {preset:?}: {worst:e}");
                assert!(
                    codes_off <= total / 10_000,
                    "{isa:?} {preset:?}: {codes_off}"
                );
            }
        }
    }

    /// The fast lanes against the exact ones: what an 8-bit code can see.
    /// (PQ answers are 16-bit, so the HDR preset never takes the fast lanes.)
    #[test]
    fn fast_lanes_stay_within_a_code_of_the_exact_lanes() {
        let colours = colours();
        for preset in [Aces2Preset::Sdr100Rec709, Aces2Preset::Sdr100P3D65] {
            let mut exact = vec![[0.0; 3]; colours.len()];
            encode_batch(
                preset,
                Isa::detect(),
                Precision::Exact,
                &colours,
                &mut exact,
            );
            let runs = for_each_isa(|isa| {
                let mut out = vec![[0.0; 3]; colours.len()];
                encode_batch(preset, isa, Precision::Fast, &colours, &mut out);
                out
            });
            for (isa, fast) in &runs {
                // Every ISA computes the fast lanes' bits alike.
                let same_bits = fast
                    .iter()
                    .zip(&runs[0].1)
                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
                assert!(same_bits, "{isa:?} {preset:?}: bits differ between ISAs");
                let (mut worst, mut codes_off, mut worst_code) = (0.0f32, 0usize, 0i32);
                for (e, f) in exact.iter().zip(fast) {
                    for (a, b) in e.iter().zip(f) {
                        assert!(b.is_finite(), "{isa:?} {preset:?}");
                        worst = worst.max((a - b).abs());
                        let code = |v: f32| (f64::from(v).clamp(0.0, 1.0) * 255.0 + 0.5) as i32;
                        let d = (code(*a) - code(*b)).abs();
                        codes_off += usize::from(d != 0);
                        worst_code = worst_code.max(d);
                    }
                }
                let total = exact.len() * 3;
                eprintln!(
                    "{isa:?} {preset:?} fast: worst {worst:e}, {codes_off} of {total} 8-bit codes differ"
                );
                assert!(worst <= 2e-5, "{isa:?} {preset:?}: {worst:e}");
                assert!(worst_code <= 1, "{isa:?} {preset:?}: {worst_code} codes");
                assert!(
                    codes_off <= total / 5_000,
                    "{isa:?} {preset:?}: {codes_off}"
                );
            }
        }
    }
}
