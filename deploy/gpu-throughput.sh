#!/usr/bin/env bash
# Measures what the teacher costs on this machine's GPUs: crops/s of `visa audit` against a vLLM
# endpoint serving Qwen3-VL-8B, and the GPU-hours that makes for the paper's 51,420 crops
# (docs/gpu.md explains the settings). Needs vLLM and the weights (or a running endpoint), the
# Release build of `visa` and a crop manifest from `visa extract`.
#
#   # start vLLM here with the settings of docs/gpu.md, measure, stop it:
#   deploy/gpu-throughput.sh --manifest crops/manifest.jsonl --serve --gpus 1
#   # or measure a running endpoint (N GPUs behind the URLs):
#   deploy/gpu-throughput.sh --manifest crops/manifest.jsonl --vlm http://gpu1:8000/v1 --gpus 1
#
# Options (defaults in brackets):
#   --manifest FILE        crops to send (the first --crops of them) [required]
#   --crops N              crops measured, after a warm-up of --warmup crops [2000]
#   --warmup N             crops sent first and not counted (CUDA graphs, caches) [128]
#   --vlm URLS             endpoint base URL(s), comma-separated [http://127.0.0.1:8000/v1]
#   --gpus N               GPUs behind the endpoint(s), for the GPU-hours [1]
#   --inflight N           requests in flight per endpoint: keep >= --max-num-seqs [256]
#   --max-crop-pixels N    resize crops over N pixels before sending (0 = off, the paper) [0]
#   --serve                start `vllm serve` here first (one GPU, port 8000) and stop it after
#   --max-num-seqs N       vLLM batch size with --serve [256]
#   --mm-kwargs JSON       vLLM --mm-processor-kwargs with --serve, e.g.
#                          '{"size": {"longest_edge": 409600, "shortest_edge": 4096}}' [none]
#   --model NAME           [Qwen/Qwen3-VL-8B-Instruct]
#   --out DIR              banks, logs and results.json [gpu-throughput-<time>]
#   --visa PATH            the visa binary [build/client/visa]
# Prints crops/s, GPU-seconds per crop and GPU-hours for 51,420 crops beside the paper's
# (7.1 h on 16 GPUs = 113.6 GPU-hours), and writes them to DIR/results.json.
set -euo pipefail
cd "$(dirname "$0")/.."

manifest="" crops=2000 warmup=128 vlm="http://127.0.0.1:8000/v1" gpus=1 inflight=256
max_pixels=0 serve=0 seqs=256 mm_kwargs="" model="Qwen/Qwen3-VL-8B-Instruct"
out="gpu-throughput-$(date -u +%Y%m%dT%H%M%S)" visa="build/client/visa"
while [ $# -gt 0 ]; do
  case "$1" in
    --manifest) manifest=$2; shift 2 ;;
    --crops) crops=$2; shift 2 ;;
    --warmup) warmup=$2; shift 2 ;;
    --vlm) vlm=$2; shift 2 ;;
    --gpus) gpus=$2; shift 2 ;;
    --inflight) inflight=$2; shift 2 ;;
    --max-crop-pixels) max_pixels=$2; shift 2 ;;
    --serve) serve=1; shift ;;
    --max-num-seqs) seqs=$2; shift 2 ;;
    --mm-kwargs) mm_kwargs=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --visa) visa=$2; shift 2 ;;
    -h|--help) sed -n '2,29p' "$0"; exit 0 ;;
    *) echo "gpu-throughput: unknown option $1 (--help lists them)" >&2; exit 2 ;;
  esac
done
fail() { echo "gpu-throughput: $*" >&2; exit 1; }
[ -n "$manifest" ] || fail "--manifest FILE is required (crops from visa extract)"
[ -f "$manifest" ] || fail "--manifest: no file $manifest"
[ -x "$visa" ] || fail "no $visa: cmake --preset default && cmake --build build --target visa"
for n in "$crops" "$warmup" "$gpus" "$inflight" "$max_pixels" "$seqs"; do
  [[ "$n" =~ ^[0-9]+$ ]] || fail "expected a whole number, got '$n'"
done
[ "$crops" -gt 0 ] && [ "$gpus" -gt 0 ] || fail "--crops and --gpus must be positive"
have=$(grep -c . "$manifest" || true)
[ "$have" -ge $((crops + warmup)) ] ||
  fail "$manifest holds $have crops; --warmup $warmup + --crops $crops needs more"
mkdir -p "$out"
out=$(cd "$out" && pwd)

vllm_pid=""
cleanup() {
  if [ -n "$vllm_pid" ]; then kill "$vllm_pid" 2>/dev/null || true; wait "$vllm_pid" 2>/dev/null || true; fi
  [ -n "${smi_pid:-}" ] && kill "$smi_pid" 2>/dev/null || true
  rm -f "$sub_warm" "$sub_run"
}
trap cleanup EXIT

