"""A small CPU training loop: a model trained on the VISA loss alone lowers it, with a fresh
voxel sample every step (seed=step), through the standard optimizer path."""

import os

import numpy as np
import torch

import synth
import visa
import visa.torch


def test_loss_decreases_over_a_short_training_run():
    torch.manual_seed(0)
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc")
    features = torch.randn(2, 6, *synth.GRID.dims)
    model = torch.nn.Conv3d(6, 18, kernel_size=1)
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    history = []
    for step in range(20):
        opt.zero_grad()
        total, parts = loss_fn(model(features), frames, torch.from_numpy(labels), seed=step)
        total.backward()
        opt.step()
        history.append((total.item(), {k: v.item() for k, v in parts.items()}))
    first, last = history[0], history[-1]
    assert first[0] > 0
    assert last[0] < 0.6 * first[0], [h[0] for h in history]
    assert last[1]["tax"] < first[1]["tax"]
    assert last[1]["attr"] < first[1]["attr"]
    assert all(p.grad is not None and torch.count_nonzero(p.grad) > 0 for p in model.parameters())


def test_seed_changes_the_sample_and_the_same_seed_repeats_it():
    frames, labels, records = synth.make_scene(n_frames=1)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc",
                                  options=visa.options(max_instance_voxels=50, max_graph_voxels=20))
    a = loss_fn.touched_voxels(frames[0], labels[0], seed=1)
    b = loss_fn.touched_voxels(frames[0], labels[0], seed=1)
    c = loss_fn.touched_voxels(frames[0], labels[0], seed=2)
    assert a.tolist() == b.tolist()
    assert sorted(a.tolist()) != sorted(c.tolist())


def test_without_a_seed_every_call_draws_a_fresh_sample():
    frames, labels, records = synth.make_scene(n_frames=1)
    capped = visa.options(max_instance_voxels=50, max_graph_voxels=20)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc",
                                  options=capped)
    draws = [loss_fn.touched_voxels(frames[0], labels[0]).tolist() for _ in range(4)]
    seeds = set()
    for _ in range(4):
        loss_fn.touched_voxels(frames[0], labels[0])
        seeds.add(loss_fn.last_seed)
    assert len(seeds) == 4
    assert len({tuple(d) for d in draws}) > 1, "the same voxels were drawn at every call"
    # torch's generator decides the fresh seeds: a run repeats under torch.manual_seed.
    torch.manual_seed(5)
    a = loss_fn.touched_voxels(frames[0], labels[0]).tolist()
    torch.manual_seed(5)
    assert loss_fn.touched_voxels(frames[0], labels[0]).tolist() == a
    # A seed for every call, here or in the options, fixes the sample.
    fixed = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc",
                                options=capped, seed=7)
    assert (fixed.touched_voxels(frames[0], labels[0]).tolist()
            == fixed.touched_voxels(frames[0], labels[0]).tolist())
    assert fixed.last_seed == 7
    in_options = visa.torch.VisaLoss(
        visa.AuditSource.from_records(records), grid="surroundocc",
        options=visa.options(max_instance_voxels=50, max_graph_voxels=20, seed=7))
    assert (in_options.touched_voxels(frames[0], labels[0]).tolist()
            == fixed.touched_voxels(frames[0], labels[0]).tolist())


def test_graphs_alive_at_once_keep_their_own_gradients():
    # VisaLoss reuses its buffers from call to call; two calls whose graphs are both alive (a
    # second forward before the first backward, or a retained graph) must not share them.
    frames, labels, records = synth.make_scene(n_frames=2)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc")
    lab = torch.from_numpy(labels)

    def grad_of(logits, seed):
        x = logits.clone().requires_grad_(True)
        loss_fn(x, frames, lab, seed=seed)[0].backward()
        return x.grad

    torch.manual_seed(3)
    a = torch.randn(2, 18, *synth.GRID.dims)
    b = torch.randn(2, 18, *synth.GRID.dims)
    alone_a, alone_b = grad_of(a, 1), grad_of(b, 2)
    xa, xb = a.clone().requires_grad_(True), b.clone().requires_grad_(True)
    ta = loss_fn(xa, frames, lab, seed=1)[0]
    tb = loss_fn(xb, frames, lab, seed=2)[0]  # before ta's backward
    (2 * ta).backward(retain_graph=True)
    tb.backward()
    assert torch.equal(xa.grad, 2 * alone_a)
    assert torch.equal(xb.grad, alone_b)
    xa.grad = None
    ta.backward()  # the retained graph, after another call used the buffers
    assert torch.equal(xa.grad, alone_a)
    assert torch.count_nonzero(alone_a) > 0 and not torch.equal(alone_a, alone_b)


def test_steady_state_forward_takes_no_fresh_memory():
    # Fresh megabytes cost page faults (~10 us a page on a virtual machine: more than the losses
    # of a frame). A training loop keeps the last step's loss alive while the next forward runs;
    # the gradient rows of each frame (megabytes here) must still come from reused buffers.
    import math
    import random
    import resource

    rng = random.Random(2)
    labels = np.zeros((2, *synth.GRID.dims), dtype=np.uint8)
    boxes, records = [], []
    meta = {"scene": "s", "sample": "big", "index": 0}
    for b in range(24):
        center = (rng.uniform(-40, 40), rng.uniform(-40, 40), -3.3)
        yaw = rng.uniform(-math.pi, math.pi)
        for f in range(2):
            synth.fill_box(labels[f], center, (2.9, 11.0, 3.4), yaw, synth.label_of("bus"))
        boxes.append(visa.Box(instance_token=f"bus-{b}", box_index=b, cls="bus", center=center,
                              size=(2.9, 11.0, 3.4), yaw=yaw))
        records.append(synth.audit(f"bus-{b}", meta, "bus", 0.8, 0.7, [("truck", 0.2)],
                                   ["vehicle_like"]))
    frame = visa.Frame(scene_token="s", sample_token="big", frame_index=0, boxes=boxes)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc")
    logits = torch.randn(2, 18, *synth.GRID.dims, requires_grad=True)
    lab = torch.from_numpy(labels)
    faults = []
    for step in range(8):
        logits.grad = None
        before = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
        total, _ = loss_fn(logits, [frame, frame], lab, seed=step)
        faults.append(resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - before)
        total.backward()
    rows = sum(len(r["voxels"]) for r in loss_fn.last_reports)
    assert rows * 18 * 8 > 2_000_000, "megabytes of gradient rows per step"
    # Pages of 4 KB; the rows alone are ~500, and without the pools a step takes ~2,000. Under
    # AddressSanitizer (the CI tree preloads its runtime) freed memory sits in a quarantine
    # before reuse, so a steady step still touches ~180 fresh pages there.
    asan = "asan" in os.path.basename(os.environ.get("LD_PRELOAD", ""))
    assert max(faults[4:]) < (400 if asan else 50), faults
