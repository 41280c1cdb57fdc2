//! Per-pixel Delta E of two images' codes (contract 8.1, steps 1 to 4):
//! each code to display-linear light by a table of its depth and transfer
//! function, composited over black, then the display class's metric.

use std::sync::OnceLock;

use rayon::prelude::*;

use crate::colour::delta_e::{self, Metric, Pairs};
use crate::colour::spaces::{self, Matrix3};
use crate::colour::{pq_decode, srgb_decode, PQ_PEAK_NITS};
use crate::encode::png::PngCodes;
use crate::encode::{Bits, PngSpace};

/// The metric a PNG space is compared in: CIEDE2000 for the SDR spaces,
/// Delta E ITP for PQ.
pub fn metric_of(space: PngSpace) -> Metric {
    match space {
        PngSpace::Srgb | PngSpace::DisplayP3 => Metric::Ciede2000,
        PngSpace::Rec2100Pq => Metric::Itp,
    }
}

/// The largest code of a depth, `2^bits - 1`.
pub fn max_code(bits: Bits) -> u32 {
    match bits {
        Bits::Eight => 255,
        Bits::Sixteen => 65535,
    }
}

/// Display-linear light of every code of a depth: the sRGB EOTF of
/// `code / max` (relative, white 1), or 10000 × PQ's EOTF (cd/m²). Each
/// table is made once per process, when first asked for.
fn linear_table(hdr: bool, bits: Bits) -> &'static [f64] {
    static TABLES: [OnceLock<Vec<f64>>; 4] = [const { OnceLock::new() }; 4];
    let index = usize::from(hdr) * 2 + usize::from(bits == Bits::Sixteen);
    TABLES[index].get_or_init(|| {
        let max = f64::from(max_code(bits));
        (0..=max_code(bits))
            .map(|code| {
                let v = f64::from(code) / max;
                if hdr {
                    PQ_PEAK_NITS * pq_decode(v)
                } else {
                    srgb_decode(v)
                }
            })
            .collect()
    })
}

/// One image as the metric sees it.
struct Side {
    linear: &'static [f64],
    /// RGB to XYZ for CIELAB; unused for ITP (PQ's RGB is Rec.2020 already).
    to_xyz: Matrix3,
    alpha_scale: f64,
}

impl Side {
    fn new(codes: &PngCodes) -> Side {
        let to_xyz = match codes.space {
            PngSpace::Srgb => spaces::REC709.to_xyz(),
            PngSpace::DisplayP3 => spaces::DISPLAY_P3.to_xyz(),
            PngSpace::Rec2100Pq => spaces::REC2020.to_xyz(),
        };
        Side {
            linear: linear_table(codes.space == PngSpace::Rec2100Pq, codes.bits),
            to_xyz,
            alpha_scale: 1.0 / f64::from(max_code(codes.bits)),
        }
    }

    /// A pixel's display-linear colour composited over black.
    #[inline]
    fn light(&self, [r, g, b, a]: [u16; 4]) -> [f64; 3] {
        let alpha = f64::from(a) * self.alpha_scale;
        let light = |c: u16| self.linear[usize::from(c)] * alpha;
        [light(r), light(g), light(b)]
    }
}

/// Why two images cannot be compared: the first field that differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mismatch {
    /// Different widths.
    Width,
    /// Different heights.
    Height,
    /// One is SDR, the other HDR.
    DisplayClass,
}

/// Whether `a` and `b` can be compared: the same size and display class.
pub fn comparable(a: &PngCodes, b: &PngCodes) -> Result<Metric, Mismatch> {
    if a.width != b.width {
        Err(Mismatch::Width)
    } else if a.height != b.height {
        Err(Mismatch::Height)
    } else if metric_of(a.space) != metric_of(b.space) {
        Err(Mismatch::DisplayClass)
    } else {
        Ok(metric_of(a.space))
    }
}

