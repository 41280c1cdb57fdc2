//! The HTTP service, spoken to over real sockets on loopback.

mod access;
mod compare;
mod errors;
mod get;
mod helpers;
mod load;
mod metrics;
mod openapi;
mod render;
mod rigs;
mod sheets;
mod shutdown;
mod slow;
use swatch_test_support as support;
