#!/usr/bin/python3
"""Where a crop's CPU goes in audit generation: runs `visa audit` (one process) or `visa serve` +
`visa submit` on synthetic crops against the cheap simulator (hashed answers, no JPEG decoding)
under `perf record --call-graph dwarf`, sorts every sample by the phase its call stack is in
and prints each phase's share and microseconds of CPU per crop.

    cmake --build build -j2 --target bench_tools
    bench/profile_generation.py [--path audit|serve] [--crops 6000] [--latency-ms 0] \
        [--build build] [--keep DIR]

The phases (first match from the innermost of these frames outward wins, so the image check
inside the intake counts as the image check): image check (libjpeg, ValidateCropImage), crop
hash (FNV-1a), canonicalize, request body (base64 + JSON), HTTP (the VLM client's libcurl
loop), queue insert (Bank::Enqueue, with the image bytes for `visa serve`), lease
(Bank::LeasePending, reading a stored image), commit (Bank::CommitAudits, deleting the stored
image), crop file read (`visa audit` reads each file when queued and again when sent), gRPC
(the runtime and the SubmitCrops handler), process start (the dynamic loader), kernel and
other. Needs perf (Debian's linux-perf) and a kernel that lets this user profile.
"""

import argparse
import collections
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# (phase, substrings of a frame's symbol). Checked per frame from the innermost outward; the
# first frame that matches any phase decides the sample.
PHASES = [
    ("image check (libjpeg entropy decode, header walk)",
     ["CheckJpegDecodes", "CheckPngDecodes", "ValidateCropImage", "jpeg_", "decode_mcu"]),
    ("crop hash (FNV-1a)", ["Fnv1a64"]),
    ("canonicalize", ["Canonicalize"]),
    ("request body (base64 + JSON)", ["BuildChatBody", "Base64Encode"]),
    ("answer parse (chat completion JSON)", ["ParseChatCompletion"]),
    ("queue insert (Bank::Enqueue)", ["Bank::Enqueue"]),
    ("lease (Bank::LeasePending)", ["LeasePending"]),
    ("commit (Bank::CommitAudits)", ["CommitAudits", "MarkFailed"]),
    ("crop file read", ["ReadRegularFile", "ReadQueuedCropFile"]),
    ("HTTP (libcurl loop)", ["VlmClient::Loop", "CurlEvents", "curl_multi", "Curl_"]),
    ("gRPC (runtime, SubmitCrops)", ["grpc", "SubmitCrops", "protobuf"]),
    ("manifest read (JSON)", ["ReadManifest", "CropRecordFromJson"]),
    ("process start (dynamic loader)", ["_dl_", "dl_main", "_dl_start"]),
]


def log(msg):
    print(f"profile_generation: {msg}", file=sys.stderr, flush=True)


def wait_file(path, proc, timeout=30):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise SystemExit(f"{proc.args[0]} exited {proc.returncode}")
        if os.path.exists(path) and open(path).read().strip():
            return open(path).read().strip()
        time.sleep(0.02)
    raise SystemExit(f"nothing in {path} after {timeout} s")


