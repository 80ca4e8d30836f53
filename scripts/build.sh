#!/usr/bin/env bash
# Installs dependencies (unless AIR_HLOC_SKIP_INSTALL=1) and builds the package in Release.
set -euo pipefail
source "$(dirname "$0")/env.sh"
[ "${AIR_HLOC_SKIP_INSTALL:-0}" = 1 ] || "$AIR_HLOC_ROOT/scripts/install_deps.sh"
air_hloc_build "$@"