if [ "$serve" = 1 ]; then
  command -v vllm > /dev/null || fail "--serve: no vllm on PATH"
  args=(serve "$model" --port 8000 --max-model-len 8192 --max-num-seqs "$seqs"
        --limit-mm-per-prompt.image 1 --limit-mm-per-prompt.video 0 --enable-prefix-caching)
  [ -n "$mm_kwargs" ] && args+=(--mm-processor-kwargs "$mm_kwargs")
  echo "gpu-throughput: vllm ${args[*]} (log $out/vllm.log)"
  vllm "${args[@]}" > "$out/vllm.log" 2>&1 &
  vllm_pid=$!
  vlm="http://127.0.0.1:8000/v1"
  for _ in $(seq 1 900); do
    curl -sf "http://127.0.0.1:8000/health" > /dev/null && break
    kill -0 "$vllm_pid" 2>/dev/null || fail "vllm exited; see $out/vllm.log"
    sleep 1
  done
fi
first=${vlm%%,*}
curl -sf "$first/models" > "$out/models.json" || fail "$first/models does not answer"
grep -q "\"$model\"" "$out/models.json" || fail "$first does not serve $model: $(cat "$out/models.json")"

# The sub-manifests sit beside the manifest: its image paths are relative to it.
dir=$(dirname "$manifest")
sub_warm="$dir/.gpu-throughput-warmup-$$.jsonl"
sub_run="$dir/.gpu-throughput-run-$$.jsonl"
head -n "$warmup" "$manifest" > "$sub_warm"
sed -n "$((warmup + 1)),$((warmup + crops))p" "$manifest" > "$sub_run"

audit() {  # manifest bank log
  "$visa" audit --manifest "$1" --vlm-endpoints "$vlm" --vlm-model "$model" --bank "$2" --bank-shards 1 \
    --vlm-max-in-flight "$inflight" --vlm-max-crop-pixels "$max_pixels" > "$3" 2>&1 ||
    fail "visa audit exited $?; see $3"
}
if [ "$warmup" -gt 0 ]; then
  echo "gpu-throughput: warm-up, $warmup crops"
  audit "$sub_warm" "$out/bank-warmup" "$out/audit-warmup.log"
fi
if command -v nvidia-smi > /dev/null; then
  nvidia-smi --query-gpu=index,utilization.gpu,memory.used --format=csv,noheader,nounits \
    -lms 1000 > "$out/gpu-util.csv" 2>/dev/null &
  smi_pid=$!
fi
echo "gpu-throughput: measuring $crops crops, $inflight in flight per endpoint"
t0=$(date +%s.%N)
audit "$sub_run" "$out/bank" "$out/audit.log"
t1=$(date +%s.%N)
[ -n "${smi_pid:-}" ] && kill "$smi_pid" 2>/dev/null || true
smi_pid=""

/usr/bin/python3 - "$out" "$t0" "$t1" "$crops" "$gpus" "$inflight" "$max_pixels" "$vlm" \
  "$model" "$visa" <<'PY'
import collections, json, os, statistics, subprocess, sys
out, t0, t1, crops, gpus, inflight, max_pixels, vlm, model, visa = sys.argv[1:]
wall, crops, gpus = float(t1) - float(t0), int(crops), int(gpus)
p = subprocess.run([visa, "export", "--bank", os.path.join(out, "bank"), "--out", "-"],
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
status = collections.Counter(json.loads(line).get("status", "?")
                             for line in p.stdout.splitlines() if line.strip())
rate = crops / wall
gpu_s = gpus / rate
paper_gpu_h = 7.1 * 16
util = []
path = os.path.join(out, "gpu-util.csv")
if os.path.exists(path):
    for line in open(path):
        parts = [x.strip() for x in line.split(",")]
        if len(parts) == 3 and parts[1].isdigit():
            util.append(int(parts[1]))
res = {"model": model, "endpoints": vlm, "gpus": gpus, "inflight": inflight,
       "max_crop_pixels": int(max_pixels), "crops": crops, "wall_s": round(wall, 2),
       "crops_per_s": round(rate, 3), "gpu_seconds_per_crop": round(gpu_s, 4),
       "gpu_hours_51420": round(51420 * gpu_s / 3600, 2),
       "wall_hours_51420_on_these_gpus": round(51420 / rate / 3600, 2),
       "paper_gpu_hours_51420": paper_gpu_h, "audits_by_status": dict(status),
       "gpu_util_mean_pct": round(statistics.mean(util), 1) if util else None}
json.dump(res, open(os.path.join(out, "results.json"), "w"), indent=1)
print(f"gpu-throughput: {crops} crops in {wall:.1f} s = {rate:.2f} crops/s on {gpus} GPU(s) "
      f"({gpu_s:.3f} GPU-s per crop" + (f", GPU busy {res['gpu_util_mean_pct']}%" if util else "")
      + ")")
print(f"gpu-throughput: 51,420 crops = {res['gpu_hours_51420']} GPU-hours "
      f"({res['wall_hours_51420_on_these_gpus']} h on these {gpus} GPU(s)); the paper: "
      f"{paper_gpu_h:.1f} GPU-hours (7.1 h on 16 GPUs) -> x{paper_gpu_h / res['gpu_hours_51420']:.1f}")
print(f"gpu-throughput: audits by status {dict(status)} (invalid ones: see docs/canonicalization.md)")
print(f"gpu-throughput: wrote {os.path.join(out, 'results.json')}")
PY