def make_crops(build, work, n):
    nus, crops = os.path.join(work, "nus"), os.path.join(work, "crops")
    subprocess.run([os.path.join(build, "bin/visa_gen_dataset"), "--out", nus, "--scenes", "2",
                    "--samples-per-scene", "10", "--seed", "7", "--no-occupancy"], check=True,
                   stdout=subprocess.DEVNULL)
    subprocess.run([os.path.join(build, "bin/visa"), "extract", "--dataroot", nus, "--version",
                    "v1.0-trainval", "--split", "train", "--out", crops, "--threads", "2"],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(os.path.join(crops, "manifest.jsonl")) as f:
        base = [json.loads(line) for line in f if line.strip()]
    path = os.path.join(crops, f"manifest-{n}.jsonl")
    with open(path, "w") as f:
        for i in range(n):
            c = dict(base[i % len(base)])
            c["audit_key"] = c["instance_token"] = f"prof-{i:07d}"
            f.write(json.dumps(c) + "\n")
    return path


def classify(script_out):
    """{phase: samples} from `perf script` output (blank-line separated samples)."""
    counts = collections.Counter()
    frames = []

    def done():
        if not frames:
            return
        phase = None
        for sym in frames[1:]:  # frames[0] is the sample's header line
            for name, keys in PHASES:
                if any(k in sym for k in keys):
                    phase = name
                    break
            if phase:
                break
        if phase is None:
            head = frames[1] if len(frames) > 1 else ""
            phase = "kernel (syscalls, scheduling)" if "[kernel" in head else "other"
        counts[phase] += 1

    for line in script_out.splitlines():
        if not line.strip():
            done()
            frames = []
        else:
            frames.append(line.strip())
    done()
    return counts


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--path", choices=["audit", "serve"], default="audit")
    ap.add_argument("--crops", type=int, default=6000)
    ap.add_argument("--latency-ms", type=int, default=0)
    ap.add_argument("--inflight", type=int, default=64)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--keep", help="keep the work files (crops, perf data) in this directory")
    a = ap.parse_args()
    if shutil.which("perf") is None:
        raise SystemExit("profile_generation: perf not found (apt-get install linux-perf)")
    build = os.path.abspath(a.build)
    work = a.keep or tempfile.mkdtemp(prefix="visa-profile-")
    os.makedirs(work, exist_ok=True)
    log(f"work dir {work}; making {a.crops} crop records")
    manifest = make_crops(build, work, a.crops)
    port_file = os.path.join(work, "sim.port")
    sim = subprocess.Popen([os.path.join(build, "bin/visa_vlm_sim"), "--port", "0",
                            "--port-file", port_file, "--latency-ms", str(a.latency_ms),
                            "--threads", "320", "--answer-mode", "hash"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    data = os.path.join(work, "perf.data")
    procs = []
    try:
        url = f"http://127.0.0.1:{wait_file(port_file, sim)}/v1"
        visa = os.path.join(build, "bin/visa")
        perf = ["perf", "record", "-q", "-F", "499", "--call-graph", "dwarf,16384", "-o", data]
        t0 = time.perf_counter()
        if a.path == "audit":
            cmd = perf + ["--", visa, "audit", "--manifest", manifest, "--vlm-endpoints", url,
                          "--bank", os.path.join(work, "bank"),
                          "--vlm-max-in-flight", str(a.inflight),
                          "--bank-shards", "4"]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        else:
            tokens = {}
            for role in ("reader", "writer"):
                tokens[role] = os.path.join(work, f"{role}.tokens")
                with open(tokens[role], "w") as f:
                    f.write(f"profile-{role}-{os.getpid():016d}\n")
            serve_port = os.path.join(work, "serve.port")
            serve = subprocess.Popen(
                [visa, "serve", "--bank", os.path.join(work, "bank"), "--bank-shards", "4",
                 "--auth-reader-tokens-file", tokens["reader"], "--auth-writer-tokens-file",
                 tokens["writer"], "--vlm-endpoints", url, "--vlm-max-in-flight",
                 str(a.inflight), "--server-listen", "127.0.0.1:0", "--server-port-file",
                 serve_port, "--server-log-level", "warn"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            procs.append(serve)
            server = f"127.0.0.1:{wait_file(serve_port, serve)}"
            # The server and the submit process, both profiled (perf follows both pids).
            rec = subprocess.Popen(perf + ["-p", str(serve.pid)], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
            time.sleep(0.5)
            sub_data = data + ".submit"
            subprocess.run(perf[:-1] + [sub_data, "--", visa, "submit", "--server", server,
                                        "--token-file", tokens["writer"], "--manifest",
                                        manifest], check=True, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            subprocess.run([visa, "progress", "--server", server, "--token-file",
                            tokens["reader"], "--interval-ms", "100"], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            rec.send_signal(signal.SIGINT)
            rec.wait()
        wall = time.perf_counter() - t0
    finally:
        for p in procs:
            p.send_signal(signal.SIGTERM)
            p.wait()
        sim.send_signal(signal.SIGTERM)
        sim.wait()
    counts = collections.Counter()
    for d in [data] + ([data + ".submit"] if a.path == "serve" else []):
        out = subprocess.run(["perf", "script", "-i", d, "-F", "comm,tid,ip,sym"],
                             capture_output=True, text=True).stdout
        counts.update(classify(out))
    total = sum(counts.values())
    if total == 0:
        raise SystemExit("profile_generation: perf recorded no samples (is perf_event_paranoid "
                         "too high? try: sysctl kernel.perf_event_paranoid=1)")
    cpu_s = total / 499  # samples at 499 Hz of CPU time
    what = "visa audit" if a.path == "audit" else "visa serve + visa submit"
    print(f"{what}: {a.crops} crops, {a.latency_ms} ms simulated latency, {a.inflight} in "
          f"flight, {wall:.2f} s; {total} samples = about {cpu_s:.2f} CPU s, "
          f"{1e6 * cpu_s / a.crops:.0f} us per crop")
    print(f"{'phase':52s} {'share':>7s} {'us/crop':>8s}")
    for phase, n in counts.most_common():
        print(f"{phase:52s} {100 * n / total:6.1f}% {1e6 * n / 499 / a.crops:8.1f}")
    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
