//! The integration tests, one binary (ripgrep's `tests/tests.rs` is the
//! model): each file a module, `support` (the crate `tests/support`) their
//! shared helpers. The service's tests are a binary of their own
//! (`tests/api`): they time slow clients, deadlines and load shedding, so
//! they run in a process that does not share the cores with these
//! render-heavy tests.

use swatch_test_support as support;

mod adaptive;
mod architecture;
mod boundaries;
mod bytes;
mod cli;
mod compare;
mod defaults;
mod docs;
mod layout;
mod memory;
mod reference;
mod render_many;
mod rigs;
mod scenes;
mod schema;
mod shadows;
mod sheets;
mod stability;
mod turntables;
mod views;
