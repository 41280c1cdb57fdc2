//! swatch: a colour-accurate material-preview renderer of the simple lighting model.
pub mod geometry;
pub mod scene;
