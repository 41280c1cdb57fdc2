//! swatch: a colour-accurate material-preview renderer of the simple lighting
//! model, as a library with a thin CLI and HTTP service on top.
//!
//! # Layout
//!
//! ```text
//! main.rs  -> server, config, job         (anyhow only in main.rs and server)
//! server   -> job, scene, config          (the only module that names axum, tokio, http)
//! job      -> scene, render, encode       (scene to file bytes, shared by CLI and server;
//!                                          a PNG streams film rows into its samples)
//! render   -> scene, geometry, film       (camera, lighting model, pixel loop)
//! scene    -> geometry types (glam)       (serde only in scene/json.rs)
//! encode   -> film                        (knows nothing of shapes or lights)
//! geometry, film -> glam, lanes           (pure, sync, no IO, deterministic)
//! lanes    -> nothing                     (N floats at once; run-time SIMD dispatch)
//! ```
//!
//! # Architecture invariants
//!
//! - `geometry`, `render`, `film` and `encode` are pure and synchronous: the same
//!   scene gives the same bytes, whatever the thread count.
//! - Colour is linear Rec.709 everywhere except `encode/png.rs` and the hex
//!   decoding in `scene`, the only two places the sRGB transfer functions appear.
//! - Domain types in `scene` hold validated values only; nothing downstream
//!   re-checks a range.
//! - Request data never causes a panic: the parser refuses, the renderer guards
//!   every division that geometry can make zero.

#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod colour;
pub mod config;
pub mod encode;
pub mod film;
pub mod geometry;
pub mod job;
pub mod lanes;
pub mod render;
pub mod scene;
pub mod server;
