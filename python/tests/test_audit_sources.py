"""The audit sources: an export file (JSONL of audit records) and a real SQLite bank directory
give VisaLoss the same audits, and hence the same losses; bad sources fail naming the problem."""

import json
import os
import subprocess
import warnings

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
    assert repr(from_file) == f"<visa.AuditSource export '{export}', {len(records)} records>"
    assert repr(from_bank) == f"<visa.AuditSource bank '{bank_dir}'>"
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
    assert from_bank.stats()["source_calls"] == 1 and from_bank.stats()["cache_hits"] > 0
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
    # Without audits nothing is learned: zero loss and no gradient, and a warning that says so.
    empty = visa.torch.VisaLoss(visa.AuditSource.from_records([]))
    t = logits.clone().requires_grad_(True)
    with pytest.warns(visa.VisaZeroLossWarning,
                      match=r"no VISA loss used any of the 12 boxes.*no_audit"):
        total, _ = empty(t, frames, labels)
    total.backward()
    assert total.item() == 0 and torch.count_nonzero(t.grad) == 0
    box = empty.last_reports[0]["boxes"][0]
    assert box["not_used"] == {"tax": "no_audit", "attr": "no_audit", "graph": "no_audit"}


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
    with pytest.raises(FileNotFoundError, match="missing.jsonl"):
        visa.AuditSource.from_jsonl(tmp_path / "missing.jsonl")
    with pytest.raises(FileNotFoundError, match="no-bank"):
        visa.AuditSource.from_bank(tmp_path / "no-bank")


def test_the_wrong_kind_of_path_says_what_it_is_and_what_to_call(tmp_path):
    _, _, records = synth.make_scene(n_frames=1)
    export = tmp_path / "audits.jsonl"
    _write_jsonl(export, records)
    bank = tmp_path / "bank"
    subprocess.run([MAKE_BANK, str(bank), "2"], input=export.read_text(), check=True,
                   capture_output=True, text=True, timeout=60)
    with pytest.raises(ValueError, match=r"bank.* is an audit bank directory.*from_bank"):
        visa.AuditSource.from_jsonl(bank)
    shard = next(bank.glob("shard-*.sqlite"))
    with pytest.raises(ValueError, match=r"one shard file of an audit bank.*from_bank"):
        visa.AuditSource.from_jsonl(shard)
    with pytest.raises(ValueError, match=r"one shard file.*its directory"):
        visa.AuditSource.from_bank(shard)
    with pytest.raises(ValueError, match=r"audits.jsonl is a file \(an audit export\).*from_jsonl"):
        visa.AuditSource.from_bank(export)
    crops = tmp_path / "crops"
    crops.mkdir()
    crop = {"audit_key": "k", "image_path": "k.jpg", "scene_token": "s", "frame_index": 0}
    (crops / "manifest.jsonl").write_text(json.dumps(crop) + "\n")
    with pytest.raises(ValueError, match=r"is a crop manifest.*visa submit"):
        visa.AuditSource.from_jsonl(crops / "manifest.jsonl")
    with pytest.raises(ValueError, match=r"is a crop directory.*visa audit"):
        visa.AuditSource.from_jsonl(crops)
    with pytest.raises(ValueError, match=r"is a crop manifest"):
        visa.AuditSource.from_bank(crops / "manifest.jsonl")
    with pytest.raises(ValueError, match=r"crops is a crop directory.*not an audit bank"):
        visa.AuditSource.from_bank(crops)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"empty is a directory without bank shards"):
        visa.AuditSource.from_bank(tmp_path / "empty")


