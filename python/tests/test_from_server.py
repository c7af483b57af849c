"""Audits from a running audit server, end to end: `visa audit` fills a bank from the VLM
simulator (painted crops), a real `visa serve` serves it over loopback gRPC with reader tokens,
and Python reads it through AuditSource.from_server (the C++ fetcher) and the plain gRPC
client. What Python gets equals what the bank holds (`visa get`, from_bank), missing keys are
reported, a bad token or address fails with a clear exception, and VisaLoss computed on the
served audits equals VisaLoss on the bank's."""

import json
import os
import signal
import subprocess
import time

import grpc
import numpy as np
import pytest
import torch

import synth
import visa
import visa.torch
from visa.client import Client, to_dict

BUILD = os.environ["VISA_BUILD_DIR"]
VISA = os.path.join(BUILD, "bin", "visa")
SIM = os.path.join(BUILD, "bin", "visa_vlm_sim")
MAKE_BANK = os.path.join(BUILD, "python", "visa_python_make_bank")
CROPS = 12
READER = "py-reader-token-4c1e9b"
WRITER = "py-writer-token-77ad02"

# Box sizes (w, l, h) per class, about nuScenes' means.
SIZES = {"barrier": (2.5, 0.6, 1.0), "bicycle": (0.6, 1.8, 1.3), "bus": (2.9, 11.0, 3.5),
         "car": (1.9, 4.6, 1.7), "construction_vehicle": (2.8, 6.4, 3.2),
         "motorcycle": (0.8, 2.1, 1.5), "pedestrian": (0.7, 0.7, 1.8),
         "traffic_cone": (0.5, 0.5, 1.1), "trailer": (2.9, 12.0, 3.9), "truck": (2.5, 7.0, 2.9)}


def _start(argv, log_path):
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=open(log_path, "w"))


