//! Nothing to build. This script exists so that `[build-dependencies]` can name `syn` with the
//! features the workspace's proc-macros use, which keeps `cargo xtask` and `cargo test
//! --workspace` on one set of compiled dependencies (see the note in `Cargo.toml`).

fn main() {}
