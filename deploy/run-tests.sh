#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds, and runs every test (the README's test command;
# .ci/run calls this script). Run from anywhere as root:
#   sudo bash deploy/run-tests.sh
# Steps: packages, format check, the unit tests under ASan+UBSan, then the whole suite in
# Release. It ends with ctest's summary line.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
step() { echo; echo "=== $* ($(( $(date +%s) - start ))s)"; }

step "packages"
bash deploy/setup.sh

step "format check"
bash tools/format.sh --check

jobs=$(nproc)

step "build and unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
cmake --preset asan > /dev/null
cmake --build --preset asan -j "$jobs" --target visa_unit_tests
ctest --preset asan -L unit

step "build (Release)"
cmake --preset default > /dev/null
cmake --build --preset default -j "$jobs"

step "all tests (Release)"
ctest --preset default
