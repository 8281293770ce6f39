#!/usr/bin/env bash
# The viewer in a real window: starts Xvfb, builds the viewer and the
# gridtrace CLI, runs the ignored window test (tests/window.rs), which
# takes a --screenshot and compares it with `gridtrace render`.
#
# Needs (Debian/Ubuntu): apt-get install xvfb xauth libgl1-mesa-dri libegl1 \
#   libxkbcommon-x11-0 libxcursor1 libxi6 libxrandr2
# Usage: apps/viewer/tests/xvfb.sh [extra cargo args, e.g. --release]
set -euo pipefail
cd "$(dirname "$0")/../../.."

if ! command -v xvfb-run >/dev/null; then
    echo "xvfb.sh: xvfb-run not found (apt-get install xvfb xauth)" >&2
    exit 1
fi

# Built as `cargo test --workspace` builds them (the gridtrace binary is
# built for its own CLI tests): the same features, so after the test step
# of CI nothing is compiled again. `-p viewer` would unify features
# differently and rebuild most dependencies.
cargo test "$@" --workspace --no-run
runtime=$(mktemp -d)
trap 'rm -rf "$runtime"' EXIT
# llvmpipe is the GL driver under Xvfb; XDG_RUNTIME_DIR silences winit.
XDG_RUNTIME_DIR=$runtime xvfb-run -a -s "-screen 0 1280x800x24" \
    cargo test "$@" --workspace --test window -- --ignored --nocapture
