"""The audit sources: an export file (JSONL of audit records) and a real SQLite bank directory
give VisaLoss the same audits, and hence the same losses; bad sources fail naming the problem."""

import json
import os
import subprocess

import pytest
import torch

import synth
import visa
import visa.torch

MAKE_BANK = os.path.join(os.environ["VISA_BUILD_DIR"], "python", "visa_python_make_bank")


def _write_jsonl(path, records):
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def test_export_and_bank_give_the_same_losses(tmp_path):
    frames, labels, records = synth.make_scene(n_frames=2)
    export = tmp_path / "audits.jsonl"
    _write_jsonl(export, records)
    bank_dir = tmp_path / "bank"
    p = subprocess.run([MAKE_BANK, str(bank_dir), "3"], input=export.read_text(),
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert int(p.stdout) == len(records)

    from_file = visa.AuditSource.from_jsonl(export)
    from_bank = visa.AuditSource.from_bank(bank_dir)
    assert from_file.get("bus0")["audit"]["nuScenes_class"] == "truck"
    assert from_file.get("no-such-key") is None

    logits = torch.randn(2, 18, *synth.GRID.dims, dtype=torch.float64)
    a = visa.torch.VisaLoss(from_file)(logits, frames, labels)
    b = visa.torch.VisaLoss(from_bank)(logits, frames, labels)
    assert a[0].item() > 0
    assert a[0].item() == pytest.approx(b[0].item(), rel=1e-12)
    # One batch read of the bank for both frames' keys; the second call is all cache hits.
    assert from_bank.stats()["source_calls"] == 1
    visa.torch.VisaLoss(from_bank)(logits, frames, labels)
    assert from_bank.stats()["source_calls"] == 1 and from_bank.stats()["hits"] > 0
    assert from_bank.get("car0")["audit"]["visual_reliability"] == pytest.approx(0.9)
    # Background prefetch of another frame's keys lands in the cache.
    other = visa.AuditSource.from_bank(bank_dir)
    loss_bank = visa.torch.VisaLoss(other)
    loss_bank.prefetch(frames)
    other.wait_for_prefetches()
    assert other.stats()["prefetched_keys"] >= len(records)
    calls = other.stats()["source_calls"]
    assert loss_bank(logits, frames, labels)[0].item() == pytest.approx(a[0].item(), rel=1e-12)
    assert other.stats()["source_calls"] == calls
    # Without audits nothing is learned: zero loss and no gradient.
    empty = visa.torch.VisaLoss(visa.AuditSource.from_records([]))
    t = logits.clone().requires_grad_(True)
    total, _ = empty(t, frames, labels)
    total.backward()
    assert total.item() == 0 and torch.count_nonzero(t.grad) == 0


def test_dataset_confusion_prior_from_the_export(tmp_path):
    frames, labels, records = synth.make_scene(n_frames=1)
    audits = visa.AuditSource.from_records(records)
    logits = torch.randn(1, 18, *synth.GRID.dims, dtype=torch.float64)
    vlm = visa.torch.VisaLoss(audits)(logits, frames, labels)[0].item()
    prior = visa.torch.VisaLoss(audits, options={"prior": "dataset_confusion"})
    total = prior(logits, frames, labels)[0].item()
    assert total > 0 and total != pytest.approx(vlm)
    bank = tmp_path / "bank"
    export = tmp_path / "a.jsonl"
    _write_jsonl(export, records)
    subprocess.run([MAKE_BANK, str(bank), "1"], input=export.read_text(), check=True,
                   capture_output=True, text=True, timeout=60)
    from_export = visa.torch.VisaLoss(visa.AuditSource.from_jsonl(export),
                                      options={"prior": "dataset_confusion"})
    assert from_export(logits, frames, labels)[0].item() == pytest.approx(total, rel=1e-12)
    with pytest.raises(ValueError, match="export"):
        visa.torch.VisaLoss(visa.AuditSource.from_bank(bank),
                            options={"prior": "dataset_confusion"})(logits, frames, labels)


def test_bad_sources_fail_clearly(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps(synth.audit("k", {"scene": "s", "sample": "t", "index": 0}, "car",
                                          0.9, 0.9)) + "\n{not json\n")
    with pytest.raises(ValueError, match=r"bad.jsonl:2"):
        visa.AuditSource.from_jsonl(bad)
    with pytest.raises(KeyError, match="missing.jsonl"):
        visa.AuditSource.from_jsonl(tmp_path / "missing.jsonl")
    with pytest.raises(KeyError):
        visa.AuditSource.from_bank(tmp_path / "no-bank")
