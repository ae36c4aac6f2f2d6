#!/usr/bin/env bash
# Installs the given Debian packages with apt-get (as root, or through sudo), unless
# VESSEL_SKIP_APT=1. Shared by tools/setup.sh, tools/sanitize.sh and tools/fuzz.sh.
#   tools/install_packages.sh [--update] PACKAGE...
set -euo pipefail
[ "${VESSEL_SKIP_APT:-0}" = 1 ] && exit 0
export DEBIAN_FRONTEND=noninteractive
SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"
if [ "${1:-}" = --update ]; then
  shift
  $SUDO apt-get update
fi
$SUDO apt-get install -y --no-install-recommends "$@"
