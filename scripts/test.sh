#!/usr/bin/env bash
# The test suite: formatting, lints, and every crate's tests (compiled with optimisation, see
# [profile.test] in Cargo.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The tests' scratch files (scenes, recordings, exports) go in one folder of this run's,
# removed when it ends, pass or fail: a run left ~100 MB in /tmp before. Set
# HANDCLAY_KEEP_TEST_FILES=1 to keep it for a look after a failure.
scratch="$(mktemp -d "${TMPDIR:-/tmp}/handclay-tests.XXXXXX")"
if [ -z "${HANDCLAY_KEEP_TEST_FILES:-}" ]; then
    trap 'rm -rf "$scratch"' EXIT
else
    echo "test.sh: scratch files kept in $scratch" >&2
fi
export TMPDIR="$scratch"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
