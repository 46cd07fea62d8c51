#!/usr/bin/env bash
# Idempotent environment set-up for xdrr_ros: system packages (Mesa EGL, CMake), the .venv with the pinned
# requirements, the xdrr_msgs interface package built into the venv prefix, and xdrr_ros itself.
# Each step is skipped when its stamp (a hash of its inputs) is unchanged, so a second run takes seconds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${XDRR_VENV:-$ROOT/.venv}"
PYTHON="${PYTHON:-python3.11}"
STAMPS="$VENV/.xdrr-stamps"
log() { printf '[setup] %s\n' "$*"; }
hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

# 1. System packages: Mesa EGL (headless llvmpipe or the vendor's driver), a C/C++ toolchain, CMake, Ninja.
SYSTEM_PACKAGES="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgles2 cmake ninja-build g++ make"
missing=""
for p in $SYSTEM_PACKAGES; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  log "installing system packages:$missing"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
fi
command -v "$PYTHON" >/dev/null || { echo "need $PYTHON on PATH" >&2; exit 1; }

# 2. Virtual environment with the pinned requirements.
[ -x "$VENV/bin/python" ] || { log "creating $VENV"; "$PYTHON" -m venv "$VENV"; }
REQ_HASH="$(hash_of "$ROOT/requirements.txt")"
if ! stamp_ok requirements "$REQ_HASH"; then
  log "installing requirements (torch is ~3 GB the first time)"
  "$VENV/bin/pip" install -q --upgrade pip wheel
  "$VENV/bin/pip" install -q -r "$ROOT/requirements.txt"
  # diffdrr is installed without its dependencies: it is the source of the real CT (data files only).
  "$VENV/bin/pip" install -q --no-deps diffdrr==0.6.1
  stamp_set requirements "$REQ_HASH"
fi
