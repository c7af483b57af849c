#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds, and runs every test (the README's test command;
# .ci/run calls this script). Run from anywhere as root:
#   sudo bash deploy/run-tests.sh
# Steps: packages, format check, the API's buf lint and breaking check, one clang build of everything with AddressSanitizer +
# UndefinedBehaviorSanitizer and libFuzzer's coverage (the ci preset), the fuzz targets (each
# corpus input, then a fixed number of inputs from a fixed seed), the deploy recipes, the server tests under ThreadSanitizer (the tsan preset),
# then the whole suite under ASan + UBSan, the Python tests included. It ends with ctest's
# summary line.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
step() { echo; echo "=== $* ($(( $(date +%s) - start ))s)"; }

step "packages"
bash deploy/setup.sh

step "format check"
bash tools/format.sh --check

# The public API: buf's STANDARD lint rules, and no wire- or JSON-breaking change against the
# committed image of the released API (proto/buf.yaml says how to update it deliberately).
step "API: buf lint, buf breaking against proto/visa_v1_image.binpb"
buf lint proto
buf breaking proto --against proto/visa_v1_image.binpb

jobs=$(nproc)

step "build (the ci preset: clang, ASan + UBSan + libFuzzer coverage, every target)"
cmake --preset ci > /dev/null
cmake --build --preset ci -j "$jobs"

# libFuzzer targets (tests/fuzz/), through tests/fuzz/run_fuzzers.sh: every corpus input of each
# target runs once as a regression input, then each target runs a fixed number of mutated inputs
# from seed 1 ($jobs targets at a time), so that every machine runs the same inputs and reaches
# the same verdict, however fast or loaded it is. Any crash, timeout or sanitizer report fails
# CI and leaves the input in build-ci/artifacts/. Time-bounded exploratory fuzzing is opt-in, by
# hand (VISA_FUZZ_SECONDS; the script's header says how to keep what it finds); it is never
# part of this command's verdict.
step "fuzz: each corpus input once, then a fixed number of inputs per target (libFuzzer + ASan/UBSan)"
env -u VISA_FUZZ_SECONDS -u VISA_FUZZ_MERGE VISA_FUZZ_SEED=1 bash tests/fuzz/run_fuzzers.sh build-ci

step "deploy recipes: yamllint, shell syntax, the image's runtime packages"
yamllint -s deploy/k8s/
for f in deploy/*.sh deploy/slurm/*.sh deploy/slurm/*.sbatch deploy/docker/*.sh; do bash -n "$f"; done
bash deploy/docker/check-runtime-group.sh build-ci/bin/visa build-ci/bin/visa_vlm_sim \
  build-ci/bin/visa_gen_dataset

# The tests labelled server or threads (the service, its workers, the VLM client, the bank's
# pools) again, built with ThreadSanitizer. Debian's gRPC is not instrumented, so its own
# synchronization is invisible and TSan reports its hand-overs as races: every report is
# logged, not fatal (halt_on_error=0 exitcode=0), and tools/tsan_reports.py fails the step on
# any race between project code and project code, printing it whole (it explains the rule).
step "server tests under ThreadSanitizer (the tsan preset)"
cmake --preset tsan > /dev/null
cmake --build --preset tsan --target visa_tsan_tests -j "$jobs"
rm -rf build-tsan/tsan-logs && mkdir -p build-tsan/tsan-logs
TSAN_OPTIONS="suppressions=$PWD/tests/tsan.supp halt_on_error=0 exitcode=0 \
log_path=$PWD/build-tsan/tsan-logs/r" ctest --preset tsan
if ! /usr/bin/python3 tools/tsan_reports.py build-tsan/tsan-logs --source-root . \
    > build-tsan/tsan-reports.txt; then
  cat build-tsan/tsan-reports.txt
  echo "ThreadSanitizer: a data race in project code (above); the logs: build-tsan/tsan-logs" >&2
  exit 1
fi
grep '^tsan:' build-tsan/tsan-reports.txt

step "all tests under ASan + UBSan"
ctest --preset ci
