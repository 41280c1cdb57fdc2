//! swatch: a colour-accurate material-preview renderer of the simple lighting
//! model, as a library with a thin CLI and HTTP service on top.
//!
//! # Layout
//!
//! Arrows are "may import" (`use crate::…`, or `super::` paths that leave
//! the module); `tests/it/architecture.rs` reads this block and fails on
//! any import it does not allow. No module re-exports another's items
//! (`pub use crate::other::…`), so an import names the module it reaches.
//!
//! ```text
//! main.rs  -> server, config, batch, job, scene, encode
//!                                 (the binary: flags, exit codes, the CLI's
//!                                  extension rule for the format)
//! batch    -> job, scene, encode  (render-many: a library of requests to a
//!                                  directory, resumable and sharded)
//! server   -> job, scene, encode, config
//!                                 (HTTP: routes, negotiation of the answer's
//!                                  Encoding, limits, metrics, the async runtime)
//! config   -> scene               (limits and addresses, flags and SWATCH_* env)
//! job      -> scene, render, encode, film, colour
//!                                 (scene + Encoding to file bytes, for CLI and
//!                                  server: their one door to the renderer; a PNG
//!                                  streams rows into its samples, an EXR and an
//!                                  adaptive PNG render by bands; turntables'
//!                                  frames, contact sheets' cells; comparisons
//!                                  of two previews' codes in Delta E)
//! render   -> scene, geometry, film, colour, lanes
//!                                 (camera, the lighting model once as a lane
//!                                  kernel, the row schedule, adaptive sampling)
//! scene    -> geometry, encode, colour
//!                                 (the request's wire form and its lowering into
//!                                  validated domain types; the cache key)
//! encode   -> film, colour, lanes (Format, Encoding, PNG/EXR codecs: nothing of
//!                                  requests, shapes or lights)
//! geometry -> lanes               (presets and their facts, shapes, intersections)
//! film     -> nothing             (premultiplied linear RGBA, f64)
//! colour   -> lanes               (transfer functions, primaries and matrices,
//!                                  the CIE observer and black bodies, the
//!                                  display views; ACES 2.0 and PBR Neutral
//!                                  also on lanes; CIEDE2000 and Delta E ITP)
//! lanes    -> nothing             (N floats at once, one file per instruction
//!                                  set, run-time dispatch; step-table lookups
//!                                  for the quantiser; elementary functions on
//!                                  lanes; the float-error helpers)
//! test_rng -> nothing             (test builds only: the unit tests' one random
//!                                  generator, which every module's tests may use)
//! ```
//!
//! # External crates
//!
//! Where each crate with a narrow job may be named (a module, or a path under
//! `src/`); the architecture test holds every file to it.
//!
//! ```text
//! anyhow                         -> main.rs, server
//! indicatif                      -> main.rs
//! axum, tokio, hyper_util, http_body_util, tracing_subscriber, prometheus_client
//!                                -> server
//! tower_http                     -> server
//! hmac, subtle, base64           -> server/access.rs
//! serde, serde_path_to_error     -> scene/wire, server/error.rs
//! json_patch                     -> scene/wire/sheet.rs
//! schemars                       -> scene/wire, server
//! clap                           -> main.rs, config
//! exr, png, fdeflate, miniz_oxide, half, crc32fast
//!                                -> encode
//! palette                        -> colour
//! sha2                           -> job, batch, server/access.rs
//! ```
//!
//! # Architecture invariants
//!
//! - `geometry`, `render`, `film`, `colour` and `encode` are pure and
//!   synchronous: the same scene gives the same bytes, whatever the thread count.
//! - Colour is linear Rec.709 until `encode` converts it, once, into the
//!   answer's space (P3, Rec.2020, ACES AP1); a transfer function of `colour`
//!   is applied only in hex decoding (`scene`), quantisation (`encode`),
//!   adaptive sampling's display-space error estimate (`render`) and the
//!   decoding of compared codes (`job::compare`).
//! - Domain types in `scene` hold validated values only; nothing downstream
//!   re-checks a range.
//! - The answer's format and its settings are one [`encode::Encoding`], decided
//!   once (by `server::negotiate` or the CLI's extension rule, both falling
//!   back on [`encode::Space::first_format`]) and consumed by `job` and `encode`.
//! - Request data never causes a panic: the parser refuses, the renderer guards
//!   every division that geometry can make zero.
//! - No file reaches, directly or through others, a file that imports it; no
//!   file is over 600 code lines (an ACES 2.0 room 400), no function over 80
//!   (`tests/it/layout.rs`, which also refuses `#[path]` and lane `min`,
//!   `max` and `abs` outside `lanes`). Tables generated from searches are
//!   written by `cargo run -p bake` and checked by tests, never by a test
//!   that writes into `src/`.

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
#[cfg(test)]
mod test_rng;
