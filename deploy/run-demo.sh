#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds, and runs the main job end to end on generated data
# (the README's main-job command). Run from anywhere as root:
#   sudo bash deploy/run-demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup.sh
cmake --preset default > /dev/null
cmake --build --preset default -j "$(nproc)"
exec ./build/client/visa demo "$@"
