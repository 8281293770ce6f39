#!/usr/bin/env bash
# Builds the viewer's web page and serves it on http://127.0.0.1:PORT/
# (default 8080) with Python's static server, until interrupted.
set -euo pipefail
cd "$(dirname "$0")/../../.."
port=${1:-8080}
apps/viewer/web/build.sh target/web/dist
echo "web: open http://127.0.0.1:$port/ (Ctrl-C stops)"
exec python3 -m http.server --bind 127.0.0.1 --directory target/web/dist "$port"
