//! Exact quantisation: `floor(OETF(L) * (2^bits - 1) + 0.5)` for f64 `L`, with
//! the sRGB OETF (8 and 16 bits) or SMPTE ST 2084's PQ (16 bits, HDR).
//!
//! The reference is the OETF in f64 (palette's float-to-float transfer function),
//! which is exact to the contract's rule except within ~1e-16 of a rounding tie.
//! Calling it per channel costs a `powf` each, so instead we tabulate, once per
//! bit depth, the f64 thresholds where the code steps up: `threshold[k]` is the
//! smallest f64 whose reference code is > k, found by walking f64 bit patterns
//! (their order is the order of the values for non-negative floats) from the
//! EOTF of the tie `(k + 0.5) / max`, a few ulps away (a bisection over all of
//! [0, 1] is the fallback, never needed). A lookup then gives the reference code
//! for every input, bit for bit: a bucket table indexed by the input's exponent
//! and top mantissa bits gives the code at the bucket's lowest value, and a
//! comparison with the next threshold or two finishes it (one for 8 bits: its
//! buckets are narrower than a code step).

use std::sync::OnceLock;

use rayon::prelude::*;

use crate::colour::{pq_encode, srgb_encode};
use crate::lanes::StepTable;

/// The transfer function a quantiser encodes with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Curve {
    /// The sRGB OETF of linear light in [0, 1].
    Srgb,
    /// The PQ inverse EOTF of `y = L / 10000 cd/m²` in [0, 1].
    Pq,
}

impl Curve {
    /// The encoded value of `x` in [0, 1], in f64: the contract's reference.
    pub fn encode(self, x: f64) -> f64 {
        match self {
            Curve::Srgb => srgb_encode(x),
            Curve::Pq => pq_encode(x),
        }
    }

    /// The inverse, a first guess for the thresholds.
    fn decode(self, v: f64) -> f64 {
        match self {
            Curve::Srgb => crate::colour::srgb_decode(v),
            Curve::Pq => crate::colour::pq_decode(v),
        }
    }
}

/// A quantiser for one bit depth and curve.
pub struct Quantiser {
    max: u32,
    /// Bucket tables start at this input's bits: everything below has code 0.
    lowest_bits: u64,
    /// `thresholds[k]`: smallest L with code(L) >= k + 1, for k in 0..max.
    thresholds: Vec<f64>,
    /// The code of the lowest f64 of each bucket: bucket `b` holds the inputs
    /// whose bits `>> shift` are `lowest_bits >> shift` plus `b` (inputs below the
    /// first bucket all have code 0 and share it).
    buckets: Vec<u16>,
    shift: u32,
    /// Threshold comparisons that always finish a lookup from a bucket's start
    /// (thresholds are padded with +inf so a comparison never runs off the end).
    steps: usize,
}

const ONE_F64_BITS: u64 = 0x3FF0_0000_0000_0000;

/// The 8-bit sRGB thresholds as f64 bits: `threshold(k, 255, Curve::Srgb)`
/// for k = 1 ..= 255, tabulated because computing them was most of a
/// process's first PNG row (0.13 ms: some 1,500 `powf`s, a rayon fan-out,
/// and the CPU-feature probe of the first `fma`, 3.7 µs per CPUID in a VM).
/// Written by `cargo run -p bake`;
/// `the_tabulated_eight_bit_thresholds_are_the_computed_ones` computes them
/// again.
#[rustfmt::skip]
const SRGB8_THRESHOLD_BITS: [u64; 255] = include!("srgb8_thresholds.in");

/// The 16-bit thresholds as little-endian f64 bits, `threshold(k, 65535,
/// curve)` for k = 1 ..= 65535: 512 KiB each, tabulated because computing
/// them took a process ~20 ms (sRGB) and ~250 ms (PQ: near its steep end a
/// third of the codes need a bisection of [0, 1] after the walk from the
/// EOTF's guess), more than a CLI render. Baked bits also keep every
/// machine's codes the same whatever its libm. Written by `cargo run -p
/// bake`; `the_tabulated_sixteen_bit_thresholds_are_the_computed_ones`
/// computes them again.
static SRGB16_THRESHOLD_BYTES: &[u8] = include_bytes!("srgb16_thresholds.bin");
static PQ16_THRESHOLD_BYTES: &[u8] = include_bytes!("pq16_thresholds.bin");

