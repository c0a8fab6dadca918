#!/usr/bin/env bash
# Installs what the build and the tests need on a fresh machine: libclang-dev (bindgen, for
# iceoryx2 and v4l), a C toolchain, and .venv-tests (Python's mcap, websockets, pymeshlab and trimesh: the tests'
# independent readers). Safe to run again: it installs only what is missing.
set -euo pipefail

need=()
command -v cc >/dev/null 2>&1 || need+=(build-essential)
dpkg -s libclang-dev >/dev/null 2>&1 || need+=(libclang-dev)
if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing ${need[*]}" >&2
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
# The tests' independent readers: Python's mcap (with its protobuf decoder) and websockets.
command -v python3 >/dev/null 2>&1 || need+=(python3)
if [ ${#need[@]} -eq 0 ] && ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
    need+=(python3-venv)
fi
if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing ${need[*]}" >&2
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
    need=()
fi
here="$(cd "$(dirname "$0")/.." && pwd)"
if ! "$here/.venv-tests/bin/python" -c 'import mcap, mcap_protobuf, websockets, lz4, zstandard, pymeshlab, trimesh' >/dev/null 2>&1; then
    echo "setup: creating .venv-tests (mcap, mcap-protobuf-support, websockets, pymeshlab, trimesh)" >&2
    python3 -m venv "$here/.venv-tests"
    "$here/.venv-tests/bin/pip" install -q "mcap==1.6.0" "mcap-protobuf-support==0.6.0" \
        "websockets==17.4" "lz4" "zstandard" "pymeshlab==2025.7.post1" "trimesh==5.2.5"
fi
if ! command -v cargo >/dev/null 2>&1; then
    echo "setup: cargo not found; install a Rust toolchain (rustup) first" >&2
    exit 1
fi
