//! What a comparison says (contract 8.1): the summary of the per-pixel
//! Delta E, its one-line and header forms, and the heat map's bands.

use rayon::prelude::*;
use serde_json::{json, Value};

use crate::colour::delta_e::Metric;
use crate::encode::png::encode_opaque_srgb8;
use crate::encode::EncodeError;

/// How much difference passes: pixels over `threshold` Delta E may be at
/// most `floor(allow × pixels)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Delta E above which a pixel is "over"; finite, > 0 (default 1).
    pub threshold: f64,
    /// The fraction of pixels that may be over, in [0, 1] (default 0).
    pub allow: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            threshold: 1.0,
            allow: 0.0,
        }
    }
}

/// The summary of a comparison; every number f64 (counts whole).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// CIEDE2000 (SDR) or ITP (HDR).
    pub metric: Metric,
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width × height`.
    pub pixels: u64,
    /// Mean Delta E.
    pub mean: f64,
    /// Percentiles 50, 95 and 99: the value at rank `ceil(p × pixels / 100)`
    /// (1-based) of the ascending list.
    pub p50: f64,
    /// See `p50`.
    pub p95: f64,
    /// See `p50`.
    pub p99: f64,
    /// The largest Delta E.
    pub max: f64,
    /// `[x, y]` of the first pixel (row-major) with `max`.
    pub max_at: [u32; 2],
    /// The tolerance it was judged by.
    pub tolerance: Tolerance,
    /// Pixels with Delta E > threshold.
    pub over: u64,
    /// `over <= floor(allow × pixels)`.
    pub pass: bool,
    /// Pixels whose alphas differ by more than 1/255.
    pub alpha_mismatch: u64,
}

/// Bits of a value's bucket: its top 16 (exponent and 4 bits of mantissa,
/// sixteenth-octave buckets), which order as the values do (none negative).
const BUCKET_SHIFT: u32 = 48;

/// The values at the 1-based `ranks` (each in 1..=len) of the ascending
/// order of `values` (none negative or NaN): a radix selection, exact. One
/// pass counts the values of each bucket; the buckets that hold a rank give
/// up their values (few, but for a flat image), and those are selected in.
/// No copy of the whole list is made or sorted (at 1024², 8 MiB and a third
/// of the summary's time).
fn at_ranks<const K: usize>(values: &[f64], ranks: [usize; K]) -> [f64; K] {
    // Exact zeros (most of a comparison, all of two equal images) come
    // first and are answered without counting or selecting anything else.
    let zeros = values.par_iter().filter(|&&v| v == 0.0).count();
    let mut out = [0.0; K];
    if ranks.iter().all(|&rank| rank <= zeros) {
        return out;
    }
    let buckets = 1usize << (64 - BUCKET_SHIFT);
    let mut counts = values
        .par_chunks(1 << 18)
        .map(|chunk| {
            let mut counts = vec![0u32; buckets];
            for v in chunk {
                counts[(v.to_bits() >> BUCKET_SHIFT) as usize] += 1;
            }
            counts
        })
        .reduce(
            || vec![0u32; buckets],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                a
            },
        );
    // Bucket 0 keeps only the values other than zero below 2^-1018, if any.
    counts[0] -= zeros as u32;
    // Each rank's bucket, and the rank within it.
    let mut targets = [(usize::MAX, 0usize); K];
    for (target, &rank) in targets.iter_mut().zip(&ranks) {
        if rank <= zeros {
            continue;
        }
        let mut below = zeros;
        for (bucket, &count) in counts.iter().enumerate() {
            if below + count as usize >= rank {
                *target = (bucket, rank - below - 1);
                break;
            }
            below += count as usize;
        }
    }
    for (o, &(bucket, index)) in out.iter_mut().zip(&targets) {
        if bucket == usize::MAX {
            continue;
        }
        let mut members: Vec<u64> = values
            .par_iter()
            .map(|v| v.to_bits())
            .filter(|&bits| bits != 0 && (bits >> BUCKET_SHIFT) as usize == bucket)
            .collect();
        if members.is_empty() {
            continue;
        }
        let index = index.min(members.len() - 1);
        *o = f64::from_bits(*members.select_nth_unstable(index).1);
    }
    out
}

/// The summary of `delta_e` (row-major, `width` a row, none negative or
/// NaN) judged by `tolerance`, with `alpha_mismatch` counted by the caller.
pub fn summarise(
    metric: Metric,
    width: u32,
    delta_e: &[f64],
    tolerance: Tolerance,
    alpha_mismatch: u64,
) -> Summary {
    let pixels = delta_e.len();
    let width_us = (width as usize).max(1);
    // Each row's sum, maximum and count on the pool, then the rows in order:
    // the same sum (and so the same mean, to the bit) whatever the pool's
    // size, since the rows, not the threads, split the work.
    let rows: Vec<(f64, f64, usize, u64)> = delta_e
        .par_chunks(width_us)
        .enumerate()
        .map(|(y, row)| {
            let (mut sum, mut max, mut max_index, mut over) = (0.0, 0.0, y * width_us, 0u64);
            for (x, &d) in row.iter().enumerate() {
                sum += d;
                if d > max {
                    (max, max_index) = (d, y * width_us + x);
                }
                over += u64::from(d > tolerance.threshold);
            }
            (sum, max, max_index, over)
        })
        .collect();
    let (mut sum, mut max, mut max_index, mut over) = (0.0, 0.0, 0, 0u64);
    for (row_sum, row_max, row_index, row_over) in rows {
        sum += row_sum;
        if row_max > max {
            (max, max_index) = (row_max, row_index);
        }
        over += row_over;
    }
    let rank = |p: usize| (p * pixels).div_ceil(100).max(1);
    let [p50, p95, p99] = if pixels == 0 {
        [0.0; 3]
    } else {
        at_ranks(delta_e, [rank(50), rank(95), rank(99)])
    };
    let allowed = (tolerance.allow * pixels as f64).floor() as u64;
    Summary {
        metric,
        width,
        height: (pixels / width_us) as u32,
        pixels: pixels as u64,
        mean: if pixels == 0 {
            0.0
        } else {
            sum / pixels as f64
        },
        p50,
        p95,
        p99,
        max,
        max_at: [(max_index % width_us) as u32, (max_index / width_us) as u32],
        tolerance,
        over,
        pass: over <= allowed,
        alpha_mismatch,
    }
}

impl Summary {
    /// The summary as the JSON answer has it.
    pub fn to_json(&self) -> Value {
        json!({
            "metric": self.metric.name(),
            "width": self.width,
            "height": self.height,
            "pixels": self.pixels,
            "mean": self.mean,
            "p50": self.p50,
            "p95": self.p95,
            "p99": self.p99,
            "max": self.max,
            "max_at": self.max_at,
            "threshold": self.tolerance.threshold,
            "allow": self.tolerance.allow,
            "over": self.over,
            "pass": self.pass,
            "alpha_mismatch": self.alpha_mismatch,
        })
    }

    /// The heat map's `Delta-E` header: `metric=…; mean=…; p95=…; max=…; over=…; pass=…`.
    pub fn header(&self) -> String {
        format!(
            "metric={}; mean={}; p95={}; max={}; over={}; pass={}",
            self.metric.name(),
            self.mean,
            self.p95,
            self.max,
            self.over,
            self.pass
        )
    }

    /// The CLI's line: metric, mean, p95, max, over of pixels, PASS or FAIL.
    pub fn line(&self) -> String {
        format!(
            "{} mean {:.4} p95 {:.4} max {:.4} at [{}, {}]; {} of {} pixels over {}: {}",
            self.metric.name(),
            self.mean,
            self.p95,
            self.max,
            self.max_at[0],
            self.max_at[1],
            self.over,
            self.pixels,
            self.tolerance.threshold,
            if self.pass { "PASS" } else { "FAIL" }
        )
    }
}

/// The heat map's bands: lower edges (each included) and colours.
pub const BANDS: [(f64, [u8; 3]); 6] = [
    (0.0, [0, 0, 0]),     // no visible difference
    (0.5, [0, 80, 255]),  // below a just-noticeable difference
    (1.0, [0, 192, 64]),  // just noticeable
    (2.0, [240, 224, 0]), // noticeable side by side
    (4.0, [255, 128, 0]), // clearly different
    (8.0, [255, 0, 0]),   // different colours
];

/// The colour of a Delta E's band.
pub fn band(delta_e: f64) -> [u8; 3] {
    BANDS
        .iter()
        .rev()
        .find(|(edge, _)| delta_e >= *edge)
        .map_or(BANDS[0].1, |(_, colour)| *colour)
}

/// The heat map of `delta_e` (row-major, `width` a row) as an opaque 8-bit
/// sRGB PNG.
pub fn heat_map(width: u32, delta_e: &[f64]) -> Result<Vec<u8>, EncodeError> {
    let rgb: Vec<u8> = delta_e.iter().flat_map(|&d| band(d)).collect();
    let height = delta_e.len() / (width as usize).max(1);
    encode_opaque_srgb8(width, height as u32, &rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_the_contracts_ranks() {
        // 20 values 1..=20 shuffled, 5 zeros: 25 pixels.
        let mut values: Vec<f64> = (1..=20).map(f64::from).collect();
        values.reverse();
        values.extend([0.0; 5]);
        values.swap(3, 22);
        let s = summarise(Metric::Ciede2000, 5, &values, Tolerance::default(), 0);
        // ceil(50·25/100) = 13: the 13th ascending is 8 (5 zeros, then 1..).
        assert_eq!((s.p50, s.p95, s.p99, s.max), (8.0, 19.0, 20.0, 20.0));
        assert_eq!(s.mean, 210.0 / 25.0);
        assert_eq!(s.max_at, [0, 0]);
        assert_eq!((s.over, s.pass), (19, false));
    }

    #[test]
    fn all_zero_passes_with_zeros_everywhere() {
        let s = summarise(Metric::Itp, 3, &[0.0; 6], Tolerance::default(), 0);
        assert_eq!(
            (s.mean, s.p50, s.p99, s.max, s.max_at, s.over),
            (0.0, 0.0, 0.0, 0.0, [0, 0], 0)
        );
        assert!(s.pass);
        assert_eq!(s.height, 2);
    }

    #[test]
    fn allow_is_floored_and_the_first_maximum_wins() {
        let values = [0.0, 3.0, 1.0, 3.0];
        let tolerance = Tolerance {
            threshold: 1.0,
            allow: 0.5,
        };
        let s = summarise(Metric::Ciede2000, 2, &values, tolerance, 0);
        assert_eq!((s.over, s.pass, s.max_at), (2, true, [1, 0]));
        let s = summarise(
            Metric::Ciede2000,
            2,
            &values,
            Tolerance {
                allow: 0.49,
                ..tolerance
            },
            0,
        );
        assert!(!s.pass);
    }

    #[test]
    fn bands_include_their_lower_edge() {
        assert_eq!(band(0.0), [0, 0, 0]);
        assert_eq!(band(0.499_999), [0, 0, 0]);
        assert_eq!(band(0.5), [0, 80, 255]);
        assert_eq!(band(1.0), [0, 192, 64]);
        assert_eq!(band(3.999), [240, 224, 0]);
        assert_eq!(band(4.0), [255, 128, 0]);
        assert_eq!(band(8.0), [255, 0, 0]);
        assert_eq!(band(1e300), [255, 0, 0]);
    }
}
