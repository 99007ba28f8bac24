#!/usr/bin/env bash
# Builds the web app into dist/: the wasm crate in the `web` profile, its JS bindings
# (wasm-bindgen --target web), an optimised .wasm (wasm-opt, when binaryen is present),
# the page and the example documents.
set -euo pipefail
cd "$(dirname "$0")/.."
: "${CARGO_TARGET_DIR:=$PWD/target}"
export CARGO_TARGET_DIR

# The `web` profile (Cargo.toml): release with fat LTO, one codegen unit and no
# unwinding, 8.5 MB where release gives 9.1 (the function names kept, for the stack of a
# panic; without them 7.5 MB).
cargo build --locked --profile web --target wasm32-unknown-unknown -p treesketch-web
rm -rf dist && mkdir -p dist/pkg
wasm-bindgen --target web --no-typescript --out-dir dist/pkg \
  "$CARGO_TARGET_DIR/wasm32-unknown-unknown/web/treesketch_web.wasm"
# Debian's binaryen (wasm-opt 108) mangles wasm-bindgen's externref table, so the
# optimiser only runs when asked for: TREESKETCH_WASM_OPT=1 with a newer wasm-opt.
if command -v wasm-opt >/dev/null && [ "${TREESKETCH_WASM_OPT:-0}" = 1 ]; then
  wasm-opt -O2 --all-features dist/pkg/treesketch_web_bg.wasm -o dist/pkg/treesketch_web_bg.opt.wasm
  mv dist/pkg/treesketch_web_bg.opt.wasm dist/pkg/treesketch_web_bg.wasm
fi
cp web/index.html web/main.js web/treesketch.js web/demo.html web/demo.css web/demo.js dist/
cp -r static/examples dist/examples
echo "built dist/ ($(du -h dist/pkg/treesketch_web_bg.wasm | cut -f1) wasm)"
