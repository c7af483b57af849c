#!/usr/bin/python3
"""Next-best-view re-audits on the synthetic dataset with the VLM simulator: for K = 1, 2, 3
views per track at a re-audit threshold R (0.4), the share of instances with a usable audit
(valid or repaired, class confidence q >= tau_q and visual reliability r >= tau_r, 0.20 each as
in trainer/visa_options.h), the closed-set agreement of the usable audits with the annotation,
and the extra VLM calls per instance.

    bench/reaudit_bench.py [--build build] [--scenes 6] [--samples 8] [--seed 7] [--json out.json]

One dataset is generated and extracted once with --views 3; each K audits it into its own bank
with `visa audit --reaudit-below R --reaudit-max-views K`, against its own simulator process
(whose request log counts the VLM calls). The instance's audit is the one the bank chose: `visa
export` writes one record per instance, its chosen audit; `visa stats --json`'s re-audits
section is printed beside as a cross-check. Needs the Release build of visa, visa_vlm_sim and
visa_gen_dataset.
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TAU_Q = 0.20  # trainer/visa_options.h
TAU_R = 0.20


def run(cmd, **kw):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return p.stdout


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


class Sim:
    """visa_vlm_sim on a free loopback port, logging its requests."""

    def __init__(self, binary, work, name, seed):
        self.log = os.path.join(work, f"{name}.log.jsonl")
        port_file = os.path.join(work, f"{name}.port")
        self.proc = subprocess.Popen(
            [binary, "--port", "0", "--port-file", port_file, "--seed", str(seed), "--log",
             self.log], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(200):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            time.sleep(0.05)
        else:
            self.stop()
            sys.exit("the simulator did not start")
        self.url = f"http://127.0.0.1:{open(port_file).read().strip()}/v1"

    def calls(self):
        if not os.path.exists(self.log):
            return 0
        return sum(1 for e in read_jsonl(self.log) if e.get("path") == "/v1/chat/completions")

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def usable(rec):
    a = rec.get("audit") or {}
    q, r = a.get("class_confidence"), a.get("visual_reliability")
    return (rec.get("status") in ("valid", "repaired") and a.get("nuScenes_class") is not None
            and q is not None and r is not None and q >= TAU_Q and r >= TAU_R)


def figures(chosen, instances, calls):
    """chosen: instance key -> its chosen audit record (absent: none)."""
    use = [r for r in chosen.values() if usable(r)]
    agree = [r for r in use if r["audit"]["nuScenes_class"] == r["crop"].get("annotation_class")]
    return {
        "instances": instances,
        "usable_share": len(use) / instances if instances else 0.0,
        "usable_agreement": len(agree) / len(use) if use else 0.0,
        "vlm_calls": calls,
        "extra_calls_per_instance": (calls - instances) / instances if instances else 0.0,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--below", type=float, default=0.4, help="re-audit threshold R")
    ap.add_argument("--views", default="1,2,3", help="the K values")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    args = ap.parse_args()
    bin_dir = os.path.join(os.path.abspath(args.build), "bin")
    visa, sim_bin, gen = (os.path.join(bin_dir, n) for n in
                          ("visa", "visa_vlm_sim", "visa_gen_dataset"))
    for b in (visa, sim_bin, gen):
        if not os.access(b, os.X_OK):
            sys.exit(f"missing {b}: cmake --build {args.build} -j2 --target visa "
                     "visa_vlm_sim_bin visa_gen_dataset")
    ks = [int(k) for k in args.views.split(",")]
    work = tempfile.mkdtemp(prefix="visa-reaudit-")
    try:
        run([gen, "--out", f"{work}/nus", "--scenes", str(args.scenes), "--samples-per-scene",
             str(args.samples), "--seed", str(args.seed), "--no-occupancy"])
        run([visa, "extract", "--dataroot", f"{work}/nus", "--split", "train", "--out",
             f"{work}/crops", "--views", str(max(ks))])
        crops = read_jsonl(f"{work}/crops/manifest.jsonl")
        instances = sum(1 for c in crops if c.get("view_rank", 0) == 0)
        results = []
        for k in ks:
            sim = Sim(sim_bin, work, f"sim{k}", args.seed)
            bank = f"{work}/bank{k}"
            try:
                run([visa, "audit", "--manifest", f"{work}/crops/manifest.jsonl",
                     "--vlm-endpoints", sim.url, "--bank", bank, "--bank-shards", "1", "--vlm-max-in-flight", "16",
                     "--reaudit-below", str(args.below), "--reaudit-max-views", str(k)])
                calls = sim.calls()
            finally:
                sim.stop()
            out = f"{bank}.jsonl"
            run([visa, "export", "--bank", bank, "--out", out])
            chosen = {}
            for rec in read_jsonl(out):
                c = rec["crop"]
                chosen[c.get("instance_key") or c["audit_key"]] = rec
            f = figures(chosen, instances, calls)
            stats = json.loads(run([visa, "stats", "--bank", bank, "--json"]))
            f.update(k=k, below=args.below, stats_reaudits=stats.get("reaudits"))
            results.append(f)
        print(f"re-audits on the synthetic dataset ({args.scenes} scenes x {args.samples} "
              f"samples, seed {args.seed}; {instances} instances, {len(crops)} crops with "
              f"views up to {max(ks)}), R = {args.below}, tau_q = tau_r = {TAU_Q}:")
        print(f"{'K':>3} {'usable audits':>14} {'agreement (usable)':>19} "
              f"{'extra VLM calls / instance':>27}")
        for f in results:
            print(f"{f['k']:>3} {100 * f['usable_share']:>13.1f}% "
                  f"{100 * f['usable_agreement']:>18.1f}% {f['extra_calls_per_instance']:>27.3f}")
        print("visa stats (re-audits): " + "; ".join(
            f"K={f['k']}: usable {(f['stats_reaudits'] or {}).get('usable_after')}, extra calls "
            f"{(f['stats_reaudits'] or {}).get('extra_vlm_calls')}" for f in results))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"bench": "reaudit", "results": results}, fh, indent=2)
    finally:
        if args.keep:
            print(f"work directory: {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
