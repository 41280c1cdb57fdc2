//! Film to file bytes: one codec per module. Encoders know nothing of shapes or lights.

pub mod exr;
pub mod png;
pub mod quantise;

pub use self::exr::encode_exr;
pub use self::png::encode_png;

/// An encoder failed; with a valid film this is a bug or an allocation failure.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The png crate refused the image.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] ::png::EncodingError),
    /// The exr crate refused the image.
    #[error("EXR encoding failed: {0}")]
    Exr(#[from] ::exr::error::Error),
}
