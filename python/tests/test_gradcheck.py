"""torch.autograd.gradcheck of VisaLoss in double precision: the C++ gradient that backward
scatters equals the numerical derivative of the C++ losses, and voxels the losses do not read
get exactly zero gradient."""

import re

import numpy as np
import pytest
import torch

import synth
import visa
import visa.torch


def _loss(records, **kw):
    return visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc", **kw)


@pytest.mark.parametrize("channels_last", [False, True])
def test_full_jacobian_over_the_touched_voxels(channels_last):
    frames, labels, records = synth.make_scene(n_frames=1, small=True)
    loss_fn = _loss(records, options={"seed": 3, "min_voxels": 2, "max_instance_voxels": 4,
                                       "max_graph_voxels": 2},
                     channels_last=channels_last)
    voxels = loss_fn.touched_voxels(frames[0], labels[0])
    assert 0 < len(voxels) <= 24, "the capped scene touches at most 4 voxels per box"
    x, y, z = np.unravel_index(voxels, synth.GRID.dims)
    gen = torch.Generator().manual_seed(0)
    shape = (1, *synth.GRID.dims, 18) if channels_last else (1, 18, *synth.GRID.dims)
    base = torch.randn(shape, generator=gen, dtype=torch.float64)
    idx = (0, x, y, z) if channels_last else (0, slice(None), x, y, z)
    rows = base[idx].clone()
    if not channels_last:
        rows = rows.T.contiguous()
    rows.requires_grad_(True)

    class Embed(torch.autograd.Function):
        """rows -> the dense logits with those rows in place (written into `base`: no 92 MB
        copy per evaluation); backward reads the rows' gradient back out."""

        @staticmethod
        def forward(ctx, r):
            base[idx] = r if channels_last else r.T
            return base.view(base.shape)

        @staticmethod
        def backward(ctx, g):
            return g[idx] if channels_last else g[idx].T

    def total_of(r):
        return loss_fn(Embed.apply(r), frames, labels)[0]

    assert torch.autograd.gradcheck(total_of, (rows,), eps=1e-6, atol=1e-7, rtol=1e-4)
    parts = loss_fn(base, frames, labels)[1]
    assert all(float(parts[k]) > 0 for k in ("tax", "attr", "graph")), "every loss is exercised"


def test_fast_gradcheck_on_dense_logits_of_two_frames():
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = _loss(records, options={"seed": 5, "max_instance_voxels": 200,
                                       "max_graph_voxels": 80})
    gen = torch.Generator().manual_seed(1)
    logits = torch.randn((2, 18, *synth.GRID.dims), generator=gen, dtype=torch.float64,
                         requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: loss_fn(t, frames, labels)[0], (logits,),
                                    eps=1e-6, atol=1e-8, rtol=1e-5, fast_mode=True)


def test_gradient_is_zero_off_the_touched_voxels_and_mean_over_frames():
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = _loss(records)
    logits = torch.randn((2, 18, *synth.GRID.dims), dtype=torch.float64, requires_grad=True)
    total, parts = loss_fn(logits, frames, labels)
    total.backward()
    reports = loss_fn.last_reports
    assert total.item() == pytest.approx(np.mean([r["total"] for r in reports]), rel=1e-12)
    lam = {"tax": 0.03, "attr": 0.02, "graph": 0.005}
    assert total.item() == pytest.approx(sum(lam[k] * parts[k].item() for k in lam), rel=1e-9)
    for f, r in enumerate(reports):
        touched = np.zeros(synth.GRID.voxel_count, dtype=bool)
        touched[r["voxels"]] = True
        g = logits.grad[f].reshape(18, -1)
        assert torch.count_nonzero(g[:, ~touched]) == 0
        np.testing.assert_allclose(g[:, touched].T.numpy(),
                                   r["grad"][np.argsort(r["voxels"])] / 2, rtol=1e-12)
    assert not parts["tax"].requires_grad


@pytest.mark.parametrize("dtype,channels_last,strided", [
    (torch.float32, False, False), (torch.float32, True, False), (torch.float64, False, False),
    (torch.float32, False, True)])
