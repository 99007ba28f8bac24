#!/usr/bin/env bash
# Installs what treesketch needs on a Debian machine, skipping whatever is present:
# Debian chromium + chromedriver (browser tests), binaryen, Mesa's lavapipe Vulkan
# driver (native offscreen rendering), Blender with NumPy and Godot 3's headless
# godot3-server (their glTF importers check the exports), the wasm32 Rust target,
# wasm-bindgen-cli 0.2.130 (must match the wasm-bindgen crate), nightly Rust and
# cargo-fuzz 0.13.2 (the fuzz targets), and the npm packages from package-lock.json.
# Idempotent; quick when everything is there.
set -euo pipefail
cd "$(dirname "$0")/.."

WASM_BINDGEN_VERSION=0.2.130
CARGO_FUZZ_VERSION=0.13.2
APT_PACKAGES=(chromium chromium-driver binaryen mesa-vulkan-drivers libvulkan1 blender python3-numpy godot3-server)

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
  echo "setup: adding the wasm32-unknown-unknown target"
  rustup target add wasm32-unknown-unknown
fi
rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy rustfmt

if [ "$(wasm-bindgen --version 2>/dev/null)" != "wasm-bindgen $WASM_BINDGEN_VERSION" ]; then
  echo "setup: installing wasm-bindgen-cli $WASM_BINDGEN_VERSION (takes a few minutes)"
  # Not --locked: its lockfile names a crate version the registry mirror lacks.
  cargo install -q wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION" --force
fi

# The fuzz targets (scripts/fuzz.sh) build with cargo-fuzz on nightly Rust.
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "setup: installing the nightly toolchain (for the fuzz targets)"
  rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "setup: installing cargo-fuzz (takes a few minutes)"
  cargo install -q cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked
fi

if [ ! -f node_modules/.package-lock.json ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  echo "setup: installing npm packages from package-lock.json"
  npm ci --no-audit --no-fund --silent
fi
