#!/usr/bin/env bash
# Runs the fuzz targets (fuzz/, cargo-fuzz on nightly Rust) for SECONDS each (default 60):
#   document  document parse and build (within a 64 MB budget)
#   lsystem   L-system parse, derive and interpret
#   scan      point-cloud read, placement, automatic trace and finish
#   share     share-link read (base64url, inflate, parse) and its round trip
# Each starts from its kept corpus (fuzz/corpus/TARGET, read only); what it finds new
# goes to target/fuzz-corpus/TARGET. A crash, a panic, a leak or an input that takes
# over 10 s fails the run, its input saved under fuzz/artifacts/TARGET.
#   usage: scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
: "${CARGO_TARGET_DIR:=$HOME/.cache/treesketch/target}"
export CARGO_TARGET_DIR
mkdir -p target
for target in document lsystem scan share; do
  scratch="$PWD/target/fuzz-corpus/$target"
  log="$PWD/target/fuzz-$target.log"
  mkdir -p "$scratch"
  echo "-- fuzz $target for ${seconds} s (log: target/fuzz-$target.log)"
  if (cd fuzz && cargo +nightly fuzz run "$target" "$scratch" "corpus/$target" -- \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1) >"$log" 2>&1; then
    grep -E '^(stat::number_of_executed_units|stat::peak_rss_mb|Done [0-9]+ runs)' "$log" || true
  else
    tail -n 60 "$log"
    echo "fuzz $target failed"
    exit 1
  fi
done