def test_one_pass_on_cpu_logits_equals_the_two_pass_path_exactly(dtype, channels_last,
                                                                 strided, monkeypatch):
    """CPU logits are read in place in one pass; the two-pass path (gather the touched rows,
    then the losses; what a GPU tensor takes) must give the same losses, reports and gradient
    bit for bit."""
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = _loss(records, options={"max_instance_voxels": 300, "max_graph_voxels": 100},
                    channels_last=channels_last)
    gen = torch.Generator().manual_seed(7)
    shape = (2, *synth.GRID.dims, 18) if channels_last else (2, 18, *synth.GRID.dims)
    logits = torch.randn(shape, generator=gen, dtype=dtype)
    if strided:  # channels first values in a channels-last buffer: a view with odd strides
        logits = logits.permute(0, 2, 3, 4, 1).contiguous().permute(0, 4, 1, 2, 3)
        assert not logits.is_contiguous()
    runs = []
    for one_pass in (True, False):
        monkeypatch.setattr(visa.torch, "_ONE_PASS", one_pass)
        x = logits.detach().clone() if not strided else logits.detach()
        x.requires_grad_(True)
        total, parts = loss_fn(x, frames, labels, seed=11)
        total.backward()
        runs.append((total.item(), {k: v.item() for k, v in parts.items()}, x.grad,
                     loss_fn.last_reports))
    (t1, p1, g1, r1), (t2, p2, g2, r2) = runs
    assert t1 == t2 and p1 == p2 and t1 > 0
    assert torch.equal(g1, g2) and torch.count_nonzero(g1) > 0
    for a, b in zip(r1, r2):
        assert np.array_equal(a["voxels"], b["voxels"]) and np.array_equal(a["grad"], b["grad"])
        assert a["boxes"] == b["boxes"] and a["counts"] == b["counts"]


def test_bad_inputs_raise_naming_the_problem():
    frames, labels, records = synth.make_scene(n_frames=1)
    loss_fn = _loss(records)
    with pytest.raises(ValueError, match=r"got shape \(1, 18, 200, 200, 8\); expected "
                                         r"\(frames\.\.\., C, X, Y, Z\) = \(F, C, 200, 200, 16\)"):
        loss_fn(torch.zeros(1, 18, 200, 200, 8), frames, labels)
    with pytest.raises(ValueError, match="frames: 2 given for 1"):
        loss_fn(torch.zeros(1, 18, 200, 200, 16), frames * 2, labels)
    with pytest.raises(ValueError, match="labels"):
        loss_fn(torch.zeros(1, 18, 200, 200, 16), frames, labels[:, :100])
    bad = torch.zeros(1, 18, 200, 200, 16)
    touched = loss_fn.touched_voxels(frames[0], labels[0])
    x, y, z = np.unravel_index(touched[0], synth.GRID.dims)
    bad[0, 3, x, y, z] = float("nan")
    with pytest.raises(ValueError, match="not finite"):
        loss_fn(bad, frames, labels)
    with pytest.raises(ValueError, match="lambda_tax"):
        visa.options(lambda_tax="big")
    with pytest.raises(ValueError, match="box class 'lorry'"):
        visa.Box(cls="lorry", center=(0, 0, 0), size=(1, 1, 1))
    # Shape errors show the shape given and the layout expected (and the likely fix); unknown
    # names the closest known one.
    with pytest.raises(ValueError, match=r"got shape \(1, 200, 200, 16, 18\).*pass "
                                         r"channels_last=True"):
        loss_fn(torch.zeros(1, 200, 200, 16, 18), frames, labels)
    with pytest.raises(ValueError, match=r"got shape \(18, 200, 200, 16\).*leading 1"):
        loss_fn(torch.zeros(18, 200, 200, 16), frames, labels)
    with pytest.raises(ValueError, match=r"labels: got shape \(1, 200, 100, 16\); expected "
                                         r"\(frames\.\.\., X, Y, Z\) = \(1, 200, 200, 16\)"):
        loss_fn(torch.zeros(1, 18, 200, 200, 16), frames, labels[:, :, :100])
    # An empty batch (torch's own reshape error before).
    with pytest.raises(ValueError, match=r"got shape \(0, 18, 200, 200, 16\), which holds 0 "
                                         r"frames; expected .* F >= 1"):
        loss_fn(torch.zeros(0, 18, 200, 200, 16), [], labels[:0])
    with pytest.raises(ValueError, match="holds 0 frames"):
        loss_fn(torch.zeros(2, 0, 18, 200, 200, 16), [], labels[:0])
    with pytest.raises(ValueError, match="lamda_tax: unknown option \\(did you mean 'lambda_tax'"):
        visa.options(lamda_tax=0.1)
    with pytest.raises(ValueError, match="did you mean 'truck'.*the classes are barrier"):
        visa.Box(cls="truk", center=(0, 0, 0), size=(1, 1, 1))


def test_an_audit_outside_its_ranges_raises_naming_its_key():
    # A reliability of 50 multiplied the loss 55-fold, 1e308 made it infinite: refused instead.
    for field, value in [("visual_reliability", 50.0), ("class_confidence", 1e308)]:
        frames, labels, records = synth.make_scene(n_frames=1)
        records[0]["audit"][field] = value
        key = records[0]["crop"]["audit_key"]
        with pytest.raises(ValueError, match=rf"audit '{re.escape(key)}' .*{field}: .* is "
                                             r"outside \[0, 1\]"):
            _loss(records)(torch.zeros(1, 18, 200, 200, 16), frames, labels)
