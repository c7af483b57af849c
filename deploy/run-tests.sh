#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds, and runs every test (the README's test command;
# .ci/run calls this script). Run from anywhere as root:
#   sudo bash deploy/run-tests.sh
# Steps: packages, format check, the API's buf lint and breaking check, one clang build of everything with AddressSanitizer +
# UndefinedBehaviorSanitizer and libFuzzer's coverage (the ci preset), the fuzz targets for a
# bounded time, the deploy recipes, the server tests under ThreadSanitizer (the tsan preset),
# then the whole suite under ASan + UBSan, the Python tests included. It ends with ctest's
# summary line. Both sanitizer trees build as unity sources (CMAKE_UNITY_BUILD in their
# presets): half the compile time on CI's two cores.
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

# libFuzzer targets (tests/fuzz/): each runs for fuzz_seconds from its seed corpus
# tests/fuzz/corpus/<name without _fuzzer>/, $jobs at a time (a fuzzer uses one core); any crash,
# timeout or sanitizer report fails CI and leaves the input that caused it in build-ci/artifacts/.
# The mutations start from a fixed seed (VISA_FUZZ_SEED, default 1; 0 draws one), so a failure
# found here reproduces on a developer's machine, and a pass does not hang on the luck of a draw;
# fuzz for longer by hand with VISA_FUZZ_SEED=0 VISA_FUZZ_SECONDS=600.
# Add a target by adding its name here.
fuzz_targets=(canonicalize_fuzzer nuscenes_reader_fuzzer npy_fuzzer service_request_fuzzer)
fuzz_seconds=${VISA_FUZZ_SECONDS:-40}
fuzz_seed=${VISA_FUZZ_SEED:-1}
step "fuzz: ${fuzz_targets[*]} (${fuzz_seconds}s each from seed $fuzz_seed, $jobs at a time; libFuzzer + ASan/UBSan)"
mkdir -p build-ci/artifacts
fuzz() {
  local target=$1 seeds="tests/fuzz/corpus/${1%_fuzzer}" work bin
  work=$(mktemp -d)  # new inputs go here, never into the checked-in seeds
  bin=$(find build-ci -type f -name "$target" -perm -u+x | head -n 1)
  [ -n "$bin" ] || { echo "fuzz: $target was not built" >&2; return 1; }
  if ! "$bin" -seed="$fuzz_seed" -max_total_time="$fuzz_seconds" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="build-ci/artifacts/$target-" "$work" "$seeds" \
      > "build-ci/$target.log" 2>&1; then
    tail -n 60 "build-ci/$target.log"
    echo "fuzz: $target FAILED; reproduce with: $bin build-ci/artifacts/$target-*" >&2
    return 1
  fi
  echo "fuzz: $target from $seeds: $(grep -E '^stat::number_of_executed_units' "build-ci/$target.log")"
  rm -rf "$work"
}
running=() fuzz_failed=0
for target in "${fuzz_targets[@]}"; do
  fuzz "$target" & running+=($!)
  if (( ${#running[@]} >= jobs )); then
    wait "${running[0]}" || fuzz_failed=1
    running=("${running[@]:1}")
  fi
done
for pid in "${running[@]}"; do wait "$pid" || fuzz_failed=1; done
(( fuzz_failed == 0 ))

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
