#!/usr/bin/env bash
# Set everything up (idempotent) and run a command inside the project environment:
#   scripts/run.sh reproduce --quick
#   scripts/run.sh python -m pytest test/core
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/bootstrap.sh"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
exec "$@"
