"""Audits from a running audit server, end to end: `visa audit` fills a bank from the VLM
simulator (painted crops), a real `visa serve` serves it over loopback gRPC with reader tokens,
and Python reads it through AuditSource.from_server (the C++ fetcher) and the plain gRPC
client. What Python gets equals what the bank holds (`visa get`, from_bank), missing keys are
reported, a bad token or address fails with a clear exception, and VisaLoss computed on the
served audits equals VisaLoss on the bank's."""

import json
import subprocess
import threading
import time

import pytest
import torch

import serving
import synth
import visa
import visa.torch
from serving import READER, VISA
from visa.client import Client, to_dict


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serving.served_bank(tmp_path_factory.mktemp("from-server")) as s:
        yield s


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
        assert set(got) == {"crop", "audit", "status"}, "only the training view's fields"
        assert set(got["crop"]) == {"audit_key", "instance_token", "scene_token", "sample_token",
                                    "frame_index", "box_index", "annotation_class"}
        assert "reason" not in got["audit"] and "reason" in want["audit"]
        assert want["raw_response"] and want["model"]
    assert repr(slim) == f"<visa.AuditSource server (training view) '{served['address']}'>"
    assert slim.kind == "server (training view)"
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


def _losses(source, crops, steps, before_step=lambda step: None):
    """A loss loop of `steps` batches; each batch has boxes of its own without an audit, so that
    each one asks the server (the audited instances are cached after the first)."""
    loss = visa.torch.VisaLoss(source, grid="surroundocc")
    out = []
    for step in range(steps):
        before_step(step)
        frames, labels = serving.frames_of(crops, visa, synth, unaudited=f"step{step}")
        gen = torch.Generator().manual_seed(step)
        logits = torch.randn((2, 18, *synth.GRID.dims), generator=gen, dtype=torch.float64)
        total, parts = loss(logits, frames, labels, seed=step)
        out.append((total.item(), parts["tax"].item(), parts["attr"].item(),
                    parts["graph"].item()))
    return out


def test_a_server_restart_under_a_loss_loop_leaves_its_losses_unchanged(tmp_path, capfd):
    with serving.served_bank(tmp_path) as s:
        want = _losses(visa.AuditSource.from_server(s["address"], token=READER), s["crops"], 6)
        assert want[0][0] > 0
        reached, down, result = threading.Event(), threading.Event(), {}

        def before_step(step):
            if step == 3:  # the server goes away between batches 2 and 3
                reached.set()
                assert down.wait(120)

        def loop():
            try:
                source = visa.AuditSource.from_server(s["address"], token=READER)
                result["losses"] = _losses(source, s["crops"], 6, before_step)
            except BaseException as e:  # handed to the test's thread
                result["error"] = e

        t = threading.Thread(target=loop)
        t.start()
        assert reached.wait(120), result
        serving.stop_server(s)  # SIGTERM: drains and exits
        capfd.readouterr()
        down.set()
        # Batch 3's fetch finds no server: it says so once, and waits.
        err, deadline = "", time.monotonic() + 60
        while "unreachable" not in err and t.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
            err += capfd.readouterr().err
        assert "unreachable" in err, (err, result)
        serving.restart_server(s)
        t.join(180)
        assert not t.is_alive()
        assert "error" not in result, result["error"]
        assert result["losses"] == want
        err += capfd.readouterr().err
        assert err.count(f"audit server {s['address']} unreachable (UNAVAILABLE") == 1, err
        assert "retrying for up to 120.0 s" in err
        assert err.count(f"audit server {s['address']} reachable again after") == 1, err


def test_retries_end_after_retry_timeout(monkeypatch):
    monkeypatch.setenv("VISA_TOKEN", READER)
    gone = visa.AuditSource.from_server("127.0.0.1:1", check=False, retry_timeout=0.3)
    with pytest.raises(ConnectionError, match=r"UNAVAILABLE: still unreachable after 0.3 s of "
                                              r"retries \(raise retry_timeout"):
        gone.fetch(["k"])
    at_once = visa.AuditSource.from_server("127.0.0.1:1", check=False, retry_timeout=0)
    with pytest.raises(ConnectionError, match="UNAVAILABLE") as e:
        at_once.fetch(["k"])
    assert "retries" not in str(e.value)
    with pytest.raises(ValueError, match="retry_timeout"):
        visa.AuditSource.from_server("127.0.0.1:1", check=False, retry_timeout=-1)


def _frames(crops):
    return serving.frames_of(crops, visa, synth)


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
        with pytest.raises(visa.Unauthenticated) as e:
            c.batch_get_audits(keys)
        assert e.value.code == "UNAUTHENTICATED" and e.value.server_message == "unknown token"
