#!/usr/bin/env bash
# The project's test command (README): style gates, then unit, integration
# and interop tests.
#  0. `cargo fmt --check` and `cargo clippy --workspace --all-targets -D
#     warnings` — the code is formatted and lint-free;
#  1. `cargo test --workspace` — maths, readers' error cases, round trips,
#     generator invariants, integration tests through the `art` binary;
#  2. `scripts/interop.sh` — the real outside tools (MuJoCo, PyBullet,
#     yourdfpy, trimesh, Khronos glTF validator) on the example object and one
#     generated ground truth per category, and `art view`'s pages in
#     headless Chromium.
# Set CARGO_TARGET_DIR to reuse a build; ART_INTEROP_DIR to reuse the tools.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
cargo build --locked -p art
bash scripts/interop.sh "$target/debug/art"
