"""A real audit service for the Python tests: `visa audit` fills a bank from the VLM simulator
(painted crops), then `visa serve` serves it over loopback gRPC with reader and writer tokens.
Used by test_from_server.py, test_client.py, test_ddp.py and test_pip_install.py.

    with serving.served_bank(tmp_dir) as s:   # s["address"], s["keys"], s["crops"], s["bank"]
        ...

generating_server is a `visa serve` on an empty bank that audits, against the simulator, the
crops `submit(s)` sends it (test_audits_arriving.py).
"""

import contextlib
import json
import os
import signal
import subprocess
import time

import numpy as np

BUILD = os.environ["VISA_BUILD_DIR"]
VISA = os.path.join(BUILD, "bin", "visa")
SIM = os.path.join(BUILD, "bin", "visa_vlm_sim")
MAKE_BANK = os.path.join(BUILD, "python", "visa_python_make_bank")
READER = "py-reader-token-4c1e9b"
WRITER = "py-writer-token-77ad02"
ADMIN = "py-admin-token-0b51e8"

# Box sizes (w, l, h) per class, about nuScenes' means.
SIZES = {"barrier": (2.5, 0.6, 1.0), "bicycle": (0.6, 1.8, 1.3), "bus": (2.9, 11.0, 3.5),
         "car": (1.9, 4.6, 1.7), "construction_vehicle": (2.8, 6.4, 3.2),
         "motorcycle": (0.8, 2.1, 1.5), "pedestrian": (0.7, 0.7, 1.8),
         "traffic_cone": (0.5, 0.5, 1.1), "trailer": (2.9, 12.0, 3.9), "truck": (2.5, 7.0, 2.9)}


def start(argv, log_path):
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=open(log_path, "w"))


