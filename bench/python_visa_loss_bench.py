#!/usr/bin/env python3
"""VisaLoss benchmark: the cost VISA adds to a PyTorch training step, forward and
backward, on GaussianWorld's shape: ce_input (2, 18, 200, 200, 16) float32 on the CPU (two
supervised layers of one sample), 60 audited boxes of realistic sizes. Prints each figure
beside its target and its floor:

  - the dense gradient: every loss on these logits returns a dense (2, 18, 200, 200, 16)
    gradient; its floor is torch.zeros_like plus one index_put_ of the same values into it,
    measured here on the same tensor beside VisaLoss's backward;
  - VISA's own cost per frame: forward + backward less that floor (paired step by step), per
    frame; its target is at
    most 2x the C++ core's own time per frame (trainer_bench, the same frame shape and boxes),
    given with --core-ms (bench/run passes the figure of the same run).

Times are this thread's CPU time (torch on one thread), as trainer_bench's; the wall time of a
call is printed beside them.

Labels: a uint8 CPU tensor (as here) reaches the C++ core without any copy; other dtypes or
devices are converted once per call (the conversion serves both passes of each frame).

    cmake --build build --target python_visa_loss_bench
    PYTHONPATH=build/python python3 bench/python_visa_loss_bench.py [--core-ms 3.7] [--json F]
"""

import argparse

import math
import os
import random
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python",
                                "tests"))

import numpy as np  # noqa: E402
import torch  # noqa: E402

import synth  # noqa: E402
import visa  # noqa: E402
import visa.torch  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "baselines"))
import figures  # noqa: E402