def _wait_port(proc, port_file, log_path, what):
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if os.path.exists(port_file) and open(port_file).read().strip():
            return int(open(port_file).read())
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    raise AssertionError(f"{what} did not start:\n{open(log_path).read()}")


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    d = tmp_path_factory.mktemp("from-server")
    p = subprocess.run([MAKE_BANK, "--painted-manifest", str(d / "crops"), str(CROPS)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    manifest = p.stdout.strip()
    crops = [json.loads(line) for line in open(manifest)]

    # The bank, generated for real: `visa audit` against the simulator over loopback HTTP.
    sim_log = str(d / "sim.stderr")
    sim = _start([SIM, "--port", "0", "--port-file", str(d / "sim.port"), "--seed", "3",
                  "--log", str(d / "sim.jsonl")], sim_log)
    try:
        sim_port = _wait_port(sim, str(d / "sim.port"), sim_log, "visa_vlm_sim")
        p = subprocess.run([VISA, "audit", "--manifest", manifest, "--vlm",
                            f"http://127.0.0.1:{sim_port}/v1", "--model",
                            "Qwen/Qwen3-VL-8B-Instruct", "--bank", str(d / "bank"),
                            "--inflight", "8", "--bank-shards", "1"], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
    finally:
        _stop(sim)

    (d / "reader.tokens").write_text(f"# reader tokens\n{READER}\n")
    (d / "writer.tokens").write_text(f"{WRITER}\n")
    serve_log = str(d / "serve.log")
    server = _start([VISA, "serve", "--server-listen", "127.0.0.1:0", "--server-port-file",
                     str(d / "serve.port"), "--bank-dir", str(d / "bank"),
                     "--auth-reader-tokens-file", str(d / "reader.tokens"),
                     "--auth-writer-tokens-file", str(d / "writer.tokens")], serve_log)
    try:
        port = _wait_port(server, str(d / "serve.port"), serve_log, "visa serve")
        yield {"dir": d, "address": f"127.0.0.1:{port}", "crops": crops,
               "keys": [c["audit_key"] for c in crops], "bank": str(d / "bank")}
    finally:
        _stop(server)


def _visa_get(bank, key):
    p = subprocess.run([VISA, "get", key, "--bank", bank, "--json"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_records_equal_the_banks_and_missing_keys_are_reported(served, monkeypatch):
    keys = served["keys"]
    source = visa.AuditSource.from_server(served["address"],
                                          token_file=served["dir"] / "reader.tokens")
    assert source.origin == served["address"]
    missing = source.fetch(keys[:5] + ["no-such-instance"] + keys[5:] + ["another-missing"])
    assert missing == ["no-such-instance", "another-missing"]
    assert source.stats()["source_calls"] == 1, "one batch for the whole request"
    bank = visa.AuditSource.from_bank(served["bank"])
    statuses = set()
    for k in keys:
        got = source.get(k)
        assert got is not None, k
        assert got == bank.get(k)
        assert got == _visa_get(served["bank"], k)
        assert got["crop"]["audit_key"] == k and got["model"] == "Qwen/Qwen3-VL-8B-Instruct"
        statuses.add(got["status"])
    assert statuses & {"valid", "repaired"}, "the simulator's answers were stored as audits"
    assert source.get("no-such-instance") is None
    # The token from $VISA_TOKEN when none is given; a dataset prior needs an export.
    monkeypatch.setenv("VISA_TOKEN", READER)
    env_source = visa.AuditSource.from_server(served["address"])
    assert env_source.get(keys[0]) == bank.get(keys[0])
    with pytest.raises(ValueError, match="export"):
        env_source.dataset_prior(visa.options())


def test_the_training_view_keeps_what_losses_read(served):
    keys = served["keys"]
    bank = visa.AuditSource.from_bank(served["bank"])
    slim = visa.AuditSource.from_server(served["address"], token=READER, view="training")
    assert slim.fetch(keys) == []
    for k in keys:
        got, want = slim.get(k), bank.get(k)
        assert got["audit"]["nuScenes_class"] == want["audit"]["nuScenes_class"]
        assert got["audit"]["class_confidence"] == want["audit"]["class_confidence"]
        assert got["audit"]["visual_reliability"] == want["audit"]["visual_reliability"]
        assert got["status"] == want["status"]
        assert got["crop"]["audit_key"] == k
        assert got["crop"]["sample_token"] == want["crop"]["sample_token"]
        assert want["raw_response"] and not got["raw_response"], "the raw answer is left out"
        assert got["model"] == "" and want["model"]
    with pytest.raises(ValueError, match="view"):
        visa.AuditSource.from_server(served["address"], token=READER, view="everything")
    with Client(served["address"], token=READER) as c:
        full, _ = c.batch_get_audits(keys)
        training, missing = c.batch_get_audits(keys, view="training")
        assert missing == []
        assert [r.crop.audit_key for r in training] == keys
        assert all(not r.raw_response and r.status == f.status for r, f in zip(training, full))
        assert sum(r.ByteSize() for r in training) * 4 < sum(f.ByteSize() for f in full)
        with pytest.raises(ValueError, match="view"):
            c.batch_get_audits(keys, view="everything")


def test_bad_token_or_address_fails_clearly(served, tmp_path, monkeypatch):
    addr = served["address"]
    monkeypatch.delenv("VISA_TOKEN", raising=False)
    with pytest.raises(PermissionError, match=rf"audit server {addr}: UNAUTHENTICATED: unknown"):
        visa.AuditSource.from_server(addr, token="not-a-token")
    with pytest.raises(PermissionError, match="UNAUTHENTICATED: missing 'authorization"):
        visa.AuditSource.from_server(addr)
    # Without the check at open, the first fetch (here, inside VisaLoss) raises the same.
    unchecked = visa.AuditSource.from_server(addr, token="not-a-token", check=False)
    frames, labels = _frames(served["crops"])
    with pytest.raises(PermissionError, match="UNAUTHENTICATED: unknown token"):
        visa.torch.VisaLoss(unchecked)(torch.zeros(len(frames), 18, *synth.GRID.dims), frames,
                                       labels)
    assert "not-a-token" not in str(pytest.raises(PermissionError, unchecked.fetch, ["k"]).value)
    empty = tmp_path / "empty.tokens"
    empty.write_text("# no token here\n\n")
    with pytest.raises(ValueError, match="token_file: .*empty.tokens holds no token"):
        visa.AuditSource.from_server(addr, token_file=empty)
    with pytest.raises(ValueError, match="address: expected host:port, got 'localhost'"):
        visa.AuditSource.from_server("localhost", token=READER)
    with pytest.raises(ConnectionError, match="audit server 127.0.0.1:1: UNAVAILABLE"):
        visa.AuditSource.from_server("127.0.0.1:1", token=READER, timeout=3)
    with pytest.raises(ValueError, match="timeout"):
        visa.AuditSource.from_server(addr, token=READER, timeout=0)


def _frames(crops):
    """Two frames whose boxes are the audited crops' instances (class = annotation class), each
    filled with its class in the labels, plus one box without an audit."""
    per_frame = (len(crops) + 1) // 2
    frames, labels = [], np.zeros((2, *synth.GRID.dims), dtype=np.uint8)
    for f in range(2):
        boxes = []
        chosen = crops[f * per_frame:(f + 1) * per_frame] + [
            {"instance_token": f"unaudited-{f}", "annotation_class": "car"}]
        for b, c in enumerate(chosen):
            cls = c["annotation_class"]
            center = (-36.0 + 12.0 * (b % 7), -30.0 + 20.0 * (b // 7) + 5 * f, -0.5)
            synth.fill_box(labels[f], center, SIZES[cls], 0.4 * b, synth.label_of(cls))
            boxes.append(visa.Box(instance_token=c["instance_token"], box_index=b, cls=cls,
                                  center=center, size=SIZES[cls], yaw=0.4 * b))
        frames.append(visa.Frame(scene_token="scene-py", sample_token=f"sample-{f}",
                                 frame_index=f, boxes=boxes))
    return frames, labels


def test_visa_loss_on_served_audits_equals_the_banks(served):
    frames, labels = _frames(served["crops"])
    served_source = visa.AuditSource.from_server(served["address"], token=READER)
    on_server = visa.torch.VisaLoss(served_source, grid="surroundocc")
    on_bank = visa.torch.VisaLoss(visa.AuditSource.from_bank(served["bank"]), grid="surroundocc")
    gen = torch.Generator().manual_seed(4)
    logits = torch.randn((2, 18, *synth.GRID.dims), generator=gen, dtype=torch.float64)
    a = logits.clone().requires_grad_(True)
    b = logits.clone().requires_grad_(True)
    total_a, parts_a = on_server(a, frames, labels, seed=9)
    total_b, parts_b = on_bank(b, frames, labels, seed=9)
    total_a.backward()
    total_b.backward()
    assert total_a.item() > 0
    assert total_a.item() == pytest.approx(total_b.item(), rel=1e-12)
    for k in ("tax", "attr", "graph"):
        assert parts_a[k].item() == pytest.approx(parts_b[k].item(), rel=1e-12, abs=1e-15), k
    assert torch.count_nonzero(a.grad) > 0
    assert torch.equal(a.grad, b.grad)
    audited = [r["audited"] for rep in on_server.last_reports for r in rep["boxes"]]
    assert sum(audited) == len(served["crops"]) and audited.count(False) == 2
    # One BatchGetAudits for both frames; the next batch prefetched in the background is then
    # served from the cache.
    assert served_source.stats()["source_calls"] == 1
    fresh = visa.AuditSource.from_server(served["address"], token=READER)
    loss = visa.torch.VisaLoss(fresh, grid="surroundocc")
    loss.prefetch(frames)
    fresh.wait_for_prefetches()
    calls = fresh.stats()["source_calls"]
    assert fresh.stats()["prefetched_keys"] == len(served["crops"]) + 2
    assert loss(logits, frames, labels, seed=9)[0].item() == pytest.approx(total_b.item(),
                                                                          rel=1e-12)
    assert fresh.stats()["source_calls"] == calls


def test_python_grpc_client_reads_the_same_audits(served):
    keys = served["keys"]
    bank = visa.AuditSource.from_bank(served["bank"])
    with Client(served["address"], token=READER) as c:
        r = c.get_audit(keys[2])
        want = bank.get(keys[2])
        assert r.crop.audit_key == keys[2]
        assert r.raw_response == want["raw_response"]
        assert to_dict(r)["status"] == "AUDIT_STATUS_" + want["status"].upper()
        if want["audit"]["nuScenes_class"] is not None:
            assert (to_dict(r.audit)["object_class"] ==
                    "OBJECT_CLASS_" + want["audit"]["nuScenes_class"].upper())
        assert r.audit.HasField("confidence") == (want["audit"]["class_confidence"] is not None)
        assert c.get_audit("no-such-instance") is None
        found, missing = c.batch_get_audits(["no-such-instance"] + keys[::-1])
        assert [f.crop.audit_key for f in found] == keys[::-1]
        assert missing == ["no-such-instance"]
        assert [f.raw_response for f in found] == [bank.get(k)["raw_response"]
                                                   for k in keys[::-1]]
        stats = c.stats()
        assert stats.done == len(keys) and stats.pending == 0
        assert stats.audited_instances == len(keys)
        assert c.progress().done == len(keys)
        version = c.version()
        printed = subprocess.run([VISA, "version"], capture_output=True, text=True, check=True)
        assert printed.stdout.startswith(f"visa {version['version']} (git {version['git_revision']})")
        assert f"SQLite  {version['sqlite_version']}" in printed.stdout
    with Client(served["address"], token="not-a-token") as c:
        with pytest.raises(grpc.RpcError) as e:
            c.batch_get_audits(keys)
        assert e.value.code() == grpc.StatusCode.UNAUTHENTICATED
