#!/usr/bin/env bash
# Interop test: do MuJoCo, PyBullet, yourdfpy, trimesh and the Khronos
# glTF-Validator read art's object folders (object.urdf, object.glb, meshes/)
# the way shared/FORMATS.md says? And do `art view`'s pages work in a real
# browser (Debian's Chromium, driven by playwright-core: scripts/view_test.mjs),
# with joint poses that match MuJoCo's (the viewer-pose check)?
#
# usage: scripts/interop.sh [ART_BIN] [extra interop.py arguments...]
#
#   ART_BIN   the art binary (default: $CARGO_TARGET_DIR/release/art, else
#             target/release/art; falls back to .../debug/art when there is
#             no release build)
#   extra arguments go to scripts/interop.py, e.g. more folders to check:
#             scripts/interop.sh target/release/art --object gt/ --object out/
#
# Environment:
#   ART_INTEROP_DIR   where the tools live (default: <repo>/.interop):
#                     venv/ (Python: mujoco, pybullet, yourdfpy, trimesh, numpy)
#                     node/ (npm: gltf-validator, playwright-core). Made once,
#                     reused after. Chromium: Debian's package (apt-get, once),
#                     or CHROMIUM=PATH.
#   PYTHON            interpreter to build the venv from (default: python3)
#   ART_INTEROP_KEEP  1: keep the temporary folder with the exported example
#
# Exit status: 0 all checks pass; non-zero otherwise (the failing checks are
# listed at the end of the output).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SCRIPTS="$REPO/scripts"
INTEROP_DIR="${ART_INTEROP_DIR:-$REPO/.interop}"
VENV="$INTEROP_DIR/venv"
NODE_PREFIX="$INTEROP_DIR/node"
PYTHON="${PYTHON:-python3}"

# Pinned tool versions (the exact versions this test was written against).
PY_REQUIREMENTS=(mujoco==4.0.1 pybullet==3.2.7 yourdfpy==0.0.60 trimesh==5.2.5 numpy==2.4.6)
PY_CONSTRAINTS="$SCRIPTS/interop_constraints.txt" # their dependencies, pinned too
GLTF_VALIDATOR="gltf-validator@2.0.0-dev.3.10"

log() { printf '[interop] %s\n' "$*" >&2; }
die() { printf '[interop] error: %s\n' "$*" >&2; exit 1; }