/// Per-pixel Delta E of `a` against `b`, row-major, rows on the render
/// pool, on vector lanes. A pixel with the same codes on both sides (the same depth and
/// space), or transparent on both, is 0 without computing: that is what the
/// formula gives, and most of a preview is background.
pub fn delta_e(a: &PngCodes, b: &PngCodes) -> Result<Vec<f64>, Mismatch> {
    let metric = comparable(a, b)?;
    let (side_a, side_b) = (Side::new(a), Side::new(b));
    let same_coding = a.bits == b.bits && a.space == b.space;
    let width = a.width as usize;
    let mut out = vec![0.0; a.rgba.len()];
    out.par_chunks_mut(width)
        .zip(a.rgba.par_chunks(width).zip(b.rgba.par_chunks(width)))
        .for_each(|(out, (row_a, row_b))| {
            // The row's pixels to compute, as colours for the lanes; a pair
            // equal to the one before it (neighbours often are, at 8 bits)
            // takes its answer instead of a place.
            let (mut colours_a, mut colours_b) =
                (Vec::with_capacity(width), Vec::with_capacity(width));
            let mut places: Vec<(usize, usize)> = Vec::with_capacity(width);
            let mut last: Option<([u16; 4], [u16; 4])> = None;
            for (x, (&pa, &pb)) in row_a.iter().zip(row_b).enumerate() {
                if (same_coding && pa == pb) || (pa[3] == 0 && pb[3] == 0) {
                    continue;
                }
                if last != Some((pa, pb)) {
                    colours_a.push(side_a.light(pa));
                    colours_b.push(side_b.light(pb));
                    last = Some((pa, pb));
                }
                places.push((x, colours_a.len() - 1));
            }
            let mut differences = vec![0.0; colours_a.len()];
            let pairs = Pairs {
                metric,
                to_xyz_a: &side_a.to_xyz,
                to_xyz_b: &side_b.to_xyz,
                a: &colours_a,
                b: &colours_b,
            };
            delta_e::differences(&pairs, &mut differences);
            for (x, k) in places {
                out[x] = differences[k];
            }
        });
    Ok(out)
}

/// Pixels whose alphas differ by more than 1/255, counted exactly:
/// `|a/ma - b/mb| > 1/255` as `255 |a mb - b ma| > ma mb` in integers.
pub fn alpha_mismatches(a: &PngCodes, b: &PngCodes) -> u64 {
    let (ma, mb) = (u64::from(max_code(a.bits)), u64::from(max_code(b.bits)));
    a.rgba
        .par_iter()
        .zip(&b.rgba)
        .filter(|(pa, pb)| {
            let (x, y) = (u64::from(pa[3]) * mb, u64::from(pb[3]) * ma);
            255 * x.abs_diff(y) > ma * mb
        })
        .count() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(space: PngSpace, bits: Bits, rgba: Vec<[u16; 4]>) -> PngCodes {
        PngCodes {
            width: rgba.len() as u32,
            height: 1,
            bits,
            space,
            rgba,
        }
    }

    #[test]
    fn identical_and_transparent_pixels_are_exactly_zero() {
        let pixels = vec![
            [0, 0, 0, 0],
            [255, 0, 0, 0],
            [12, 200, 7, 255],
            [1, 1, 1, 1],
        ];
        let a = image(PngSpace::Srgb, Bits::Eight, pixels.clone());
        let mut other = pixels;
        other[1] = [0, 255, 0, 0];
        let b = image(PngSpace::Srgb, Bits::Eight, other);
        assert_eq!(delta_e(&a, &b).unwrap(), [0.0; 4]);
    }

    #[test]
    fn eight_bits_and_sixteen_of_the_same_value_agree() {
        // 8-bit code c is 16-bit code 257 c: the same v, so Delta E 0 (by
        // computing: the depths differ).
        let a = image(PngSpace::DisplayP3, Bits::Eight, vec![[10, 128, 250, 255]]);
        let b = image(
            PngSpace::DisplayP3,
            Bits::Sixteen,
            vec![[2570, 32896, 64250, 65535]],
        );
        assert!(delta_e(&a, &b).unwrap()[0].abs() < 1e-12);
        assert_eq!(alpha_mismatches(&a, &b), 0);
    }

    #[test]
    fn sizes_and_classes_must_match() {
        let sdr = image(PngSpace::Srgb, Bits::Eight, vec![[0; 4]; 2]);
        let hdr = image(PngSpace::Rec2100Pq, Bits::Sixteen, vec![[0; 4]; 2]);
        let narrow = image(PngSpace::Srgb, Bits::Eight, vec![[0; 4]; 3]);
        assert_eq!(delta_e(&sdr, &hdr), Err(Mismatch::DisplayClass));
        assert_eq!(delta_e(&sdr, &narrow), Err(Mismatch::Width));
    }

    #[test]
    fn one_code_of_alpha_is_no_mismatch_and_two_are() {
        let a = image(PngSpace::Srgb, Bits::Eight, vec![[0, 0, 0, 100]; 3]);
        let b = image(
            PngSpace::Srgb,
            Bits::Eight,
            vec![[0, 0, 0, 101], [0, 0, 0, 102], [0, 0, 0, 100]],
        );
        assert_eq!(alpha_mismatches(&a, &b), 1);
        // 16 bits: 1/255 is 257 codes exactly.
        let c = image(
            PngSpace::Srgb,
            Bits::Sixteen,
            vec![[0, 0, 0, 257 * 100 + 257]; 3],
        );
        let d = image(
            PngSpace::Srgb,
            Bits::Sixteen,
            vec![[0, 0, 0, 257 * 100 + 514]; 3],
        );
        assert_eq!(alpha_mismatches(&a, &c), 0);
        assert_eq!(alpha_mismatches(&a, &d), 3);
    }
}
