#!/usr/bin/env bash
# The project's test command (README): unit, integration and interop tests.
#  1. `cargo test --workspace` — maths, readers' error cases, round trips,
#     generator invariants, integration tests through the `art` binary;
#  2. `scripts/interop.sh` — the real outside tools (MuJoCo, PyBullet,
#     yourdfpy, trimesh, Khronos glTF validator) on the example object and one
#     generated ground truth per category.
# Set CARGO_TARGET_DIR to reuse a build; ART_INTEROP_DIR to reuse the tools.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo test --workspace --locked
cargo build --locked -p art
bash scripts/interop.sh "$target/debug/art"
