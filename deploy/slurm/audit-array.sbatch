#!/usr/bin/env bash
# One task of the audit array: starts its own vLLM server for Qwen3-VL-8B on its GPU, waits
# for /health, audits its shard of the manifest into its own bank on node-local storage, stops
# the server, then publishes the bank to shared storage (deploy/publish-bank.sh: `visa check`,
# a copy under a temporary name, a rename into place). A bank is written only on a local disk
# (SQLite over NFS can corrupt it; `visa audit` refuses a network filesystem). Each task is
# resumable on its own: a task requeued onto the same node continues its local bank, one that
# lands elsewhere starts from its published copy if there is one, else from scratch. Submit
# with submit.sh.
#
# Environment (exported by submit.sh):
#   VISA_BIN       the visa binary
#   VISA_PUBLISH   deploy/publish-bank.sh (default: visa-publish-bank on PATH)
#   VISA_MANIFEST  the crop manifest (visa extract's manifest.jsonl), on a shared filesystem
#   VISA_OUT       output directory (shared): shard banks are published to $VISA_OUT/shards/<i>
#   VISA_LOCAL_DIR node-local scratch for the banks being written (default: $TMPDIR, else /tmp)
#   VISA_MODEL     the served model (default Qwen/Qwen3-VL-8B-Instruct)
#   VISA_INFLIGHT  requests in flight per endpoint (default 256, vLLM's --max-num-seqs: the
#                  task is its endpoint's only client)
#   VISA_SIMULATE  1 = start the VLM simulator ($VISA_SIM_BIN) instead of vLLM (tests, dry runs)
#   VISA_PORT_BASE the endpoint's first candidate port (default 18000): task i of n tries
#                  base + i, base + i + n, ... and takes the first nothing listens on, so tasks
#                  of other arrays (or users) on the same node do not share an endpoint
#SBATCH --job-name=visa-audit
#SBATCH --output=%x-%A_%a.out
#SBATCH --requeue
set -euo pipefail

i=${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}
n=${SLURM_ARRAY_TASK_COUNT:?run as a Slurm array task}
model=${VISA_MODEL:-Qwen/Qwen3-VL-8B-Instruct}
# The endpoint's port: tasks sharing a node need distinct ones. This array's tasks try disjoint
# candidates (i mod n); one that something already listens on (another array's endpoint, another
# user's service) is skipped, and below 32768 no candidate is in Linux's ephemeral range.
port_is_taken() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
port=$(( ${VISA_PORT_BASE:-18000} + i ))
while port_is_taken "$port"; do
  port=$(( port + n ))
  if [ "$port" -gt 65535 ]; then
    echo "audit-array: no free port from ${VISA_PORT_BASE:-18000} + $i in steps of $n" >&2
    exit 1
  fi
done
mkdir -p "$VISA_OUT/shards" "$VISA_OUT/logs"

if [ "${VISA_SIMULATE:-0}" = 1 ]; then
  "${VISA_SIM_BIN:?VISA_SIMULATE=1 needs VISA_SIM_BIN}" --port "$port" --seed "${VISA_SIM_SEED:-0}" \
    --model "$model" \
    > "$VISA_OUT/logs/endpoint-$i.log" 2>&1 &
else
  # The endpoint's serving flags (docs/gpu.md): one image and no video per prompt, a context
  # well below the 262K default, no multimodal cache (every crop is unique).
  vllm serve "$model" --port "$port" --limit-mm-per-prompt.image 1 \
    --limit-mm-per-prompt.video 0 --max-model-len 8192 --mm-processor-cache-gb 0 \
    --max-num-seqs 256 > "$VISA_OUT/logs/endpoint-$i.log" 2>&1 &
fi
endpoint_pid=$!
trap 'kill "$endpoint_pid" 2>/dev/null || true; wait "$endpoint_pid" 2>/dev/null || true' EXIT

for _ in $(seq 1 1800); do  # vLLM loads the weights first: up to 30 minutes
  # Alive first: an answer on the port from anything but this task's endpoint is not taken.
  if ! kill -0 "$endpoint_pid" 2>/dev/null; then
    echo "audit-array: the endpoint exited; see $VISA_OUT/logs/endpoint-$i.log" >&2
    exit 1
  fi
  if curl -sf "http://127.0.0.1:$port/health" > /dev/null; then break; fi
  sleep 1
done
curl -sf "http://127.0.0.1:$port/health" > /dev/null

# The bank being written: on this node's own disk, one directory per array job and task.
local_bank=${VISA_LOCAL_DIR:-${TMPDIR:-/tmp}}/visa-${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}/shard-$i
shared_bank=$VISA_OUT/shards/$i
if [ ! -d "$local_bank" ] && [ -d "$shared_bank" ]; then
  mkdir -p "$(dirname "$local_bank")"
  cp -rp "$shared_bank" "$local_bank"  # requeued on another node: continue the published copy
fi
"$VISA_BIN" audit --manifest "$VISA_MANIFEST" --vlm-endpoints "http://127.0.0.1:$port/v1" \
  --vlm-model "$model" \
  --bank "$local_bank" --shard "$i/$n" --bank-shards 1 --vlm-max-in-flight "${VISA_INFLIGHT:-256}"
kill "$endpoint_pid" 2>/dev/null || true
VISA_BIN=$VISA_BIN "${VISA_PUBLISH:-visa-publish-bank}" "$local_bank" "$shared_bank"
rm -rf "$local_bank"
