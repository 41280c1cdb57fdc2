//! A function of f32 in [0, 1] tabulated at every f32 whose low 16 bits are
//! zero and interpolated linearly in those bits, several values at once:
//! adaptive sampling's display-space OETF.
//!
//! Within a binade an f32's low 16 bits are linear in its value, so the
//! interpolation is linear in the value between two table points. The
//! vector kernels gather both points of each lane and interpolate with the
//! scalar [`lerp_bits`]'s separate multiply and add (no fused multiply-add:
//! Rust does not contract the scalar one either), so every lane gives the
//! scalar value bit for bit, which is the definition.

use super::{Isa, LaneKernel, Vector};

/// `table[i] + (table[i + 1] - table[i]) * f`, where `i` is `|x|`'s bits
/// shifted right by 16 (at most `table.len() - 2`) and `f` its low 16 bits
/// over 2^16. For `x` in [0, 1] and a table reaching one entry past 1.0's,
/// the interpolation between the points around `x`; NaN and values past
/// the table take its last but one entry.
///
/// Panics if the table has fewer than 2 entries.
#[inline(always)]
pub fn lerp_bits(table: &[f32], x: f32) -> f32 {
    let bits = x.abs().to_bits();
    let i = ((bits >> 16) as usize).min(table.len() - 2);
    let frac = (bits & 0xFFFF) as f32 * (1.0 / 65536.0);
    let (lo, hi) = (table[i], table[i + 1]);
    lo + (hi - lo) * frac
}

/// Why [`lerp_bits_with`] refused its arguments (and wrote nothing).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LerpError {
    /// The table has fewer than 2 entries or more than 2^31.
    #[error("a table of {0} entries (2 to 2^31 are interpolated)")]
    TableSize(usize),
    /// `out` is not as long as `xs`.
    #[error("{values} values but room for {room}")]
    Lengths {
        /// `xs.len()`.
        values: usize,
        /// `out.len()`.
        room: usize,
    },
}

/// [`lerp_bits`] of every value of `xs` into `out`, on the vectors of `isa`.
pub fn lerp_bits_with(
    isa: Isa,
    table: &[f32],
    xs: &[f32],
    out: &mut [f32],
) -> Result<(), LerpError> {
    if !(2..=1 << 31).contains(&table.len()) {
        return Err(LerpError::TableSize(table.len()));
    }
    if xs.len() != out.len() {
        return Err(LerpError::Lengths {
            values: xs.len(),
            room: out.len(),
        });
    }
    super::dispatch(isa, LerpBits { table, xs, out });
    Ok(())
}

/// [`lerp_bits_with`] as lane work: [`Vector::lerp_bits`] of the
/// dispatched instruction set.
struct LerpBits<'a> {
    table: &'a [f32],
    xs: &'a [f32],
    out: &'a mut [f32],
}

impl LaneKernel for LerpBits<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        V::lerp_bits(self.table, self.xs, self.out);
    }
}

/// The scalar loop: the portable path and the vector kernels' tails.
pub(super) fn lerp_bits_scalar(table: &[f32], xs: &[f32], out: &mut [f32]) {
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = lerp_bits(table, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::for_each_isa;

    #[test]
    fn every_isa_gives_the_scalar_values() {
        // An uneven table (so a wrong entry or a wrong interpolation shows),
        // one entry past 1.0's.
        let entries = (1f32.to_bits() >> 16) as usize + 2;
        let table: Vec<f32> = (0..entries)
            .map(|i| ((i * 2_654_435_761) % 1000) as f32 / 999.0)
            .collect();
        let mut xs: Vec<f32> = (0..=20_000).map(|i| i as f32 / 20_000.0).collect();
        xs.extend([
            0.0,
            -0.0,
            1.0,
            -0.5,
            f32::MIN_POSITIVE,
            f32::from_bits(1),
            f32::from_bits(0x3F7F_FFFF),
            f32::from_bits(0x3F80_0001),
            2.0,
            f32::INFINITY,
            f32::NAN,
        ]);
        // Every low-bit pattern of one entry, and an odd count for the tails.
        xs.extend((0..=0xFFFFu32).map(|b| f32::from_bits(0x3E80_0000 | b)));
        xs.push(0.3);
        assert_eq!(xs.len() % 2, 1);
        let expected: Vec<u32> = xs.iter().map(|&x| lerp_bits(&table, x).to_bits()).collect();
        // Spot values against the formula by hand.
        let at = |bits: u32| lerp_bits(&table, f32::from_bits(bits));
        assert_eq!(at(0x3E80_0000), table[0x3E80]);
        assert_eq!(
            at(0x3E80_8000),
            table[0x3E80] + (table[0x3E81] - table[0x3E80]) * 0.5
        );
        assert_eq!(at(f32::NAN.to_bits()), table[entries - 2]);
        assert_eq!(at(2f32.to_bits()), table[entries - 2]);
        let runs = for_each_isa(|isa| {
            let mut out = vec![0.0; xs.len()];
            lerp_bits_with(isa, &table, &xs, &mut out).expect("a valid table");
            out
        });
        for (isa, out) in runs {
            assert_eq!(out.len(), expected.len());
            for (k, (o, e)) in out.iter().zip(&expected).enumerate() {
                assert_eq!(o.to_bits(), *e, "{isa:?} x = {:e}", xs[k]);
            }
        }
    }

    #[test]
    fn a_table_of_one_entry_or_a_short_output_is_refused() {
        let mut out = [7.0];
        for isa in Isa::ALL {
            let refused = lerp_bits_with(isa, &[0.0], &[0.5], &mut out);
            assert_eq!(refused, Err(LerpError::TableSize(1)), "{isa:?}");
            let refused = lerp_bits_with(isa, &[0.0, 1.0], &[0.5, 0.25], &mut out);
            assert_eq!(
                refused,
                Err(LerpError::Lengths { values: 2, room: 1 }),
                "{isa:?}"
            );
        }
        assert_eq!(out, [7.0], "nothing written");
    }
}
