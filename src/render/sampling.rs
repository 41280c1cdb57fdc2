//! The scene's sampling, resolved once per render: the fixed pattern's
//! offsets, or adaptive sampling's settings. The one place the renderer asks
//! which `Samples` a scene has; the row paths take the resolved value (and
//! the fixed pattern is made once, not once per band), so that the tracer
//! knows nothing of adaptive sampling, which builds on it.

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use super::adaptive::{self, Taken};
use super::shading::Real;
use super::tracer::Tracer;
use super::{sample_pattern, Cancelled};
use crate::scene::{Refinement, Samples, Scene};

/// How a render samples its pixels.
#[derive(Clone, Debug)]
pub(super) enum Sampling {
    /// Every pixel the mean of its rays at these offsets.
    Fixed(Vec<[f64; 2]>),
    /// `samples: "auto"` (see `adaptive`).
    Adaptive {
        tolerance: f64,
        max: u32,
        refinement: Refinement,
    },
}

impl Sampling {
    /// The sampling of `scene`.
    pub(super) fn of(scene: &Scene) -> Sampling {
        match scene.samples {
            Samples::Fixed(n) => Sampling::Fixed(sample_pattern(n)),
            Samples::Auto {
                tolerance,
                max,
                refinement,
            } => Sampling::Adaptive {
                tolerance,
                max,
                refinement,
            },
        }
    }
}

/// Rows of beauty pixels and, for adaptive sampling, the pattern each took.
pub(super) type RowsAndPatterns = (Vec<[f64; 4]>, Option<Vec<Taken>>);

/// Rows `rows` of the film, and for adaptive sampling which of their pixels
/// took the full pattern.
pub(super) fn band_rows<T: Real>(
    tracer: &Tracer<T>,
    scene: &Scene,
    sampling: &Sampling,
    rows: Range<usize>,
    cancel: Option<&AtomicBool>,
) -> Result<RowsAndPatterns, Cancelled> {
    match *sampling {
        Sampling::Fixed(ref offsets) => Ok((tracer.run_fixed(scene, rows, offsets, cancel)?, None)),
        Sampling::Adaptive {
            tolerance,
            max,
            refinement,
        } => adaptive::run(tracer, scene, rows, tolerance, max, refinement, cancel)
            .map(|(pixels, taken)| (pixels, Some(taken))),
    }
}