def test_zero_losses_warn_with_their_reason():
    frames, labels, records = synth.make_scene(n_frames=1)
    audits = visa.AuditSource.from_records(records)
    logits = torch.randn(1, 18, *synth.GRID.dims, dtype=torch.float64)
    # Labels and boxes of the SurroundOcc grid read as Occ3D (same 200x200x16 shape): no box
    # finds a voxel of its class where the Occ3D grid puts it.
    wrong = visa.torch.VisaLoss(audits, grid="occ3d")
    with pytest.warns(visa.VisaZeroLossWarning, match=r"no_class_voxels.*occ3d grid"):
        total, _ = wrong(logits, frames, labels)
    assert total.item() == 0
    # A user who wants it fatal makes it an error.
    with warnings.catch_warnings():
        warnings.simplefilter("error", visa.VisaZeroLossWarning)
        with pytest.raises(visa.VisaZeroLossWarning):
            wrong(logits, frames, labels)
    assert issubclass(visa.VisaZeroLossWarning, UserWarning)
    # Boxes far outside the grid: the share outside and the grid are named.
    far, far_labels, far_records = synth.make_scene(n_frames=2, shift=100.0)
    lost = visa.torch.VisaLoss(visa.AuditSource.from_records(far_records))
    with pytest.warns(visa.VisaZeroLossWarning) as caught:
        lost(logits, far[1:], far_labels[1:])
    text = " | ".join(str(w.message) for w in caught)
    assert "100% of the 6 boxes given lie outside the surroundocc grid" in text, text
    assert "[-50, -50, -5] to [50, 50, 3] m, LIDAR_TOP frame" in text, text
    assert "outside_grid" in text, text
    assert lost.last_reports[0]["boxes"][0]["outside_grid"] is True
    # A healthy call says nothing; a share of used boxes persistently below the bar does, once
    # per `warn_every` calls.
    healthy = visa.torch.VisaLoss(audits, warn_every=2, warn_below_share=0.9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", visa.VisaZeroLossWarning)
        healthy(logits, frames, labels)
    with pytest.warns(visa.VisaZeroLossWarning, match=r"over the last 2 calls the VISA losses "
                                                      r"used 10 of 12 boxes \(83%, below 90%\)"):
        healthy(logits, frames, labels)
    reasons = {r for b in healthy.last_reports[0]["boxes"] for r in b["not_used"].values()}
    assert "no_audit" in reasons and "q_below_tau_q" in reasons, reasons


def test_exact_zeros_of_no_boxes_and_zero_lambdas_warn():
    frames, labels, records = synth.make_scene(n_frames=1)
    audits = visa.AuditSource.from_records(records)
    logits = torch.randn(1, 18, *synth.GRID.dims, dtype=torch.float64)
    empty = visa.Frame(scene_token="s", sample_token="no-boxes", frame_index=0, boxes=[])
    with pytest.warns(visa.VisaZeroLossWarning, match=r"no box in the 1 frame\(s\) given "
                                                      r"\(boxes=\[\]\)"):
        total, _ = visa.torch.VisaLoss(audits)(logits, [empty], labels)
    assert total.item() == 0
    off = visa.options(lambda_tax=0, lambda_attr=0, lambda_graph=0)
    with pytest.warns(visa.VisaZeroLossWarning, match=r"lambda_tax, lambda_attr and lambda_graph "
                                                      r"are all 0.*the paper's: lambda_tax="):
        visa.torch.VisaLoss(audits, options=off)
    with warnings.catch_warnings():
        warnings.simplefilter("error", visa.VisaZeroLossWarning)
        visa.torch.VisaLoss(audits, options=visa.options(lambda_tax=0))  # one still counts


def test_the_wrong_kind_of_frames_names_what_to_pass():
    frames, labels, records = synth.make_scene(n_frames=1)
    loss = visa.torch.VisaLoss(visa.AuditSource.from_records(records))
    logits = torch.randn(1, 18, *synth.GRID.dims, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"frames: got one visa.Frame; pass a list of visa.Frame"
                                         r".*\[frame\] for a single frame"):
        loss(logits, frames[0], labels)
    with pytest.raises(ValueError, match=r"frames\[0\]: got a sample token \('sample-0'\), not a "
                                         r"visa.Frame; pass a list of visa.Frame"):
        loss(logits, ["sample-0"], labels)
    with pytest.raises(ValueError, match=r"frames: got a string"):
        loss(logits, "sample-0", labels)
    with pytest.raises(ValueError, match=r"frames: got a dict of 1 entries"):
        loss(logits, {"t": frames[0]}, labels)


def test_options_fields_are_attributes():
    o = visa.options(lambda_tax=0.05, use_graph=False)
    assert o.lambda_tax == 0.05 and o.use_graph is False
    assert visa.options().lambda_attr == json.loads(o.to_json())["lambda_attr"]
    assert repr(o) == "Options(lambda_tax=0.05, use_graph=False)"
    with pytest.raises(AttributeError, match=r"visa.Options has no field 'lambda_tx'; its "
                                             r"fields: .*lambda_tax"):
        o.lambda_tx
