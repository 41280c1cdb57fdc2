//! The rendered image: the only type the renderer and the encoders share.
//!
//! Values are f64, as the model computed them: the f32 (or f16) rounding of the
//! EXR and the quantisation of the PNG then each happen once, from the exact mean,
//! so a coverage of exactly 0.9 quantises as 0.9 and not as f32's 0.8999999762.

/// Linear Rec.709 RGBA, premultiplied by coverage, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels; every value is finite, >= 0 and at most f32::MAX;
    /// alpha is in [0, 1].
    pub pixels: Vec<[f64; 4]>,
}

impl Film {
    /// A film of the given size filled with `value`.
    pub fn filled(width: u32, height: u32, value: [f64; 4]) -> Film {
        Film {
            width,
            height,
            pixels: vec![value; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y` (row 0 at the top).
    pub fn pixel(&self, x: u32, y: u32) -> [f64; 4] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }
}

/// One pixel of the AOV layers (contract 6.3), linear, in the scene's
/// Rec.709 primaries: plain means over the pixel's samples (a sample that hits
/// nothing adds 0), except `depth`, the mean over the samples that hit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LayerPixel {
    /// `ka Ia`.
    pub ambient: [f64; 3],
    /// The lights' diffuse terms, attenuated and shadowed.
    pub diffuse: [f64; 3],
    /// The lights' specular terms, attenuated and shadowed.
    pub specular: [f64; 3],
    /// The unit world-space shading normal.
    pub normal: [f64; 3],
    /// `(P - eye) . forward`, world units; `+inf` where no sample hit.
    pub depth: f64,
}

/// The AOV layers of a film, row-major, top row first, the film's size.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerFilm {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels; every value finite except a missed `depth`.
    pub pixels: Vec<LayerPixel>,
}