def wait_port(proc, port_file, log_path, what):
    """The port a child wrote to `port_file` (polled, no sleep-based assertion)."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if os.path.exists(port_file) and open(port_file).read().strip():
            return int(open(port_file).read())
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    raise AssertionError(f"{what} did not start:\n{open(log_path).read()}")


def stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def served_bank(d, crops=12):
    """A bank of `crops` audits made by `visa audit` against the simulator, served by `visa
    serve` in directory `d` (a pathlib.Path); yields the address, the crops, their keys, the
    bank directory and the token files."""
    manifest, records = _painted_manifest(d, crops)
    sim_log = str(d / "sim.stderr")
    sim = start([SIM, "--port", "0", "--port-file", str(d / "sim.port"), "--seed", "3",
                 "--log", str(d / "sim.jsonl")], sim_log)
    try:
        sim_port = wait_port(sim, str(d / "sim.port"), sim_log, "visa_vlm_sim")
        p = subprocess.run([VISA, "audit", "--manifest", manifest, "--vlm-endpoints",
                            f"http://127.0.0.1:{sim_port}/v1", "--vlm-model",
                            "Qwen/Qwen3-VL-8B-Instruct", "--bank", str(d / "bank"),
                            "--vlm-max-in-flight", "8", "--bank-shards", "1"],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
    finally:
        stop(sim)
    _write_tokens(d)
    s = {"dir": d, "crops": records, "keys": [c["audit_key"] for c in records],
         "bank": str(d / "bank"), "reader_tokens": str(d / "reader.tokens")}
    s["server"], port = _serve(d, "127.0.0.1:0")
    try:
        s["address"] = f"127.0.0.1:{port}"
        yield s
    finally:
        stop(s["server"])


def _write_tokens(d):
    (d / "reader.tokens").write_text(f"# reader tokens\n{READER}\n")
    (d / "writer.tokens").write_text(f"{WRITER}\n")
    (d / "admin.tokens").write_text(f"{ADMIN}\n")


def _painted_manifest(d, crops):
    """A manifest of `crops` painted crops in d/crops: (its path, its records)."""
    p = subprocess.run([MAKE_BANK, "--painted-manifest", str(d / "crops"), str(crops)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    manifest = p.stdout.strip()
    return manifest, [json.loads(line) for line in open(manifest)]


@contextlib.contextmanager
def generating_server(d, crops=8, latency_ms=20):
    """`visa serve` in directory `d` on a new empty bank (one shard), auditing against the VLM
    simulator (answers after `latency_ms`) whatever is submitted; yields the address, the bank
    directory, and the manifest and keys of `crops` painted crops not yet submitted."""
    manifest, records = _painted_manifest(d, crops)
    _write_tokens(d)
    sim_log = str(d / "sim.stderr")
    sim = start([SIM, "--port", "0", "--port-file", str(d / "sim.port"), "--seed", "3",
                 "--latency-ms", str(latency_ms)], sim_log)
    try:
        sim_port = wait_port(sim, str(d / "sim.port"), sim_log, "visa_vlm_sim")
        server, port = _serve(d, "127.0.0.1:0", ["--bank-shards", "1", "--vlm-endpoints",
                                                 f"http://127.0.0.1:{sim_port}/v1"])
        try:
            yield {"dir": d, "address": f"127.0.0.1:{port}", "bank": str(d / "bank"),
                   "manifest": manifest, "keys": [c["audit_key"] for c in records],
                   "server": server}
        finally:
            stop(server)
    finally:
        stop(sim)


def submit(s):
    """`visa submit` of s's manifest to s's server with the writer token; returns at once
    after the crops are queued (the server audits them afterwards)."""
    p = subprocess.run([VISA, "submit", "--server", s["address"], "--token-file",
                        str(s["dir"] / "writer.tokens"), "--manifest", s["manifest"]],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr


def _serve(d, listen, extra=()):
    """`visa serve` of d's bank listening on `listen`: (the process, its port)."""
    serve_log = str(d / "serve.log")
    port_file = d / "serve.port"
    if port_file.exists():
        port_file.unlink()
    server = start([VISA, "serve", "--server-listen", listen, "--server-port-file",
                    str(port_file), "--bank", str(d / "bank"),
                    "--auth-reader-tokens-file", str(d / "reader.tokens"),
                    "--auth-writer-tokens-file", str(d / "writer.tokens"),
                    "--auth-admin-tokens-file", str(d / "admin.tokens"), *extra], serve_log)
    return server, wait_port(server, str(port_file), serve_log, "visa serve")


def stop_server(s):
    """SIGTERMs the server of served_bank's `s` and waits until it has exited."""
    stop(s["server"])
    assert s["server"].returncode == 0, open(s["dir"] / "serve.log").read()


def restart_server(s):
    """A new `visa serve` of the same bank on the same address, after stop_server(s)."""
    s["server"], _ = _serve(s["dir"], s["address"])


def frames_of(crops, visa, synth, unaudited="unaudited"):
    """Two frames whose boxes are the audited crops' instances (class = annotation class), each
    filled with its class in the labels, plus one box without an audit (instance token
    f"{unaudited}-{frame}")."""
    per_frame = (len(crops) + 1) // 2
    frames, labels = [], np.zeros((2, *synth.GRID.dims), dtype=np.uint8)
    for f in range(2):
        boxes = []
        chosen = crops[f * per_frame:(f + 1) * per_frame] + [
            {"instance_token": f"{unaudited}-{f}", "annotation_class": "car"}]
        for b, c in enumerate(chosen):
            cls = c["annotation_class"]
            center = (-36.0 + 12.0 * (b % 7), -30.0 + 20.0 * (b // 7) + 5 * f, -0.5)
            synth.fill_box(labels[f], center, SIZES[cls], 0.4 * b, synth.label_of(cls))
            boxes.append(visa.Box(instance_token=c["instance_token"], box_index=b, cls=cls,
                                  center=center, size=SIZES[cls], yaw=0.4 * b))
        frames.append(visa.Frame(scene_token="scene-py", sample_token=f"sample-{f}",
                                 frame_index=f, boxes=boxes))
    return frames, labels
