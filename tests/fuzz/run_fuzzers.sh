#!/usr/bin/env bash
# Runs the libFuzzer targets of a build tree (the `ci` preset's build-ci/, or `fuzz`'s
# build-fuzz/) the way CI does, so that every machine reaches the same verdict:
#   1. regression: every file of the target's corpus, tests/fuzz/corpus/<name without _fuzzer>/,
#      runs once as an input (the crashes found before stay fixed);
#   2. a fixed exploration: a fixed number of mutated inputs (`fuzz_runs` below) from a fixed
#      seed (VISA_FUZZ_SEED, default 1). The count, not the time, bounds it, so a slow or loaded
#      machine runs the same inputs as a fast one, only later. libFuzzer's use of compared
#      values as mutation material is off here (-use_cmp=0): those values include this run's
#      temporary paths and pointers, which made two runs from one seed diverge. With it off,
#      canonicalize, nuscenes_reader and npy run the same inputs on every run (checked: equal
#      coverage, features and corpus after the same count). service_request_fuzzer's handlers
#      run on gRPC's threads, so its coverage, and with it the inputs after the first
#      divergence, still depend on thread timing; its count and its seed are fixed all the same.
# Usage:
#   tests/fuzz/run_fuzzers.sh BUILD_DIR [TARGET ...]      (default: every target below)
# Exploratory fuzzing, by hand and never in CI, is time-bounded and starts from a drawn seed:
#   VISA_FUZZ_SECONDS=600 tests/fuzz/run_fuzzers.sh build-ci nuscenes_reader_fuzzer
# It keeps the new inputs it found in BUILD_DIR/fuzz-found/<target>/; with VISA_FUZZ_MERGE=1 the
# ones that add coverage are merged into the target's corpus (libFuzzer's -merge=1), to be
# committed with the change. A crash leaves its input in BUILD_DIR/artifacts/: copy it into the
# corpus (a name that says what it is) beside a unit test of the fix, as
# nuscenes/reader_test.cc does for corpus/nuscenes_reader/crash-timestamp-1.5e47.
# Any crash, timeout (10 s for one input), memory blow-up (2 GiB) or sanitizer report fails.
# Targets run $(nproc) at a time; each uses one core. Add a target to both lists below.
set -euo pipefail
cd "$(dirname "$0")/../.."

if [ "${1:-}" = --help ] || [ "${1:-}" = -h ]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'  # this header
  echo "Example: tests/fuzz/run_fuzzers.sh build-ci nuscenes_reader_fuzzer"
  exit 0
fi
build=${1:?usage: tests/fuzz/run_fuzzers.sh BUILD_DIR [TARGET ...] (--help: what it does)}
shift
[ -d "$build" ] || { echo "run_fuzzers: no build directory $build" >&2; exit 2; }

# Inputs each target runs in the fixed exploration: about 40 s of one core each on a CI machine,
# from the CPU time per input of the ci preset's ASan + UBSan build (canonicalize 0.39 ms,
# nuscenes_reader 3.3 ms, npy 2.4 ms, service_request 2.4 ms, measured with -runs).
declare -A fuzz_runs=(
  [canonicalize_fuzzer]=100000
  [nuscenes_reader_fuzzer]=12000
  [npy_fuzzer]=16000
  [submission_fuzzer]=16000
  [service_request_fuzzer]=12000
)
all_targets=(canonicalize_fuzzer nuscenes_reader_fuzzer npy_fuzzer submission_fuzzer
  service_request_fuzzer)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")

seconds=${VISA_FUZZ_SECONDS:-}
seed=${VISA_FUZZ_SEED:-1}
if [ -n "$seconds" ]; then
  [[ "$seconds" =~ ^[1-9][0-9]*$ ]] || {
    echo "run_fuzzers: VISA_FUZZ_SECONDS must be a whole number of seconds, got '$seconds'" >&2
    exit 2
  }
  seed=${VISA_FUZZ_SEED:-0}  # 0: libFuzzer draws one (and prints it, to reproduce)
fi
common=(-timeout=10 -rss_limit_mb=2048 -print_final_stats=1)
mkdir -p "$build/artifacts"

fuzz_one() {
  local target=$1 seeds="tests/fuzz/corpus/${1%_fuzzer}" bin log work
  bin=$(find "$build" -type f -name "$target" -perm -u+x | head -n 1)
  [ -n "$bin" ] || { echo "fuzz: $target was not built in $build" >&2; return 1; }
  [ -d "$seeds" ] || { echo "fuzz: $target has no corpus $seeds" >&2; return 1; }
  log="$build/$target.log"
  local inputs=("$seeds"/*)
  if ! "$bin" "${common[@]}" -artifact_prefix="$build/artifacts/$target-" "${inputs[@]}" \
      > "$log" 2>&1; then
    tail -n 60 "$log"
    echo "fuzz: $target FAILED on a corpus input; reproduce with: $bin ${inputs[*]}" >&2
    return 1
  fi
  work="$build/fuzz-found/$target"  # new inputs go here, never into the checked-in corpus
  rm -rf "$work" && mkdir -p "$work"
  local bound=(-runs="${fuzz_runs[$target]:?no run count for $target in fuzz_runs}" -use_cmp=0)
  [ -z "$seconds" ] || bound=(-max_total_time="$seconds")
  if ! "$bin" "${common[@]}" -seed="$seed" "${bound[@]}" \
      -artifact_prefix="$build/artifacts/$target-" "$work" "$seeds" >> "$log" 2>&1; then
    tail -n 60 "$log"
    echo "fuzz: $target FAILED; reproduce with: $bin $build/artifacts/$target-*" >&2
    return 1
  fi
  local units
  units=$(grep -E '^stat::number_of_executed_units' "$log" | tail -n 1 | awk '{print $2}')
  if [ -z "$seconds" ] && [ "${units:-0}" -lt "${fuzz_runs[$target]}" ]; then
    tail -n 30 "$log"
    echo "fuzz: $target ran ${units:-no} inputs of the ${fuzz_runs[$target]} it must run" >&2
    return 1
  fi
  echo "fuzz: $target: ${#inputs[@]} corpus inputs, then $units inputs from seed $seed" \
       "($(grep -E '^stat::new_units_added' "$log" | tail -n 1 | awk '{print $2}') new)"
  if [ -n "$seconds" ] && [ "${VISA_FUZZ_MERGE:-0}" = 1 ]; then
    "$bin" -merge=1 "$seeds" "$work" >> "$log" 2>&1
    echo "fuzz: $target: merged what adds coverage into $seeds (git status shows it)"
  fi
}

jobs=$(nproc)
running=() failed=0
for target in "${targets[@]}"; do
  fuzz_one "$target" & running+=($!)
  if (( ${#running[@]} >= jobs )); then
    wait "${running[0]}" || failed=1
    running=("${running[@]:1}")
  fi
done
for pid in "${running[@]}"; do wait "$pid" || failed=1; done
exit "$failed"
