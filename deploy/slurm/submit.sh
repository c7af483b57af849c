#!/usr/bin/env bash
# Submits the audit as a Slurm array of N shards (one GPU each) and a merge job that depends
# on it; prints the two job ids.
#
#   deploy/slurm/submit.sh --manifest crops/manifest.jsonl --out /shared/visa --tasks 16
#   deploy/slurm/submit.sh ... --simulate     # the VLM simulator stands in for vLLM (no GPU)
#
# Extra sbatch flags (partition, account, time) go after --: submit.sh ... -- -p gpu -t 12:00:00
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tasks=16 simulate=0 manifest="" out="" extra=()
VISA_BIN=${VISA_BIN:-$(command -v visa || echo "$here/../../build/bin/visa")}
VISA_PUBLISH=${VISA_PUBLISH:-$(command -v visa-publish-bank || echo "$here/../publish-bank.sh")}
while [ $# -gt 0 ]; do
  case "$1" in
    --manifest) manifest=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --tasks) tasks=$2; shift 2 ;;
    --simulate) simulate=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "submit.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$manifest" ] && [ -f "$manifest" ] || { echo "submit.sh: --manifest: no file '$manifest'" >&2; exit 2; }
[ -n "$out" ] || { echo "submit.sh: --out is required" >&2; exit 2; }
[[ "$tasks" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: --tasks: expected a positive integer" >&2; exit 2; }
mkdir -p "$out"
export VISA_BIN VISA_PUBLISH VISA_MANIFEST=$(cd "$(dirname "$manifest")" && pwd)/$(basename "$manifest")
export VISA_OUT=$(cd "$out" && pwd) VISA_SIMULATE=$simulate
gres=(--gres=gpu:1 --cpus-per-task=8)
if [ "$simulate" = 1 ]; then
  export VISA_SIM_BIN=${VISA_SIM_BIN:-$(dirname "$VISA_BIN")/visa_vlm_sim}
  gres=(--cpus-per-task=1)
fi
array=$(sbatch --parsable --export=ALL "${gres[@]}" --array="0-$((tasks - 1))" \
  --chdir="$VISA_OUT" "${extra[@]}" "$here/audit-array.sbatch")
merge=$(sbatch --parsable --export=ALL --dependency="afterok:$array" --chdir="$VISA_OUT" \
  "${extra[@]}" "$here/merge.sbatch")
echo "array $array"
echo "merge $merge"
