#!/usr/bin/env bash
# Runs every test treesketch has, as CI does. Installs what is missing first.
#   fmt, clippy (native and wasm32, -D warnings), rustdoc (-D warnings)
#   cargo tests: core units and properties, CLI bad-input cases, golden render (lavapipe)
#   the hostile corpus (tests/hostile/) through the release command line
#   the fuzz targets (fuzz/, cargo-fuzz), 60 s each from their kept corpus
#   the core's workloads natively and as wasm32-wasip1 under node: the same output bytes
#   Khronos glTF validator over every .glb the tests exported, then three.js's GLTFLoader
#   and Blender's and Godot's glTF importers (headless) on each of them
#   leaf coverage of the crown outline, the examples and sketches against EZ-Tree's presets
#   wasm-bindgen tests in headless Chromium, on WebGPU and on WebGL2
#   end-to-end: the built app served, driven with real pointer events (playwright-core);
#   a page killed while it builds reopens the drawing in safe mode; the hostile corpus
#   through the wasm API; pen strokes (pressure kept, a firmer stroke a thicker branch)
set -euo pipefail
cd "$(dirname "$0")/.."
REPO="$PWD"
./scripts/setup.sh

# A target directory outside the clone is reused between runs on the same machine.
: "${CARGO_TARGET_DIR:=$HOME/.cache/treesketch/target}"
export CARGO_TARGET_DIR
mkdir -p "$CARGO_TARGET_DIR"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
chmod 700 "$XDG_RUNTIME_DIR"
step() { printf '\n== %s\n' "$*"; }

step "format"
cargo fmt --all -- --check

step "clippy (native)"
cargo clippy --locked --workspace --all-targets -- -D warnings
step "clippy (wasm32)"
cargo clippy --locked --workspace --lib --target wasm32-unknown-unknown -- -D warnings
cargo clippy --locked -p treesketch-web --tests --target wasm32-unknown-unknown -- -D warnings

step "rustdoc"
RUSTDOCFLAGS="-D warnings" cargo doc --locked --workspace --no-deps
RUSTDOCFLAGS="-D warnings" cargo doc --locked -p treesketch-web --no-deps --target wasm32-unknown-unknown

step "cargo tests (native; the golden render runs on lavapipe)"
GLB_OUT="$REPO/target/test-glb"
rm -rf "$GLB_OUT" && mkdir -p "$GLB_OUT"
TREESKETCH_GLB_OUT="$GLB_OUT" cargo test --locked --workspace

step "the hostile corpus through the command line (release: refusals within 1 s, peak memory within 512 MB)"
cargo test --locked --release -p treesketch-cli --test hostile -- --nocapture

step "the same bytes natively and as wasm (each core workload once, wasm32-wasip1 under node)"
./scripts/bench-wasm.sh --outputs

step "glTF validator on every exported .glb"
node tests/validate-gltf.mjs --expect tests/exported-glb.txt "$GLB_OUT"

step "three.js GLTFLoader imports every exported .glb"
node tests/import-three.mjs "$GLB_OUT"

step "Blender's glTF importer (headless) imports every exported .glb"
blender -b --factory-startup --python-exit-code 1 --python tests/import-blender.py -- "$GLB_OUT" \
  2>&1 | grep -E '^(ok|FAIL|skip|     |import-blender)'

step "Godot's glTF importer (headless) imports every exported .glb"
tests/import-godot.sh "$GLB_OUT"

step "the crown against EZ-Tree's presets: leaf coverage of the crown outline"
cargo build --locked --release -p treesketch-cli
node --test tests/compare/
TREESKETCH_BIN="$CARGO_TARGET_DIR/release/treesketch" node tests/compare/check.mjs

step "fuzz: document parse and build, L-system parse, derive and interpret, scan read and trace, share-link read (60 s each, nightly)"
./scripts/fuzz.sh 60

step "build the web app"
./scripts/build-web.sh

step "wasm tests in headless Chromium"
export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner
export WASM_BINDGEN_TEST_TIMEOUT=120
for backend in WebGPU WebGL2; do
  lower=$(echo "$backend" | tr '[:upper:]' '[:lower:]')
  echo "-- $backend"
  WASM_BINDGEN_TEST_WEBDRIVER_JSON="$REPO/tests/webdriver/$lower.json" TREESKETCH_EXPECT_BACKEND="$backend" \
    cargo test --locked --release -p treesketch-web --target wasm32-unknown-unknown --test browser
done

step "end to end in headless Chromium (screenshots in target/e2e/)"
node --test --test-reporter=spec tests/e2e/

echo
echo "all tests passed"
