#!/usr/bin/env bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# Run a command in the project's venv with the environment the ROS 2 wheels expect:
#   tools/venv_exec.sh xdrr demo
#   tools/venv_exec.sh python -m pytest test -q
# Sets VIRTUAL_ENV, PATH and AMENT_PREFIX_PATH (the venv prefix is the ament prefix of the wheels, needed by
# get_package_share_directory). If this shell was started from ANOTHER bootstrapped ROS-wheels Python, its
# bootstrap marker and library paths are dropped so this venv's interpreter sets up its own.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$(cd "${XDRR_VENV:-$ROOT/.venv}" 2>/dev/null && pwd)" || VENV=""
if [ -z "$VENV" ] || [ ! -x "$VENV/bin/python" ]; then
  echo "no virtual environment at ${XDRR_VENV:-$ROOT/.venv}; run: bash tools/setup_env.sh" >&2
  exit 1
fi
if [ $# -eq 0 ]; then
  echo "usage: $0 COMMAND [ARGS...]" >&2
  exit 2
fi

if [ -n "${_ROS_WHEELS_BOOTSTRAP_COMPLETE:-}" ]; then
  # Drop what a ros-wheels-bootstrapper (of any venv) prepended: <prefix>/lib of a venv and ros_*.libs.
  kept=""
  IFS=: read -r -a parts <<< "${LD_LIBRARY_PATH:-}"
  for part in "${parts[@]}"; do
    [ -n "$part" ] || continue
    case "$part" in
      */site-packages/ros_*.libs) continue ;;
    esac
    if [ "$(basename "$part")" = lib ] && [ -f "$(dirname "$part")/pyvenv.cfg" ]; then continue; fi
    kept="${kept:+$kept:}$part"
  done
  if [ -n "$kept" ]; then export LD_LIBRARY_PATH="$kept"; else unset LD_LIBRARY_PATH; fi
  unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
fi

export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VENV"
unset PYTHONHOME
exec "$@"
