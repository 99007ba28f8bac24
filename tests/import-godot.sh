#!/usr/bin/env bash
# Imports every .glb of a directory with Godot 3's own glTF importer (Debian's headless
# godot3-server, which includes the editor) and checks the imported scenes with
# tests/import-godot.gd. First, two broken copies of the first file that requires no
# extension (cut short; the material "bark" renamed) must fail the same check.
# usage: tests/import-godot.sh DIR
# Exits non-zero if a file fails, if every file was skipped, if a broken copy passes, or
# if the import gets stuck.
#
# Godot 3.2's `--editor --quit` imports every asset and then never exits. So the editor
# runs in the background until each file's import is complete, which is when its .md5
# record is written (the last of the three files EditorFileSystem writes per import),
# and is then stopped. A deadline turns a stuck import into a failure with the log.
set -euo pipefail
src="$(cd "$1" && pwd)"
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
editor=""
cleanup() {
  [ -z "$editor" ] || kill "$editor" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
export LANG=C.UTF-8 LC_ALL=C.UTF-8
noise='free_static|core/os/memory.cpp|Invalid locale|Unsupported locale|core/translation.cpp'

# import_and_check PROJECT_DIR: the project holds the .glb files; prints the check's lines.
import_and_check() {
  local proj="$1" want done_count deadline status=0
  printf 'config_version=4\n\n[application]\n\nconfig/name="treesketch import check"\n' >"$proj/project.godot"
  cp "$here/import-godot.gd" "$proj/check.gd"
  want=$(find "$proj" -maxdepth 1 -name '*.glb' | wc -l)
  godot3-server --path "$proj" --editor --quit >"$proj/import.log" 2>&1 &
  editor=$!
  deadline=$((SECONDS + ${GODOT_IMPORT_TIMEOUT:-180}))
  while :; do
    done_count=$( (find "$proj/.import" -name '*.md5' 2>/dev/null || true) | wc -l)
    [ "$done_count" -lt "$want" ] || break
    if ! kill -0 "$editor" 2>/dev/null || [ "$SECONDS" -ge "$deadline" ]; then
      echo "import-godot: the editor imported $done_count of $want files, then stopped or stuck"
      grep -v -E "$noise" "$proj/import.log" || true
      return 1
    fi
    sleep 0.2
  done
  kill "$editor" 2>/dev/null || true
  wait "$editor" 2>/dev/null || true
  editor=""
  godot3-server --path "$proj" -s res://check.gd >"$proj/check.log" 2>&1 || status=$?
  grep -E '^(ok|FAIL|skip|     |import-godot)' "$proj/check.log" || {
    grep -v -E "$noise" "$proj/check.log"
    return 1
  }
  return "$status"
}

# The broken copies, from the first file that requires no extension.
first=""
for f in "$src"/*.glb; do
  if ! head -c 4096 "$f" | grep -q -a extensionsRequired; then first="$f" && break; fi
done
[ -n "$first" ] || { echo "import-godot: no .glb without a required extension in $src"; exit 1; }
mkdir "$work/broken"
size=$(stat -c %s "$first")
head -c $((size / 2)) "$first" >"$work/broken/cut-short.glb"
sed 's/"bark"/"barq"/g' "$first" >"$work/broken/bark-renamed.glb"
broken_out=$(import_and_check "$work/broken" || true)
for b in cut-short bark-renamed; do
  if grep -q "^FAIL $b.glb" <<<"$broken_out"; then
    echo "ok   broken copy of $(basename "$first") ($b) is rejected"
  else
    echo "FAIL broken copy of $(basename "$first") ($b) passed"
    echo "$broken_out"
    exit 1
  fi
done

mkdir "$work/files"
cp "$src"/*.glb "$work/files/"
import_and_check "$work/files"