/// The thresholds a `*_THRESHOLD_BYTES` file holds.
fn tabulated(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|b| {
            let mut bits = [0u8; 8];
            bits.copy_from_slice(b);
            f64::from_le_bytes(bits)
        })
        .collect()
}

/// 2^-30: every input below it has sRGB code 0 at both depths (the first
/// 16-bit threshold is about 5.9e-7, near 2^-20.7), so the sRGB tables start here.
const LOWEST_BITS: u64 = (1023 - 30) << 52;

/// 2^-50 for PQ, whose curve rises like `y^0.16` from `c1^m2` (7.3e-7): its
/// first 16-bit threshold is near 1.6e-13, about 2^-42.5.
const PQ_LOWEST_BITS: u64 = (1023 - 50) << 52;

/// The contract's sRGB rule in f64, for an already clamped `linear` in [0, 1].
pub fn reference_code(linear: f64, max: u32) -> u32 {
    reference_code_with(Curve::Srgb, linear, max)
}

/// The contract's rule with `curve`, for an already clamped `x` in [0, 1].
pub fn reference_code_with(curve: Curve, x: f64, max: u32) -> u32 {
    (curve.encode(x) * f64::from(max) + 0.5).floor() as u32
}

/// Smallest f64 in [0, 1] whose reference code is >= `k`: the search that
/// makes the tabulated thresholds (`cargo run -p bake`), which tests run
/// again.
fn threshold(k: u32, max: u32, curve: Curve) -> f64 {
    let qualifies = |bits: u64| reference_code_with(curve, f64::from_bits(bits), max) >= k;
    let one = 1f64.to_bits();
    // The EOTF and OETF invert each other to a few ulps, so the threshold is a
    // few steps from the EOTF of the tie: walk there (two to four evaluations
    // of the OETF, where a bisection took fifteen; the 16-bit tables went from
    // 28 ms to a few). Codes grow with L, so the first step that changes the
    // answer is the threshold.
    let guess = curve
        .decode((f64::from(k) - 0.5) / f64::from(max))
        .to_bits()
        .min(one);
    let mut bits = guess;
    if qualifies(bits) {
        for _ in 0..64 {
            if bits == 0 || !qualifies(bits - 1) {
                return f64::from_bits(bits);
            }
            bits -= 1;
        }
    } else {
        for _ in 0..64 {
            bits += 1;
            if bits > one {
                break;
            }
            if qualifies(bits) {
                return f64::from_bits(bits);
            }
        }
    }
    // Not within 64 ulps (never seen): bisect over all of [0, 1].
    let (mut lo, mut hi) = (0, one);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if qualifies(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    f64::from_bits(lo)
}

/// The smallest f64 of each code `k` above 0 at `bits` bits, in order, by
/// search: what `cargo run -p bake` writes into the tabulated thresholds.
pub fn searched_thresholds(bits: u32, curve: Curve) -> Vec<f64> {
    let max = (1u32 << bits) - 1;
    // Independent per code: in parallel (65 535 of them at 16 bits).
    (1..=max)
        .into_par_iter()
        .map(|k| threshold(k, max, curve))
        .collect()
}

/// `cell`'s value, built by `build` outside the cell when it is empty.
///
/// The tables are built by rayon jobs, and a rayon worker that waits for
/// them runs other jobs meanwhile, one of which may be a render that wants
/// the same table: inside `get_or_init` that is the cell initialised again
/// from the thread initialising it, a deadlock; outside, it is the same
/// table built twice (deterministic: the first one stored is kept).
fn built_once<T>(cell: &'static OnceLock<T>, build: impl FnOnce() -> T) -> &'static T {
    if let Some(value) = cell.get() {
        return value;
    }
    let value = build();
    cell.get_or_init(move || value)
}

impl Quantiser {
    /// Tables for `bits`-bit codes of `curve` with buckets of `2^shift` f64
    /// bit patterns, from the input whose bits are `lowest_bits`, by search.
    #[cfg(test)]
    fn build(bits: u32, shift: u32, curve: Curve, lowest_bits: u64) -> Quantiser {
        Quantiser::with_thresholds(shift, lowest_bits, searched_thresholds(bits, curve))
    }

    /// The tables around `thresholds` (of every code above 0, in order).
    fn with_thresholds(shift: u32, lowest_bits: u64, thresholds: Vec<f64>) -> Quantiser {
        let max = thresholds.len() as u32;
        let (first, last) = (lowest_bits >> shift, ONE_F64_BITS >> shift);
        let mut buckets = Vec::with_capacity((last - first + 1) as usize);
        let mut code = 0usize;
        for b in first..=last {
            let lowest = f64::from_bits(b << shift);
            while code < thresholds.len() && lowest >= thresholds[code] {
                code += 1;
            }
            buckets.push(code as u16);
        }
        // From a bucket's start a lookup climbs past at most the thresholds
        // inside that bucket, which is how far the next bucket's code is.
        let widest = buckets
            .windows(2)
            .map(|w| usize::from(w[1] - w[0]))
            .max()
            .unwrap_or(0);
        let steps = widest.max(1);
        let mut thresholds = thresholds;
        thresholds.extend(std::iter::repeat_n(f64::INFINITY, steps + 1));
        Quantiser {
            max,
            lowest_bits,
            thresholds,
            buckets,
            shift,
            steps,
        }
    }

    /// The 8-bit quantiser (~10 KB; its buckets built on first use from
    /// the tabulated thresholds).
    pub fn eight() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        // Buckets keep 7 mantissa bits: under one code step each (the OETF's
        // slope times a bucket's width is at most 0.88 codes), so one comparison.
        built_once(&Q, || {
            let thresholds = SRGB8_THRESHOLD_BITS.map(f64::from_bits).to_vec();
            Quantiser::with_thresholds(52 - 7, LOWEST_BITS, thresholds)
        })
    }

    /// The 16-bit quantiser (buckets built on first use from the tabulated
    /// thresholds, ~1.1 MB).
    pub fn sixteen() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        // Buckets keep 13 mantissa bits: a few code steps each.
        built_once(&Q, || {
            Quantiser::with_thresholds(52 - 13, LOWEST_BITS, tabulated(SRGB16_THRESHOLD_BYTES))
        })
    }

    /// The 16-bit PQ quantiser (HDR PNG), its buckets built on first use
    /// from the tabulated thresholds: its input is
    /// `y = L / 10000 cd/m²`.
    pub fn pq16() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        built_once(&Q, || {
            Quantiser::with_thresholds(52 - 13, PQ_LOWEST_BITS, tabulated(PQ16_THRESHOLD_BYTES))
        })
    }

    /// The largest code, `2^bits - 1`.
    pub fn max(&self) -> u32 {
        self.max
    }

    /// The code of `l` (linear light for sRGB, `L / 10000` for PQ); `l` is
    /// clamped to [0, 1] first (NaN gives 0).
    #[inline]
    pub fn code(&self, l: f64) -> u16 {
        let l = if l > 0.0 { l.min(1.0) } else { 0.0 };
        // Non-negative floats order as their bits: the bucket is a subtraction.
        let bucket =
            ((l.to_bits() >> self.shift).saturating_sub(self.lowest_bits >> self.shift)) as usize;
        let mut code = usize::from(self.buckets[bucket]);
        // A fixed number of branch-free steps: each adds 1 while l is past the
        // next threshold (they are sorted, so the first miss ends the climb).
        for _ in 0..self.steps {
            code += usize::from(l >= self.thresholds[code]);
        }
        code as u16
    }

    /// A straight (linear, no OETF) value in [0, 1] quantised the same way: alpha.
    #[inline]
    pub fn linear_code(&self, a: f64) -> u16 {
        let a = if a > 0.0 { a.min(1.0) } else { 0.0 };
        // floor(a max + 0.5): the sum is at least 0.5, where truncation is
        // floor (and, without SSE4.1, `floor` is a libm call per pixel).
        (a * f64::from(self.max) + 0.5) as u16
    }
}

