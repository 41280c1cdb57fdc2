//! The display-space rule of adaptive sampling: linear values through the
//! answer's exposure and the sRGB OETF (a table of it), and pass 1's verdict
//! on four rays from their jump and twist there.

use std::sync::OnceLock;

use super::Refine;
use crate::colour::srgb_encode;
use crate::colour::view::Transform;
use crate::lanes::{self, Vector, MAX_LANES};

/// Display-space value of a linear premultiplied channel: exposure, clamp, sRGB
/// OETF (a decision aid only; it never reaches an output file).
///
/// The OETF is tabulated at the 2^16-pattern steps of `l`'s f32 bits and
/// interpolated linearly in the low 16 bits, which within a binade is linear
/// in `l`: off the exact f64 OETF by under 3e-6 (a test holds it to that),
/// under a thousandth of the default tolerance, for a table lookup instead of
/// a `powf` per channel (which took a quarter of an adaptive render).
///
/// [`lanes::lerp_bits_with`] gives the same values many at a time.
#[inline(always)]
pub(super) fn display(table: &DisplayTable, linear: f64, scale: f64) -> f32 {
    lanes::lerp_bits(table, display_linear(linear, scale))
}

/// The table's argument: the exposed value clamped to [0, 1] (-0.0 reads as
/// 0.0 in the table, whose display value differs only in the sign of zero,
/// which no jump or twist can see; NaN takes 1.0's entry).
#[inline(always)]
pub(super) fn display_linear(linear: f64, scale: f64) -> f32 {
    (linear * scale).clamp(0.0, 1.0) as f32
}

/// Entries of [`display_table`]: every f32 whose low 16 bits are zero, from
/// 0 to the one after 1.0.
pub(super) const DISPLAY_ENTRIES: usize = (0x3F80_0000 >> 16) + 2;

/// The OETF at every f32 whose low 16 bits are zero.
pub(super) type DisplayTable = [f32; DISPLAY_ENTRIES];

/// The OETF at every f32 whose low 16 bits are zero, from 0 to just past 1.
pub(super) fn display_table() -> &'static DisplayTable {
    static TABLE: OnceLock<Box<DisplayTable>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = Box::new([0.0; DISPLAY_ENTRIES]);
        for (i, entry) in (0u32..).zip(table.iter_mut()) {
            *entry = srgb_encode(f64::from(f32::from_bits(i << 16))) as f32;
        }
        table
    })
}

/// The pass-1 rule for pixels whose four rays met one surface and are not
/// all equal: their display-space jump and twist, for every lane of four ray
/// vectors (in pattern order). Loops over lanes with no branch, inlined into
/// the lane kernel, so they vectorise.
#[inline(always)]
pub(super) fn display_verdicts<V: Vector>(
    rays: &[[V; 4]; 4],
    tolerance: f64,
    scale: f64,
    table: &DisplayTable,
    isa: lanes::Isa,
    view: Transform,
) -> [Refine; MAX_LANES] {
    if view != Transform::Standard {
        return view_verdicts(rays, tolerance, scale, view);
    }
    // The 12 colour values of each lane through the table at once (a
    // gather per vector, where a loop of scalar lookups did not vectorise):
    // linear[(ray * 3 + channel) * N + lane].
    let n = V::N;
    let mut linear = [0.0f32; 12 * MAX_LANES];
    for (k, ray) in rays.iter().enumerate() {
        for c in 0..3 {
            let channel = ray[c].to_array();
            for i in 0..n {
                linear[(k * 3 + c) * n + i] = display_linear(channel[i], scale);
            }
        }
    }
    let mut shown = [0.0f32; 12 * MAX_LANES];
    if lanes::lerp_bits_with(isa, table, &linear[..12 * n], &mut shown[..12 * n]).is_err() {
        // Never: the slices are as long as each other and the table is
        // fixed. Were it refused, refining every pixel is still exact.
        return [Refine::Pixel; MAX_LANES];
    }
    // values[channel][ray][lane]
    let mut values = [[[0.0f32; MAX_LANES]; 4]; 4];
    for (k, ray) in rays.iter().enumerate() {
        for c in 0..3 {
            values[c][k][..n].copy_from_slice(&shown[(k * 3 + c) * n..][..n]);
        }
        let alpha = ray[3].to_array();
        for i in 0..n {
            values[3][k][i] = alpha[i] as f32;
        }
    }
    verdicts_of::<V>(&values, tolerance)
}

/// [`display_verdicts`] under a view that couples the channels: each ray's
/// colour through the view, one lane at a time.
fn view_verdicts<V: Vector>(
    rays: &[[V; 4]; 4],
    tolerance: f64,
    scale: f64,
    view: Transform,
) -> [Refine; MAX_LANES] {
    let mut values = [[[0.0f32; MAX_LANES]; 4]; 4];
    for (k, ray) in rays.iter().enumerate() {
        let [r, g, b, a] = ray.map(|v| v.to_array());
        for i in 0..V::N {
            let shown = view.display([r[i] * scale, g[i] * scale, b[i] * scale]);
            for c in 0..3 {
                values[c][k][i] = shown[c];
            }
            values[3][k][i] = a[i] as f32;
        }
    }
    verdicts_of::<V>(&values, tolerance)
}

/// The verdicts of `values[channel][ray][lane]` from their jump and twist.
#[inline(always)]
fn verdicts_of<V: Vector>(
    values: &[[[f32; MAX_LANES]; 4]; 4],
    tolerance: f64,
) -> [Refine; MAX_LANES] {
    let (mut jump, mut twist) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
    for [v0, v1, v2, v3] in values {
        for i in 0..V::N {
            let (lo, hi) = (
                v0[i].min(v1[i]).min(v2[i].min(v3[i])),
                v0[i].max(v1[i]).max(v2[i].max(v3[i])),
            );
            jump[i] = jump[i].max(hi - lo);
            // Pattern order: (¼,¼), (¾,¼), (¼,¾), (¾,¾).
            twist[i] = twist[i].max((v0[i] + v3[i] - v1[i] - v2[i]).abs());
        }
    }
    let mut verdicts = [Refine::Settled; MAX_LANES];
    for i in 0..V::N {
        verdicts[i] = if f64::from(jump[i]) > 16.0 * tolerance {
            Refine::Neighbourhood
        } else if f64::from(twist[i]) > tolerance {
            Refine::Pixel
        } else {
            Refine::Settled
        };
    }
    verdicts
}

/// The largest display-space change between two linear premultiplied pixels
/// (alpha as it is).
pub(super) fn display_change(
    table: &DisplayTable,
    a: &[f64; 4],
    b: &[f64; 4],
    scale: f64,
    view: Transform,
) -> f64 {
    let colour = if view == Transform::Standard {
        (0..3).fold(0.0f32, |m, c| {
            m.max((display(table, a[c], scale) - display(table, b[c], scale)).abs())
        })
    } else {
        let shown = |p: &[f64; 4]| view.display([p[0] * scale, p[1] * scale, p[2] * scale]);
        let (sa, sb) = (shown(a), shown(b));
        (0..3).fold(0.0f32, |m, c| m.max((sa[c] - sb[c]).abs()))
    };
    f64::from(colour).max((a[3] - b[3]).abs())
}