# ---- the art binary -------------------------------------------------------
ART="${1:-}"
if [ $# -gt 0 ]; then shift; fi
if [ -z "$ART" ]; then
  target="${CARGO_TARGET_DIR:-$REPO/target}"
  if [ -x "$target/release/art" ]; then
    ART="$target/release/art"
  elif [ -x "$target/debug/art" ]; then
    ART="$target/debug/art"
    log "no release build; using $ART"
  else
    die "no art binary at $target/release/art (build it, or pass its path as the first argument)"
  fi
fi
[ -x "$ART" ] || die "art binary '$ART' is not an executable file"
ART="$(cd "$(dirname "$ART")" && pwd)/$(basename "$ART")"

mkdir -p "$INTEROP_DIR"
INTEROP_DIR="$(cd "$INTEROP_DIR" && pwd)"
VENV="$INTEROP_DIR/venv"
NODE_PREFIX="$INTEROP_DIR/node"

# ---- Python venv (made once; remade when the pins change) ------------------
stamp_text() {
  {
    printf '%s\n' "${PY_REQUIREMENTS[@]}"
    if [ -f "$PY_CONSTRAINTS" ]; then cat "$PY_CONSTRAINTS"; fi
    "$PYTHON" -c 'import sys; print(sys.version)'
  } | cksum | cut -d' ' -f1
}
STAMP="$(stamp_text)"
if [ -f "$VENV/.interop-ok" ] && [ "$(cat "$VENV/.interop-ok")" = "$STAMP" ] && [ -x "$VENV/bin/python" ]; then
  log "reusing Python venv $VENV"
else
  command -v "$PYTHON" >/dev/null || die "no '$PYTHON' to make the venv with (set PYTHON)"
  log "creating Python venv $VENV (first run: downloads ~300 MB, a few minutes)"
  rm -rf "$VENV"
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
  constraint_args=()
  if [ -f "$PY_CONSTRAINTS" ]; then constraint_args=(-c "$PY_CONSTRAINTS"); fi
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --prefer-binary \
    ${constraint_args[@]+"${constraint_args[@]}"} "${PY_REQUIREMENTS[@]}"
  if ! out="$("$VENV/bin/python" -c 'import mujoco, pybullet, yourdfpy, trimesh, numpy, scipy' 2>&1)"; then
    printf '%s\n' "$out" >&2
    die "the new venv cannot import the tools"
  fi
  printf '%s\n' "$STAMP" >"$VENV/.interop-ok"
fi

# ---- npm: gltf-validator, and playwright-core for `art view`'s pages ---------
PLAYWRIGHT="playwright-core@1.64.1"
NPM_PACKAGES=("$GLTF_VALIDATOR" "$PLAYWRIGHT")
want_version="${GLTF_VALIDATOR#gltf-validator@}"
command -v node >/dev/null || die "node is not installed (needed for gltf-validator and the browser test)"
npm_missing=()
for pkg in "${NPM_PACKAGES[@]}"; do
  name="${pkg%@*}"
  have="$(node -e 'try{console.log(require(process.argv[1]).version)}catch(e){}' \
    "$NODE_PREFIX/node_modules/$name/package.json" 2>/dev/null || true)"
  [ "$have" = "${pkg##*@}" ] || npm_missing+=("$pkg")
done
if [ ${#npm_missing[@]} -eq 0 ]; then
  log "reusing ${NPM_PACKAGES[*]} in $NODE_PREFIX"
else
  command -v npm >/dev/null || die "npm is not installed (needed to install ${npm_missing[*]})"
  log "installing ${NPM_PACKAGES[*]} into $NODE_PREFIX (playwright-core without a browser: Debian's chromium is used)"
  mkdir -p "$NODE_PREFIX"
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm install --prefix "$NODE_PREFIX" --no-audit --no-fund --save-exact \
    --loglevel=error "${NPM_PACKAGES[@]}" >&2
fi

# ---- Chromium (Debian's package), for `art view`'s pages --------------------
CHROMIUM="${CHROMIUM:-$(command -v chromium || true)}"
if [ -z "$CHROMIUM" ]; then
  log "installing Debian's chromium (first run only)"
  sudo_=()
  if [ "$(id -u)" != 0 ]; then sudo_=(sudo -n); fi
  "${sudo_[@]}" apt-get install -y -q chromium >&2 \
    || { "${sudo_[@]}" apt-get update -q >&2 && "${sudo_[@]}" apt-get install -y -q chromium >&2; } \
    || die "cannot install chromium (apt-get install chromium; or set CHROMIUM to a Chromium binary)"
  CHROMIUM="$(command -v chromium)"
fi

# ---- the objects to check ---------------------------------------------------
WORK="$(mktemp -d "${TMPDIR:-/tmp}/art-interop.XXXXXX")"
if [ "${ART_INTEROP_KEEP:-0}" = 1 ]; then
  log "keeping $WORK"
else
  trap 'rm -rf "$WORK"' EXIT
fi

log "art: $ART"
"$ART" export-example -o "$WORK/example" >&2 || die "\`art export-example\` failed"

log "versions: $("$VENV/bin/python" -c 'import mujoco, pybullet, yourdfpy, trimesh, numpy, importlib.metadata as m; print(", ".join(f"{p} {m.version(p)}" for p in ("mujoco", "pybullet", "yourdfpy", "trimesh", "numpy")))' 2>/dev/null), gltf-validator $want_version, node $(node --version)"

# One generated ground truth per category (small renders: only gt/ matters here).
objects=(--object "$WORK/example")
for category in laptop dishwasher fridge drawer-cabinet bucket microwave storage oven washing-machine \
  trash-can toilet door sliding-window casement-window faucet control-box static; do
  "$ART" generate --category "$category" --count 1 --seed 0 --views 1 --novel 0 --res 16 --sup-res 16 \
    -o "$WORK/generated" >&2 || die "\`art generate --category $category\` failed"
done
for gt in "$WORK"/generated/*/gt; do
  objects+=(--object "$gt")
done
# Imported assets (`art generate --assets`): the hand-written fixture (nested
# links, mesh scales, origins, a tilted hinge, a package:// path) and two of
# the generated ground truths above, as a folder of assets. Each asset falls
# in one split by its name, so every split is asked for; the source check
# compares each sample's gt/ with yourdfpy's kinematics of its source URDF.
mkdir -p "$WORK/assets"
cp -r "$REPO/crates/art-data/tests/fixtures/assets/nested-cabinet" "$WORK/assets/"
for name in storage door; do
  gt="$(ls -d "$WORK"/generated/${name}_*/gt | head -n 1)"
  mkdir -p "$WORK/assets/$name"
  cp -r "$gt/object.urdf" "$gt/meshes" "$WORK/assets/$name/"
done
for split in train val test; do
  "$ART" generate --assets "$WORK/assets" --split "$split" --views 1 --novel 0 --res 16 --sup-res 16 \
    -o "$WORK/imported" >&2 2>"$WORK/imported-$split.log" \
    || grep -q "no asset of the $split split" "$WORK/imported-$split.log" \
    || { cat "$WORK/imported-$split.log" >&2; die "\`art generate --assets\` ($split) failed"; }
done
imported=("$WORK"/imported/*/gt)
[ "${#imported[@]}" = 3 ] || die "\`art generate --assets\` wrote ${#imported[@]} samples, not 3"
for gt in "${imported[@]}"; do
  objects+=(--object "$gt")
done
# A reconstruction with the bundled weights, from a generated test-split capture.
"$ART" generate --category storage --count 1 --seed 0 --split test --views 4 --novel 0 --res 64 --sup-res 64 \
  -o "$WORK/capture" >&2 || die "\`art generate\` (capture) failed"
"$ART" reconstruct "$(ls -d "$WORK"/capture/*/ | head -n 1)" --mesh-res 32 -o "$WORK/reconstruction" >&2 \
  || die "\`art reconstruct\` failed"
objects+=(--object "$WORK/reconstruction")
# The same capture carried into a random frame (`art repose`), normalised and
# written back in that frame (`--frame capture`): scaled and moved, it must
# still load and move as declared.
"$ART" repose "$WORK/capture" --seed 1 -o "$WORK/capture-moved" >&2 || die "\`art repose\` failed"
"$ART" reconstruct "$(ls -d "$WORK"/capture-moved/*/ | head -n 1)" --mesh-res 32 --frame capture \
  -o "$WORK/reconstruction-capture-frame" >&2 || die "\`art reconstruct --frame capture\` failed"
objects+=(--object "$WORK/reconstruction-capture-frame")
# The demo (the README's first command), at its default mesh resolution: its
# reconstructed URDF must load in MuJoCo and PyBullet too.
"$ART" demo --seed 0 -o "$WORK/demo" >&2 || die "\`art demo\` failed"
objects+=(--object "$WORK/demo/reconstruction")

status=0
"$VENV/bin/python" "$SCRIPTS/interop.py" \
  --art "$ART" \
  --validator-modules "$NODE_PREFIX/node_modules" \
  "${objects[@]}" \
  "$@" || status=$?

# ---- art view: the pages in a real browser ------------------------------------
# The example; a test-split sample's truth through its own capture's cameras;
# the reconstruction beside its truth; the demo's page (default mesh
# resolution: at most 5 MB). ART_VIEW_SCREENSHOT=PATH keeps a picture of the
# demo's page (README: docs/view.png).
view_test() { node "$SCRIPTS/view_test.mjs" --modules "$NODE_PREFIX/node_modules" --chromium "$CHROMIUM" "$@"; }
sample="$(ls -d "$WORK"/capture/*/ | head -n 1)"
view_status=0
"$ART" view "$WORK/example" -o "$WORK/view-example.html" >&2 || die "\`art view\` failed"
"$ART" view "${sample}gt" -o "$WORK/view-gt.html" >&2 || die "\`art view\` (gt) failed"
"$ART" view "$WORK/reconstruction" --compare "${sample}gt" --capture "$sample" -o "$WORK/view-recon.html" >&2 \
  || die "\`art view --compare\` failed"
[ -f "$WORK/demo/view.html" ] || die "\`art demo\` wrote no view.html"
view_test "$WORK/view-example.html" || view_status=1
view_test --cameras "$sample" "$WORK/view-gt.html" || view_status=1
view_test "$WORK/view-recon.html" || view_status=1
view_test --max-bytes 5000000 --screenshot "${ART_VIEW_SCREENSHOT:-$WORK/view.png}" "$WORK/demo/view.html" || view_status=1
if [ "$view_status" != 0 ]; then
  log "art view: browser checks FAILED"
  status=1
else
  log "art view: browser checks passed"
fi
exit "$status"
