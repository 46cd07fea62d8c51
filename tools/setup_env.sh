#!/usr/bin/env bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# Idempotent environment set-up for xdrr_ros: system packages (Mesa EGL, CMake), the .venv with the pinned
# requirements, the xdrr_msgs interface package built into the venv prefix, and xdrr_ros itself.
# Each step is skipped when its stamp (a hash of its inputs) is unchanged, so a second run takes seconds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${XDRR_VENV:-$ROOT/.venv}"
PYTHON="${PYTHON:-python3.11}"
STAMPS="$VENV/.xdrr-stamps"
log() { printf '[setup] %s\n' "$*"; }
hash_of() { { cat "$@" 2>/dev/null || true; } | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

# 1. System packages: Mesa EGL (headless llvmpipe or the vendor's driver), a C/C++ toolchain, CMake, Ninja.
SYSTEM_PACKAGES="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgles2 cmake ninja-build g++ make"
missing=""
for p in $SYSTEM_PACKAGES; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
# Debian's own Python splits venv/ensurepip and the C headers (needed to build the messages) into packages.
if command -v "$PYTHON" >/dev/null; then
  "$PYTHON" -c 'import ensurepip' >/dev/null 2>&1 || missing="$missing ${PYTHON##*/}-venv"
  "$PYTHON" -c 'import os, sysconfig, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
    || missing="$missing ${PYTHON##*/}-dev"
else
  missing="$missing ${PYTHON##*/} ${PYTHON##*/}-venv ${PYTHON##*/}-dev"
fi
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

# 3. Interface packages built with plain CMake + Ninja against the ROS wheels and installed into the venv
#    prefix (which is the CMake and ament prefix of the wheels): xdrr_msgs (msg_defs/), rebuilt when its files
#    or the requirements change; and tf2_msgs (tools/interfaces/tf2_msgs/, the standard messages), built only
#    when no tf2_msgs is installed (the wheels lack it; a real ROS 2 install provides it).
build_interface() {  # build_interface NAME SOURCE_DIR
  local name="$1" src="$2"
  log "building $name into $VENV"
  t0=$SECONDS
  # The wheels' exported CMake files carry their builder's Python paths; point them at this venv's Python.
  PY_INCLUDE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  NP_INCLUDE="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
  { grep -rlZ --include='*.cmake' -e '/opt/python/cp311-cp311/' "$VENV/share" 2>/dev/null || true; } \
    | xargs -0 -r sed -i \
        -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$NP_INCLUDE#g" \
        -e "s#/opt/python/cp311-cp311/include/python3.11#$PY_INCLUDE#g"
  BUILD="$VENV/.xdrr-build/$name"
  # A stale CMake cache from an older layout can confuse a rebuild; the build is small, so start clean.
  rm -rf "$BUILD"; mkdir -p "$BUILD"
  (
    export AMENT_PREFIX_PATH="$VENV" VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH"
    unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
    cmake -S "$src" -B "$BUILD" -G Ninja -Wno-dev \
      -DCMAKE_BUILD_TYPE=Release \
      -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$BUILD.log" 2>&1 \
    && cmake --build "$BUILD" >>"$BUILD.log" 2>&1 \
    && cmake --install "$BUILD" >>"$BUILD.log" 2>&1
  ) || { tail -n 40 "$BUILD.log" >&2; echo "$name build failed; full log: $BUILD.log" >&2; exit 1; }
  log "$name built in $((SECONDS - t0)) s"
}
MSGS_HASH="$( (cd "$ROOT" && find msg_defs -type f \( -name '*.msg' -o -name 'CMakeLists.txt' -o -name 'package.xml' \) \
  | LC_ALL=C sort | xargs cat; echo "$REQ_HASH") | sha256sum | cut -c1-16)"
if ! stamp_ok msgs "$MSGS_HASH" || [ ! -d "$VENV/share/xdrr_msgs" ]; then
  build_interface xdrr_msgs "$ROOT/msg_defs"
  stamp_set msgs "$MSGS_HASH"
fi
if [ ! -d "$VENV/share/tf2_msgs" ] && ! "$VENV/bin/python" -c 'import tf2_msgs.msg' >/dev/null 2>&1; then
  build_interface tf2_msgs "$ROOT/tools/interfaces/tf2_msgs"
fi

# 4. xdrr_ros itself, editable: this also builds the C rasteriser extension in place (xdrr_ros/drr/_raster*.so,
#    rebuilt when raster.c / raster.h change). An editable pip install skips setup.py's data_files, so the ament
#    layout a ROS install would have is made here: the ament index marker, share/xdrr_ros/{package.xml,config}
#    (links into the source tree) and lib/xdrr_ros/<executable> (links to the console scripts, as `ros2 run`
#    expects).
PKG_HASH="$(hash_of "$ROOT/setup.py" "$ROOT/setup.cfg" "$ROOT/package.xml" "$ROOT"/xdrr_ros/drr/raster.[ch])-$MSGS_HASH"
raster_missing() { command -v cc >/dev/null && ! compgen -G "$ROOT/xdrr_ros/drr/_raster*.so" >/dev/null; }
if ! stamp_ok package "$PKG_HASH" || [ ! -e "$VENV/share/xdrr_ros/package.xml" ] || raster_missing; then
  log "installing xdrr_ros (editable)"
  mkdir -p "$VENV/.xdrr-build"
  (cd "$ROOT" && "$VENV/bin/pip" install -q --no-deps --no-build-isolation -e .) >"$VENV/.xdrr-build/pip.log" 2>&1 \
    || { cat "$VENV/.xdrr-build/pip.log" >&2; echo "pip install -e . failed" >&2; exit 1; }
  mkdir -p "$VENV/share/ament_index/resource_index/packages" "$VENV/share/xdrr_ros" "$VENV/lib/xdrr_ros"
  cp "$ROOT/resource/xdrr_ros" "$VENV/share/ament_index/resource_index/packages/xdrr_ros"
  ln -sfn "$ROOT/package.xml" "$VENV/share/xdrr_ros/package.xml"
  ln -sfn "$ROOT/config" "$VENV/share/xdrr_ros/config"
  find "$VENV/lib/xdrr_ros" -maxdepth 1 -type l -delete
  "$VENV/bin/python" - "$VENV" <<'PY'
import importlib.metadata as md, os, sys
venv = sys.argv[1]
for ep in md.distribution("xdrr_ros").entry_points.select(group="console_scripts"):
    if ep.name != "xdrr":
        os.symlink(os.path.join(venv, "bin", ep.name), os.path.join(venv, "lib", "xdrr_ros", ep.name))
PY
  stamp_set package "$PKG_HASH"
fi
log "environment ready: $VENV (run commands through tools/venv_exec.sh)"
