#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds, and runs the main job end to end on generated data
# (the README's main-job command). Run from anywhere as root:
#   sudo bash deploy/run-demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup.sh
cmake --preset default > /dev/null
cmake --build --preset default -j "$(nproc)"
if ./build/client/visa --help | grep -q '^  demo '; then
  exec ./build/client/visa demo "$@"
fi
echo "run-demo: the pipeline is not wired yet: 'visa demo' arrives with the CLI issue." >&2
echo "run-demo: built ./build/client/visa; try './build/client/visa --help'." >&2
exit 1
