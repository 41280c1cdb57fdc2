//! The rendered image: the only type the renderer and the encoders share.

/// Linear Rec.709 RGBA, premultiplied by coverage, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels; every value is finite and >= 0, alpha is in [0, 1].
    pub pixels: Vec<[f32; 4]>,
}

impl Film {
    /// A film of the given size filled with `value`.
    pub fn filled(width: u32, height: u32, value: [f32; 4]) -> Film {
        Film {
            width,
            height,
            pixels: vec![value; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y` (row 0 at the top).
    pub fn pixel(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }
}
