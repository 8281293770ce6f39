#!/usr/bin/env bash
# Builds the viewer's web page into target/web/dist (or $1): the viewer
# compiled for wasm32-unknown-unknown, wasm-bindgen's JavaScript glue,
# index.html and build-worker.js (the Web Worker that builds grids). Installs the target and wasm-bindgen-cli (the version the
# viewer pins) if they are missing.
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=${1:-target/web/dist}

# The wasm-bindgen crate the viewer pins; the CLI must be the same version.
version=0.2.130
rustup target add wasm32-unknown-unknown >/dev/null 2>&1 || true
if ! wasm-bindgen --version 2>/dev/null | grep -q " $version\$"; then
    echo "web: installing wasm-bindgen-cli $version (a few minutes, once)"
    cargo install --quiet wasm-bindgen-cli --version "$version"
fi

cargo build --quiet -p viewer --target wasm32-unknown-unknown --profile web
mkdir -p "$out"
wasm-bindgen --target web --no-typescript --out-dir "$out" \
    target/wasm32-unknown-unknown/web/viewer.wasm
cp apps/viewer/web/index.html apps/viewer/web/build-worker.js "$out/"
echo "web: built $out ($(stat -c %s "$out/viewer_bg.wasm") bytes of WASM)"
