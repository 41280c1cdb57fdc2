//! swatch's half of `tools/ocio/run`: ACES 2.0 of the colours in a file, as
//! the PNG encoder computes them (the lane transform of
//! `aces2::display_batch` in the precision the answer's depth takes, then
//! the exact quantiser of contract 8.2), timed on the calling thread only.
//!
//! ```text
//! ocio-yardstick COLOURS.f32 PRESET ROUNDS CODES_OUT [avx2]
//! ```
//!
//! `COLOURS.f32` holds ACES2065-1 colours (3 x f32 LE each); `PRESET` is
//! `srgb`, `display-p3` (8-bit codes) or `rec2100-pq` (16-bit PQ codes),
//! each on the fast lanes, as the encoder takes them. Prints the median ns per colour over `ROUNDS` and writes
//! the last round's codes (3 x u16 LE per colour) to `CODES_OUT`. With
//! `avx2`, the lanes of AVX2 (on a CPU that has them) instead of the best
//! instruction set.

use std::time::Instant;

use anyhow::{bail, Context};
use swatch::colour::aces2::{self, Aces2Preset, Precision};
use swatch::encode::quantise::{EightBit, Quantiser};
use swatch::lanes::Isa;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (args, isa) = match args.as_slice() {
        [rest @ .., last] if last == "avx2" => (rest, Isa::Avx2.effective()),
        all => (all, Isa::detect()),
    };
    let [colours, preset, rounds, codes_out] = args else {
        bail!("usage: ocio-yardstick COLOURS.f32 PRESET ROUNDS CODES_OUT [avx2]");
    };
    let bytes = std::fs::read(colours).with_context(|| format!("reading {colours}"))?;
    let ap0: Vec<[f32; 3]> = bytes
        .chunks_exact(12)
        .map(|c| {
            std::array::from_fn(|i| f32::from_le_bytes(c[4 * i..4 * i + 4].try_into().unwrap()))
        })
        .collect();
    let (preset, precision) = match preset.as_str() {
        "srgb" => (Aces2Preset::Sdr100Rec709, Precision::Fast),
        "display-p3" => (Aces2Preset::Sdr100P3D65, Precision::Fast),
        "rec2100-pq" => (Aces2Preset::Hdr1000Rec2020, Precision::Fast),
        other => bail!("unknown preset {other}"),
    };
    let rounds: usize = rounds.parse().context("ROUNDS")?;
    let mut display = vec![[0.0f32; 3]; ap0.len()];
    let mut codes = vec![[0u16; 3]; ap0.len()];
    // The quantiser the answer's depth takes, its tables built before the
    // clock starts (as a service has them).
    let (pq, eight) = (Quantiser::pq16(), EightBit::get());
    let code = |v: f32| {
        let x = preset.curve_input(v);
        match (preset, eight) {
            (Aces2Preset::Hdr1000Rec2020, _) => pq.code(x),
            (_, Some(eight)) => u16::from(eight.code(x)),
            (_, None) => Quantiser::eight().code(x),
        }
    };
    let mut times = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let start = Instant::now();
        // A PNG row's batch at a time, as the encoder hands them over.
        for (ap0, (display, codes)) in ap0
            .chunks(512)
            .zip(display.chunks_mut(512).zip(codes.chunks_mut(512)))
        {
            aces2::display_batch(preset, isa, precision, ap0, display);
            for (d, c) in display.iter().zip(codes.iter_mut()) {
                *c = d.map(code);
            }
        }
        times.push(start.elapsed().as_secs_f64());
        std::hint::black_box(&codes);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!("{:.2}", median * 1e9 / ap0.len() as f64);
    let out: Vec<u8> = codes
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    std::fs::write(codes_out, out).with_context(|| format!("writing {codes_out}"))?;
    Ok(())
}
