#!/usr/bin/env bash
# Print where ROS package NAME is installed outside this workspace (a prefix on
# AMENT_PREFIX_PATH whose ament index lists it, else the directory Python imports it from), or
# nothing. scripts/bootstrap.sh uses it to build the workspace's tf2_msgs only where no
# tf2_msgs is installed (a full ROS install has it).
#
#   scripts/installed_elsewhere.sh tf2_msgs     # -> /opt/ros/jazzy, or nothing
set -euo pipefail
if [ $# -ne 1 ] || [ "$1" = "-h" ] || [ "$1" = "--help" ]; then
  echo "usage: $0 PACKAGE   (prints where PACKAGE is installed outside this workspace)" >&2
  [ $# -eq 1 ] && exit 0 || exit 2
fi
name="$1"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="$ROOT/.venv/bin/python"; [ -x "$PY" ] || PY="$(command -v python3)"
IFS=: read -ra prefixes <<< "${AMENT_PREFIX_PATH:-}"
for p in "${prefixes[@]}"; do
  case "$p" in ""|"$ROOT/install"|"$ROOT/install/"*) continue ;; esac
  if [ -e "$p/share/ament_index/resource_index/packages/$name" ]; then echo "$p"; exit 0; fi
done
# -P: not the current directory (the workspace's source tf2_msgs/ is no installed package).
where="$("$PY" -P -c "import os, $name; print(os.path.dirname($name.__file__))" 2>/dev/null \
         || true)"
case "$where" in ""|"$ROOT/install/"*) ;; *) echo "$where" ;; esac
