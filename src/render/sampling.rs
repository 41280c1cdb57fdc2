//! A band's rows at the scene's sampling: the fixed pattern, or adaptive
//! sampling's two passes. The one place the renderer's band paths ask which
//! (`render_rows_into` streams fixed rows on a path of its own), so that the
//! tracer knows nothing of adaptive sampling, which builds on it.

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use super::adaptive::{self, Taken};
use super::shading::Real;
use super::tracer::Tracer;
use super::{sample_pattern, Cancelled};
use crate::scene::{Samples, Scene};

/// Rows of beauty pixels and, for adaptive sampling, the pattern each took.
pub(super) type RowsAndPatterns = (Vec<[f64; 4]>, Option<Vec<Taken>>);

/// Rows `rows` of the film, and for adaptive sampling which of their pixels
/// took the full pattern.
pub(super) fn band_rows<T: Real>(
    tracer: &Tracer<T>,
    scene: &Scene,
    rows: Range<usize>,
    cancel: Option<&AtomicBool>,
) -> Result<RowsAndPatterns, Cancelled> {
    match scene.samples {
        Samples::Fixed(n) => Ok((
            tracer.run_fixed(scene, rows, &sample_pattern(n), cancel)?,
            None,
        )),
        Samples::Auto {
            tolerance,
            max,
            refinement,
        } => adaptive::run(tracer, scene, rows, tolerance, max, refinement, cancel)
            .map(|(pixels, taken)| (pixels, Some(taken))),
    }
}
