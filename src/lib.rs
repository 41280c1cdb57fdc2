//! swatch: a colour-accurate material-preview renderer of the simple lighting
//! model, as a library with a thin CLI and HTTP service on top.
//!
//! # Layout
//!
//! Arrows are "may import" (`use crate::…`); `tests/architecture.rs` reads
//! this block and fails on any import it does not allow.
//!
//! ```text
//! main.rs  -> server, config, batch, job, scene, encode, render
//!                                 (the binary; anyhow only in main.rs and server)
//! batch    -> job, scene, encode, render
//!                                 (render-many: a library of requests to a
//!                                  directory, resumable and sharded)
//! server   -> job, scene, encode, render, config
//!                                 (the only module that names axum, tokio, http;
//!                                  negotiation decides the answer's Encoding)
//! config   -> scene               (limits and addresses, flags and SWATCH_* env)
//! job      -> scene, render, encode
//!                                 (scene + Encoding to file bytes, for CLI and server;
//!                                  a PNG at fixed sampling streams rows into its
//!                                  samples, adaptive sampling makes a film first)
//! render   -> scene, geometry, film, colour, lanes
//!                                 (camera, the lighting model once as a lane
//!                                  kernel, pixel loops, adaptive sampling)
//! scene    -> geometry, encode, colour
//!                                 (serde only in scene/json.rs; lowers the wire's
//!                                  output fields into encode's option types)
//! encode   -> film, colour, lanes (Format, Encoding, PNG/EXR codecs: nothing of
//!                                  requests, shapes or lights)
//! geometry -> lanes               (presets and their facts, shapes, intersections)
//! film     -> nothing             (premultiplied linear RGBA, f64)
//! colour   -> nothing             (transfer functions: the sRGB OETF and EOTF)
//! lanes    -> nothing             (N floats at once; run-time SIMD dispatch;
//!                                  step-table lookups for the quantiser)
//! ```
//!
//! # Architecture invariants
//!
//! - `geometry`, `render`, `film`, `colour` and `encode` are pure and
//!   synchronous: the same scene gives the same bytes, whatever the thread count.
//! - Colour is linear Rec.709 everywhere except where a transfer function of
//!   `colour` is applied: hex decoding in `scene`, quantisation in `encode`, the
//!   display-space error estimate of adaptive sampling in `render`.
//! - Domain types in `scene` hold validated values only; nothing downstream
//!   re-checks a range.
//! - The answer's format and its settings are one [`encode::Encoding`], decided
//!   once (by `server::negotiate` or the CLI's extension rule) and consumed by
//!   `job` and `encode`.
//! - Request data never causes a panic: the parser refuses, the renderer guards
//!   every division that geometry can make zero.

#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod batch;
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
