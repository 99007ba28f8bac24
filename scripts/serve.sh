#!/usr/bin/env bash
# Builds the web app and serves it at http://127.0.0.1:PORT/ (default 8080) with the
# example oak loaded. Installs what is missing first (scripts/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
PORT="${1:-${PORT:-8080}}"
./scripts/setup.sh
./scripts/build-web.sh
exec node scripts/serve.mjs dist "$PORT"