SHAPES = [("car", 1.9, 4.6, 1.7), ("truck", 2.5, 7.5, 3.0), ("bus", 2.9, 11.0, 3.4),
          ("pedestrian", 0.7, 0.7, 1.8), ("traffic_cone", 0.4, 0.4, 1.0),
          ("barrier", 2.4, 0.6, 1.0)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--core-ms", type=float, help="the C++ core's time per frame (trainer_bench)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--json", help="write the figures here (bench/run's schema)")
    a = ap.parse_args()
    torch.set_num_threads(1)
    rng = random.Random(1)
    labels = np.zeros(synth.GRID.dims, dtype=np.uint8)
    labels[:, :, 1] = 11  # ground
    boxes, records = [], []
    meta = {"scene": "bench", "sample": "bench-0", "index": 0}
    for b in range(60):
        cls, w, l, h = SHAPES[b % len(SHAPES)]
        center = (rng.uniform(-45, 45), rng.uniform(-45, 45), -5 + 1.0 + h / 2)
        yaw = rng.uniform(-math.pi, math.pi)
        synth.fill_box(labels, center, (w, l, h), yaw, synth.label_of(cls))
        tok = f"inst-{b}"
        boxes.append(visa.Box(instance_token=tok, box_index=b, cls=cls, center=center,
                              size=(w, l, h), yaw=yaw))
        other = synth.CLASSES[(synth.CLASSES.index(cls) + 1) % 10]
        records.append(synth.audit(tok, meta, cls, 0.8, 0.7, [(other, 0.2)],
                                   ["vehicle_like"] if b % 2 else ["static_obstacle"]))
    frame = visa.Frame(scene_token="bench", sample_token="bench-0", frame_index=0, boxes=boxes)
    loss_fn = visa.torch.VisaLoss(visa.AuditSource.from_records(records), grid="surroundocc")
    logits = torch.randn(2, 18, *synth.GRID.dims).requires_grad_(True)
    label_t = torch.from_numpy(labels).expand(2, *synth.GRID.dims)
    # This thread's CPU time (torch runs on one thread here), as trainer_bench measures the C++
    # core: on a shared machine wall time also counts the time spent waiting for a core.
    cpu = time.thread_time
    ms, fwd_ms, bwd_ms, floor_ms, wall_ms = [], [], [], [], []
    # Untimed: the rows of the first floor.
    total, _ = loss_fn(logits, [frame, frame], label_t, seed=a.steps)
    total.backward()
    for step in range(a.steps):
        logits.grad = None
        # The floor of the dense gradient, on the same tensor and in the same memory state as
        # the backward below (the last gradient just freed): zeros_like and one index_put_ of as
        # many values as VisaLoss's backward puts (the voxels of both frames of the last call,
        # every channel). Measured while a gradient is still held, it comes out a few ms cheaper.
        index, values = floor_inputs(loss_fn.last_reports, logits)
        t0 = cpu()
        g = torch.zeros_like(logits)
        g.view(logits.shape[0], logits.shape[1], -1).index_put_(index, values)
        floor_ms.append((cpu() - t0) * 1e3)
        del g
        w0 = time.perf_counter()
        t0 = cpu()
        total, parts = loss_fn(logits, [frame, frame], label_t, seed=step)
        t1 = cpu()
        total.backward()
        t2 = cpu()
        wall_ms.append((time.perf_counter() - w0) * 1e3)
        ms.append((t2 - t0) * 1e3)
        fwd_ms.append((t1 - t0) * 1e3)
        bwd_ms.append((t2 - t1) * 1e3)
    rep = loss_fn.last_reports[0]
    print(f"python_visa_loss_bench: ce_input (2, 18, 200, 200, 16) float32 CPU, 60 boxes "
          f"({rep['counts']['tax_boxes']} tax, {rep['counts']['graph_nodes']} graph nodes), "
          f"{len(rep['voxels'])} voxels with gradient per frame, {a.steps} steps")
    p50, fwd, bwd, floor = (statistics.median(x) for x in (ms, fwd_ms, bwd_ms, floor_ms))
    # Paired per step (the floor measured right before that step's call), then the median: the
    # dense gradient's noise (page faults on a shared machine) would swamp a difference of p50s.
    visa_per_frame = statistics.median((t - z) / 2 for t, z in zip(ms, floor_ms))
    load = os.getloadavg()[0]
    print(f"VisaLoss forward + backward, one thread, CPU time: p50 {p50:.1f} ms per call of 2 "
          f"frames (best {min(ms):.1f}, p90 {sorted(ms)[int(len(ms) * 0.9)]:.1f}); forward "
          f"{fwd:.1f} ms, backward {bwd:.1f} ms; wall time p50 {statistics.median(wall_ms):.1f} ms")
    print(f"dense gradient (VisaLoss backward): {bwd:.1f} ms   floor (torch.zeros_like + one "
          f"index_put_, same tensor) {floor:.1f} ms   target: no slower than the floor   "
          f"{'OK' if bwd <= floor * 1.1 + 0.5 else 'MISSED'} (within 10% + 0.5 ms of noise)")
    line = (f"VISA's own cost per frame (forward + backward less the floor, per frame, CPU "
            f"time): {visa_per_frame:.2f} ms")
    if a.core_ms:
        line += (f"   target <= 2x the C++ core's {a.core_ms:.2f} ms = {2 * a.core_ms:.2f} ms   "
                 f"{'OK' if visa_per_frame <= 2 * a.core_ms else 'MISSED'}")
    print(line + f"   [load average {load:.2f}]")
    if a.json:
        fig = figures.Figures("python_visa_loss_bench")
        fig.add("VisaLoss forward + backward per call of 2 frames, p50", p50, "ms")
        fig.add("VisaLoss forward, p50", fwd, "ms")
        fig.add("VisaLoss forward + backward per call of 2 frames, wall time p50",
                statistics.median(wall_ms), "ms")
        fig.add("VisaLoss backward (dense gradient), p50", bwd, "ms")
        fig.add("dense gradient floor: zeros_like + one index_put_, p50", floor, "ms")
        fig.add("VISA's own cost per frame", visa_per_frame, "ms")
        # How far apart two measurements of the same floor are from step to step: a backward
        # within that of the floor is no slower than it (bench/run's tolerance for the row).
        q = statistics.quantiles(floor_ms, n=4)
        fig.add("dense gradient floor, half the interquartile range", (q[2] - q[0]) / 2, "ms")
        fig.add("dense gradient minus floor, paired per step, median",
                statistics.median(b - z for b, z in zip(bwd_ms, floor_ms)), "ms")
        fig.param("voxels_per_frame", len(rep["voxels"]))
        fig.param("load_average", load)
        fig.write(a.json)


def floor_inputs(reports, logits):
    """The index of every row VisaLoss's backward writes into the (frames, classes, voxels)
    view, (frame (M, 1), class (1, C), voxel (M, 1)), the cheapest form of one index_put_ (no
    (M, C) index), and as many values."""
    frame = torch.cat([torch.full((len(r["voxels"]), 1), f, dtype=torch.int64)
                       for f, r in enumerate(reports)])
    voxel = torch.from_numpy(np.concatenate([r["voxels"] for r in reports])).view(-1, 1)
    classes = torch.arange(logits.shape[1]).view(1, -1)
    return (frame, classes, voxel), torch.ones(len(voxel), logits.shape[1], dtype=logits.dtype)


if __name__ == "__main__":
    main()
