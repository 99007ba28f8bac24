#!/usr/bin/env bash
# Builds the widget for size into target/package/ and prints what its .wasm weighs, raw,
# gzipped (level 9) and Brotli'd (quality 11), at each step, with the sizes of its
# sections: the wasm crate in the `web-small` profile (Cargo.toml), its JS bindings with
# TypeScript types and without the name section, and with --wasm-opt also wasm-opt -Oz
# from npm's binaryen (Debian's wasm-opt 108 breaks wasm-bindgen's externref table; the
# npm build runs in node on one thread, about 8 minutes here). Not part of the tests.
# usage: scripts/package.sh [--wasm-opt]
set -euo pipefail
cd "$(dirname "$0")/.."
: "${CARGO_TARGET_DIR:=$PWD/target}"
export CARGO_TARGET_DIR
out=target/package
cargo build --locked --profile web-small --target wasm32-unknown-unknown -p treesketch-web
built="$CARGO_TARGET_DIR/wasm32-unknown-unknown/web-small/treesketch_web.wasm"
rm -rf "$out" && mkdir -p "$out/pkg"
wasm-bindgen --target web --remove-name-section --remove-producers-section --out-dir "$out/pkg" "$built"
wasm="$out/pkg/treesketch_web_bg.wasm"
sizes() {
  node -e '
    const fs = require("node:fs"), z = require("node:zlib");
    const b = fs.readFileSync(process.argv[1]);
    const mb = (n) => (n / 1e6).toFixed(2) + " MB";
    const gz = z.gzipSync(b, { level: 9 }).length;
    const br = z.brotliCompressSync(b, { params: { [z.constants.BROTLI_PARAM_QUALITY]: 11 } }).length;
    // Its sections: code, data (constants, fonts, bundled documents), names.
    let i = 8;
    const leb = () => { let r = 0, s = 0, x; do { x = b[i++]; r |= (x & 0x7f) << s; s += 7; } while (x & 0x80); return r >>> 0; };
    const parts = {};
    while (i < b.length) {
      const id = b[i++], size = leb(), start = i;
      let name = { 10: "code", 11: "data" }[id] ?? "other";
      if (id === 0) { const n = leb(); name = "custom " + b.subarray(i, i + n).toString(); }
      parts[name] = (parts[name] ?? 0) + size;
      i = start + size;
    }
    const list = Object.entries(parts).filter(([, s]) => s > 1e4).map(([k, s]) => `${k} ${mb(s)}`).join(", ");
    console.log(`${process.argv[2].padEnd(14)} ${mb(b.length).padStart(9)} raw ${mb(gz).padStart(9)} gzip ${mb(br).padStart(9)} brotli   (${list})`);
  ' "$1" "$2"
}
sizes "$built" "cargo"
sizes "$wasm" "wasm-bindgen"
if [ "${1:-}" = --wasm-opt ]; then
  [ -x node_modules/.bin/wasm-opt ] || npm install --no-save --no-audit --no-fund binaryen@132.0.0
  node_modules/.bin/wasm-opt -Oz --all-features "$wasm" -o "$out/pkg/opt.wasm"
  mv "$out/pkg/opt.wasm" "$wasm"
  sizes "$wasm" "wasm-opt -Oz"
fi
cp web/treesketch.js "$out/"
echo "package in $out/"
