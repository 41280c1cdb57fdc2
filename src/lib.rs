//! swatch: a colour-accurate material-preview renderer of the simple lighting model.
pub mod encode;
pub mod film;
pub mod geometry;
pub mod render;
pub mod scene;
