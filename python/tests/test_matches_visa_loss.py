"""VisaLoss on dense logits gives the same losses, per-box terms and gradient as the real
`visa loss --input FILE` binary fed each box's matched voxels and their logits (the JSON path
of trainer/loss_json.h, which samples and caps the rows itself)."""

import json
import os
import subprocess

import numpy as np
import pytest
import torch

import synth
import visa
import visa.torch

VISA = os.path.join(os.environ["VISA_BUILD_DIR"], "bin", "visa")

OPTIONS = [
    {"seed": 11},
    # Caps small enough that the voxel, box-sampling and pair paths are all exercised.
    {"seed": 12, "max_instance_voxels": 150, "max_graph_voxels": 60, "max_instance_boxes": 4,
     "max_graph_boxes": 3, "max_graph_pairs": 2},
    {"seed": 13, "reliability_weighting": False, "use_graph": False, "prior": "vlm_audits"},
    {"seed": 14, "prior": "hand_crafted_neighbours"},
]


def run_visa_loss(tmp_path, frame_json):
    path = tmp_path / "frame.json"
    path.write_text(json.dumps(frame_json))
    p = subprocess.run([VISA, "loss", "--in", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.mark.parametrize("opts", OPTIONS, ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()))
def test_values_and_gradient_equal_the_cli(tmp_path, opts):
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc",
                                  options=opts, reduction="sum")
    gen = torch.Generator().manual_seed(opts["seed"])
    logits = torch.randn((2, 18, *synth.GRID.dims), generator=gen, dtype=torch.float64) * 2
    logits.requires_grad_(True)
    total, parts = loss_fn(logits, frames, labels)
    total.backward()

    cli_total = 0.0
    used = 0
    for f, frame in enumerate(frames):
        boxes = []
        for b in frame.boxes:
            v = visa._core.matched_voxels(synth.GRID, labels[f].reshape(-1), b, loss_fn.options)
            x, y, z = np.unravel_index(v, synth.GRID.dims)
            rows = logits.detach()[f][:, x, y, z].T.numpy()
            boxes.append({"box_index": b.box_index, "instance_token": b.instance_token,
                          "class": b.cls, "voxels": v.tolist(), "logits": rows.tolist()})
        out = run_visa_loss(tmp_path, {
            "scene_token": frame.scene_token, "sample_token": frame.sample_token,
            "frame_index": frame.frame_index, "num_classes": 18, "options": opts,
            "boxes": boxes, "audits": records})
        mine = loss_fn.last_reports[f]
        for k in ("tax", "attr", "graph", "total"):
            assert mine[k] == pytest.approx(out["losses"][k], rel=1e-9, abs=1e-12), k
        for k, v in out["counts"].items():
            assert mine["counts"][k] == pytest.approx(v), k
        for mb, cb in zip(mine["boxes"], out["boxes"]):
            # The CLI reports sampling and loss fields only for boxes that reach the losses.
            keys = ("n_inst", "n_graph", "in_tax", "in_attr", "in_graph", "tax_term",
                    "attr_term")
            assert (mb["audit_key"], mb["audited"]) == (cb["audit_key"], cb["audited"])
            for k in keys:
                assert mb[k] == pytest.approx(cb.get(k, 0), rel=1e-9, abs=1e-12), (cb, k)
            used += mb["in_tax"] + mb["in_attr"] + mb["in_graph"]
        cli_grad = {int(g["voxel"]): g["grad"] for g in out.get("voxel_gradient", [])}
        assert set(cli_grad) == set(mine["voxels"].tolist())
        assert cli_grad, "the frame has gradient"
        dense = logits.grad[f].reshape(18, -1)
        for voxel, g in cli_grad.items():
            np.testing.assert_allclose(dense[:, voxel].numpy(), g, rtol=1e-7, atol=1e-13)
        cli_total += out["losses"]["total"]
    assert total.item() == pytest.approx(cli_total, rel=1e-9)
    assert cli_total > 0
    assert used >= 4, "several boxes reach the losses"
