#!/usr/bin/env bash
# Times the same core workloads natively and as wasm (wasm32-wasip1 under node's WASI)
# and prints the medians and the wasm/native ratio of each, and whether each workload's
# output is the same bytes on both; fails if one is not. The timings are not part of the
# tests (they belong in benchmarks). Usage: scripts/bench-wasm.sh [--outputs]
#   --outputs: each workload once, untimed: only the same-bytes comparison (the test
#   script runs this).
set -euo pipefail
cd "$(dirname "$0")/.."
: "${CARGO_TARGET_DIR:=$PWD/target}"
export CARGO_TARGET_DIR
rustup target list --installed | grep -qx wasm32-wasip1 || rustup target add wasm32-wasip1
cargo build --locked --release -p treesketch-bench
cargo build --locked --release -p treesketch-bench --target wasm32-wasip1
mode=("$@")
native=$("$CARGO_TARGET_DIR/release/treesketch-bench" "${mode[@]}")
# --single-threaded: node 20 crashed (SIGSEGV) in a background thread at the end of 3 runs
# in 4 once the workloads grew to a 600k-triangle tree; on the main thread alone it does not.
wasm=$(node --no-warnings --single-threaded scripts/run-wasi.mjs "$CARGO_TARGET_DIR/wasm32-wasip1/release/treesketch-bench.wasm" "${mode[@]}")
node -e '
const [n, w] = [JSON.parse(process.argv[1]), JSON.parse(process.argv[2])];
const timed = process.argv[3] !== "--outputs";
console.log("workload".padEnd(26), timed ? `${"native ms".padStart(10)} ${"wasm ms".padStart(10)} ${"wasm/native".padStart(12)}` : "", "  same output");
let differ = 0, compared = 0;
for (const k of Object.keys(n)) if (k !== "target") {
  if (!(k in w)) { console.error(`${k}: missing from the wasm run`); process.exit(1); }
  const same = n[k].hash === undefined ? "" : n[k].hash === w[k].hash ? "  yes" : "  NO";
  if (n[k].hash !== undefined) compared++;
  if (same === "  NO") differ++;
  const times = `${n[k].ms.toFixed(3).padStart(10)} ${w[k].ms.toFixed(3).padStart(10)} ${(w[k].ms / n[k].ms).toFixed(2).padStart(12)}`;
  console.log(k.padEnd(26), timed ? times : "", same);
}
if (compared === 0) { console.error("no workload output was compared"); process.exit(1); }
if (differ) { console.error(`${differ} of ${compared} workloads gave different bytes on native and wasm`); process.exit(1); }
console.log(`${compared} workloads gave the same bytes on native and wasm`);
' "$native" "$wasm" "${mode[@]}"
