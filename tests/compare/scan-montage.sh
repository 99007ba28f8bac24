#!/usr/bin/env bash
# Scans beside the trees traced from them: the core's sample tree scanned from one and
# from three positions (crate/core/examples/synthetic_scan.rs), and any scan files given
# as arguments (.xyz or .ply, z up), each traced with `treesketch trace --auto` bare and
# finished (twigs and leaves), rendered by montage.py (Blender, Cycles on the CPU) into
# target/compare/scan-montage.png and .jpg: per row the cloud (depth-coloured), the
# traced branches, the finished tree. Each trace's stats line goes to
# target/compare/scan/NAME.json.
#   usage: tests/compare/scan-montage.sh [SCAN.xyz|SCAN.ply ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
: "${CARGO_TARGET_DIR:=$HOME/.cache/treesketch/target}"
export CARGO_TARGET_DIR
if ! command -v blender >/dev/null; then
  echo "scan-montage: blender is not installed; run ./scripts/setup.sh" >&2
  exit 1
fi
cargo build --locked --release -q -p treesketch-cli --example synthetic_scan -p treesketch-core
bin="$CARGO_TARGET_DIR/release/treesketch"
synth="$CARGO_TARGET_DIR/release/examples/synthetic_scan"
out=target/compare/scan
rm -rf "$out" && mkdir -p "$out"
files=()
trace() { # NAME SCAN UP
  "$bin" trace "$2" --auto --up "$3" --no-twigs --fit -o "$out/$1-traced.glb" > "$out/$1-traced.json"
  "$bin" trace "$2" --auto --up "$3" --fit -o "$out/$1-finished.glb" > "$out/$1.json"
  files+=("$2" "$out/$1-traced.glb" "$out/$1-finished.glb")
}
"$synth" "$out/1-scanner.ply" 1
"$synth" "$out/3-scanners.ply" 3
trace 1-scanner "$out/1-scanner.ply" y
trace 3-scanners "$out/3-scanners.ply" y
for f in "$@"; do
  # Copied next to the others: montage.py starts a row where the folder changes.
  cp "$f" "$out/"
  name=$(basename "${f%.*}")
  trace "$name" "$out/$(basename "$f")" z
done
blender -b --factory-startup --python-exit-code 1 --python tests/compare/montage.py -- \
  --samples 16 --columns 3 --tile 300x380 target/compare/scan-montage.png "${files[@]}" \
  | grep --line-buffered '^montage:' || { echo "scan-montage: Blender failed" >&2; exit 1; }
blender -b --factory-startup --python-exit-code 1 --python-expr '
import bpy
im = bpy.data.images.load("target/compare/scan-montage.png")
s = bpy.context.scene
s.render.image_settings.file_format = "JPEG"
s.render.image_settings.quality = 85
im.save_render("target/compare/scan-montage.jpg", scene=s)
' >/dev/null && echo "scan-montage: wrote target/compare/scan-montage.jpg"
