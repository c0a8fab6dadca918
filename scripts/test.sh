#!/usr/bin/env bash
# The test suite: formatting, lints, and every crate's tests (compiled with optimisation, see
# [profile.test] in Cargo.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