/// The 8-bit sRGB lookup as a [`StepTable`]: the same codes as
/// [`Quantiser::eight`], with fixed-size tables (no bounds checks) and a
/// vector kernel for whole rows. This is the PNG encoder's inner loop.
pub struct EightBit {
    table: StepTable,
}

impl EightBit {
    /// The table, built on first use from [`Quantiser::eight`]; `None` if
    /// the step table refused its thresholds (never seen: they come from the
    /// exact quantiser, and a test builds it), when callers code with the
    /// quantiser itself, the same codes more slowly.
    pub fn get() -> Option<&'static EightBit> {
        static T: OnceLock<Option<EightBit>> = OnceLock::new();
        built_once(&T, || {
            let q = Quantiser::eight();
            let buckets: Vec<u8> = q.buckets.iter().map(|&code| code as u8).collect();
            let table = StepTable::new(LOWEST_BITS >> q.shift, q.shift, &buckets, &q.thresholds);
            table.ok().map(|table| EightBit { table })
        })
        .as_ref()
    }

    /// [`Quantiser::code`] at 8 bits.
    #[inline]
    pub fn code(&self, l: f64) -> u8 {
        self.table.code(l)
    }

    /// `out[i] = self.code(ls[i])`, several values at once.
    pub fn codes(&self, ls: &[f64], out: &mut [u8]) {
        self.table.codes(ls, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_that_wants_a_table_while_it_is_built_builds_it_too() {
        // One worker: the build's scope waits for its spawned job, which the
        // worker runs itself, and that job wants the table being built
        // (what a render's row does when the build's rayon jobs let the
        // worker run it). A watchdog turns a deadlock into a failure.
        static CELL: OnceLock<u32> = OnceLock::new();
        let (done, finished) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .expect("pool");
            let value = pool.install(|| {
                *built_once(&CELL, || {
                    let mut inner = 0;
                    rayon::scope(|s| s.spawn(|_| inner = *built_once(&CELL, || 2)));
                    assert_eq!(inner, 2);
                    1
                })
            });
            let _ = done.send(value);
        });
        let value = finished
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("no deadlock");
        // The inner build finished first and was stored; the outer one's
        // table is dropped.
        assert_eq!(value, 2);
    }

    fn check_against_reference(q: &Quantiser, stride: u32) {
        let check = |l: f64| {
            assert_eq!(
                u32::from(q.code(l)),
                reference_code(l, q.max()),
                "L = {l:e}"
            )
        };
        let mut bits = 0u32;
        while bits <= 0x3F80_0000 {
            check(f64::from(f32::from_bits(bits)));
            bits += stride;
        }
        // Every threshold and its f64 neighbours, where an off-by-one would show.
        for &t in q.thresholds.iter().filter(|t| t.is_finite()) {
            for d in -3i64..=3 {
                let b = (t.to_bits() as i64 + d).clamp(0, 1f64.to_bits() as i64) as u64;
                check(f64::from_bits(b));
            }
        }
        // And f64 values just below and above f32 values, and bucket edges.
        let mut bits = 1u32;
        while bits < 0x3F80_0000 {
            let v = f64::from(f32::from_bits(bits));
            check(v * (1.0 - 1e-9));
            check(v * (1.0 + 1e-9));
            bits += stride * 7;
        }
    }

    #[test]
    fn the_tabulated_eight_bit_thresholds_are_the_computed_ones() {
        let computed = searched_thresholds(8, Curve::Srgb);
        for (k, (&tabulated, &computed)) in SRGB8_THRESHOLD_BITS.iter().zip(&computed).enumerate() {
            assert_eq!(
                tabulated,
                computed.to_bits(),
                "code {}: tabulated {:e}, computed {computed:e} (regenerate with \
                 `cargo run -p bake`)",
                k + 1,
                f64::from_bits(tabulated)
            );
        }
        assert_eq!(computed.len(), SRGB8_THRESHOLD_BITS.len());
        // And the tables built from either are the same.
        let built = Quantiser::build(8, 52 - 7, Curve::Srgb, LOWEST_BITS);
        let q = Quantiser::eight();
        assert_eq!(
            (built.max, built.steps, built.shift),
            (q.max, q.steps, q.shift)
        );
        assert_eq!(built.buckets, q.buckets);
        assert!(built
            .thresholds
            .iter()
            .zip(&q.thresholds)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    const SIXTEEN_BIT_FILES: [(Curve, &str, u64); 2] = [
        (Curve::Srgb, "srgb16_thresholds.bin", LOWEST_BITS),
        (Curve::Pq, "pq16_thresholds.bin", PQ_LOWEST_BITS),
    ];

    #[test]
    fn the_tabulated_sixteen_bit_thresholds_are_the_computed_ones() {
        for ((curve, file, lowest), q) in SIXTEEN_BIT_FILES
            .into_iter()
            .zip([Quantiser::sixteen(), Quantiser::pq16()])
        {
            let computed = searched_thresholds(16, curve);
            let bytes = match curve {
                Curve::Srgb => SRGB16_THRESHOLD_BYTES,
                Curve::Pq => PQ16_THRESHOLD_BYTES,
            };
            let table = tabulated(bytes);
            assert_eq!(table.len(), computed.len(), "{file}");
            let differ = table
                .iter()
                .zip(&computed)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(
                differ, 0,
                "{file}: {differ} thresholds differ from the computed ones (rewrite it \
                 with `cargo run -p bake`)"
            );
            // And the quantiser built from them is the one built by search.
            let built = Quantiser::with_thresholds(52 - 13, lowest, computed);
            assert_eq!(
                (built.max, built.steps, built.shift, built.lowest_bits),
                (q.max, q.steps, q.shift, q.lowest_bits),
                "{file}"
            );
            assert!(built.buckets == q.buckets, "{file}");
        }
    }

    #[test]
    fn an_eight_bit_lookup_takes_one_comparison() {
        let q = Quantiser::eight();
        assert_eq!(q.steps, 1);
        // The fixed-size table holds every bucket, and 255 is the last code.
        assert!(q.buckets.len() <= 4096, "{}", q.buckets.len());
        assert_eq!(q.thresholds[255], f64::INFINITY);
    }

    #[test]
    fn the_eight_bit_step_table_gives_the_quantiser_codes_on_every_isa() {
        let (q, t) = (
            Quantiser::eight(),
            EightBit::get().expect("the 8-bit table builds"),
        );
        let mut values = vec![-1.0, f64::NAN, f64::INFINITY, 0.0, -0.0, 2.0, 5e-324];
        let mut bits = 0u64;
        while bits <= 1f64.to_bits() + (1 << 40) {
            values.push(f64::from_bits(bits));
            bits += (1 << 36) + 12345;
        }
        for &th in &q.thresholds[..255] {
            for d in [-1i64, 0, 1] {
                values.push(f64::from_bits((th.to_bits() as i64 + d) as u64));
            }
        }
        let expected: Vec<u16> = values.iter().map(|&l| q.code(l)).collect();
        for (&l, &code) in values.iter().zip(&expected) {
            assert_eq!(u16::from(t.code(l)), code, "L = {l:e}");
        }
        let runs = crate::lanes::for_each_isa(|isa| {
            let mut out = vec![0; values.len()];
            t.table.codes_with(isa, &values, &mut out);
            out
        });
        for (isa, out) in runs {
            assert_eq!(out.len(), expected.len());
            for ((&l, &code), &got) in values.iter().zip(&expected).zip(&out) {
                assert_eq!(u16::from(got), code, "{isa:?}: L = {l:e}");
            }
        }
    }

    #[test]
    fn bucket_edges_and_the_smallest_inputs_quantise_exactly() {
        for q in [Quantiser::eight(), Quantiser::sixteen()] {
            let first = LOWEST_BITS >> q.shift;
            for b in (first..=ONE_F64_BITS >> q.shift).step_by(7) {
                for d in [-1i64, 0, 1] {
                    let l = f64::from_bits(((b << q.shift) as i64 + d) as u64);
                    assert_eq!(
                        u32::from(q.code(l)),
                        reference_code(l, q.max()),
                        "L = {l:e}"
                    );
                }
            }
            for l in [f64::MIN_POSITIVE, 5e-324, 1e-200, 2f64.powi(-30), 1e-9] {
                assert_eq!(
                    u32::from(q.code(l)),
                    reference_code(l, q.max()),
                    "L = {l:e}"
                );
            }
        }
    }

    #[test]
    fn eight_bit_codes_equal_the_f64_rule_at_thresholds_and_a_sweep() {
        check_against_reference(Quantiser::eight(), 997);
    }

    #[test]
    fn sixteen_bit_codes_equal_the_f64_rule_at_thresholds_and_a_sweep() {
        check_against_reference(Quantiser::sixteen(), 9973);
    }

    #[test]
    fn out_of_range_inputs_clamp() {
        let q = Quantiser::eight();
        assert_eq!(q.code(-1.0), 0);
        assert_eq!(q.code(f64::NAN), 0);
        assert_eq!(q.code(7.0), 255);
        assert_eq!(q.code(1.0), 255);
        assert_eq!(q.code(0.0), 0);
    }

    #[test]
    fn alpha_ties_round_up_from_the_exact_f64_mean() {
        // 0.9 * 255 = 229.5 (f64's 0.9 is just above): 230, as an f64 reference gives.
        assert_eq!(Quantiser::eight().linear_code(4.5 / 5.0), 230);
        assert_eq!(Quantiser::eight().linear_code(0.5), 128);
    }
}
