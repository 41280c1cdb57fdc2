//! Film to file bytes: one codec per module, and the resolved output they
//! encode ([`Encoding`]). Encoders know nothing of requests, shapes or lights.

pub mod exr;
pub mod png;
pub mod quantise;

pub use self::exr::{
    encode_exr, encode_exr_layers, Compression, ExrOptions, ExrSpace, Layers, Precision,
};
pub use self::png::{encode_png, Bits, PngOptions, PngSpace};

use crate::film::Film;

/// An encoder failed; with a valid film this is a bug or an allocation failure.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The png crate refused the image.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] ::png::EncodingError),
    /// The exr crate refused the image.
    #[error("EXR encoding failed: {0}")]
    Exr(#[from] ::exr::error::Error),
    /// Rows were handed to a streaming EXR or PNG writer out of shape or
    /// order (a bug).
    #[error("rows out of order: {0}")]
    Rows(&'static str),
}

/// Encodes `film` as `encoding` says.
pub fn encode(film: &Film, encoding: &Encoding) -> Result<Vec<u8>, EncodeError> {
    match encoding {
        Encoding::Png(png) => encode_png(film, png),
        Encoding::Exr(exr) => encode_exr(film, exr),
    }
}

/// A file format of the answer. The one table of names, media types and file
/// extensions: negotiation, the CLI and the job all read it here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// sRGB-encoded PNG, straight alpha.
    Png,
    /// Scene-linear OpenEXR, premultiplied alpha.
    Exr,
}

impl Format {
    /// Every format; the first is the default when nothing decides.
    pub const ALL: [Format; 2] = [Format::Png, Format::Exr];

    /// The request's name for it (`output.format`), also its file extension.
    pub fn name(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Exr => "exr",
        }
    }

    /// Its media type.
    pub fn media_type(self) -> &'static str {
        match self {
            Format::Png => "image/png",
            Format::Exr => "image/x-exr",
        }
    }

    /// The format a file extension names (case-insensitive), if any.
    pub fn from_extension(extension: &str) -> Option<Format> {
        Format::ALL
            .into_iter()
            .find(|f| extension.eq_ignore_ascii_case(f.name()))
    }
}

/// The colour space a request asks its answer in (`output.space`, contract
/// 6.4). Each exists for the formats its table row gives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Space {
    /// sRGB PNG, linear Rec.709 EXR (the default: section 5 unchanged).
    #[default]
    Srgb,
    /// Display P3 PNG, linear P3-D65 EXR.
    DisplayP3,
    /// Linear Rec.2020 EXR only.
    Rec2020,
    /// Linear ACES AP1 EXR only.
    Acescg,
    /// HDR PQ PNG only (16 bits).
    Rec2100Pq,
}

impl Space {
    /// Every space, in the contract's order.
    pub const ALL: [Space; 5] = [
        Space::Srgb,
        Space::DisplayP3,
        Space::Rec2020,
        Space::Acescg,
        Space::Rec2100Pq,
    ];

    /// The request's name for it.
    pub fn name(self) -> &'static str {
        match self {
            Space::Srgb => "srgb",
            Space::DisplayP3 => "display-p3",
            Space::Rec2020 => "rec2020",
            Space::Acescg => "acescg",
            Space::Rec2100Pq => "rec2100-pq",
        }
    }

    /// Its PNG encoding, where it has one.
    pub fn png(self) -> Option<PngSpace> {
        match self {
            Space::Srgb => Some(PngSpace::Srgb),
            Space::DisplayP3 => Some(PngSpace::DisplayP3),
            Space::Rec2100Pq => Some(PngSpace::Rec2100Pq),
            Space::Rec2020 | Space::Acescg => None,
        }
    }

    /// Its EXR encoding, where it has one.
    pub fn exr(self) -> Option<ExrSpace> {
        match self {
            Space::Srgb => Some(ExrSpace::Rec709),
            Space::DisplayP3 => Some(ExrSpace::DisplayP3),
            Space::Rec2020 => Some(ExrSpace::Rec2020),
            Space::Acescg => Some(ExrSpace::Acescg),
            Space::Rec2100Pq => None,
        }
    }

    /// Whether the space exists in `format`.
    pub fn has(self, format: Format) -> bool {
        match format {
            Format::Png => self.png().is_some(),
            Format::Exr => self.exr().is_some(),
        }
    }

    /// The first of [`Format::ALL`] the space exists in: the answer's format
    /// when nothing else decides (no `output.format`, no `Accept`, no file
    /// extension), and the one an error names as the space's.
    pub fn first_format(self) -> Format {
        Format::ALL
            .into_iter()
            .find(|&f| self.has(f))
            .unwrap_or(Format::Png)
    }
}

/// The resolved output: one format and exactly its settings. Decided once,
/// by the service's negotiation or the CLI's extension rule, and consumed here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Encoding {
    /// A PNG in one of the PNG spaces (sRGB, Display P3, Rec.2100 PQ).
    Png(PngOptions),
    /// A scene-linear EXR.
    Exr(ExrOptions),
}

impl Encoding {
    /// Its file format.
    pub fn format(&self) -> Format {
        match self {
            Encoding::Png(_) => Format::Png,
            Encoding::Exr(_) => Format::Exr,
        }
    }

    /// Its media type.
    pub fn media_type(&self) -> &'static str {
        self.format().media_type()
    }

    /// The stops by which the answer scales linear values before its display
    /// transform: the PNG's exposure; 0 for an EXR, which is written unscaled.
    pub fn display_exposure(&self) -> f64 {
        match self {
            Encoding::Png(png) => png.exposure,
            Encoding::Exr(_) => 0.0,
        }
    }

    /// The view after that exposure: the PNG's, none for an EXR (which stays
    /// scene-linear).
    pub fn display_view(&self) -> crate::colour::view::Transform {
        match self {
            Encoding::Png(png) => png.view_transform(),
            Encoding::Exr(_) => crate::colour::view::Transform::Standard,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions_name_formats_case_insensitively() {
        assert_eq!(Format::from_extension("PNG"), Some(Format::Png));
        assert_eq!(Format::from_extension("exr"), Some(Format::Exr));
        assert_eq!(Format::from_extension("tiff"), None);
    }
}
