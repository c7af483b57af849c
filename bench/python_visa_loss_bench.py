#!/usr/bin/env python3
"""VisaLoss benchmark: the cost VISA adds to a PyTorch training step, forward and
backward, on GaussianWorld's shape: ce_input (2, 18, 200, 200, 16) float32 on the CPU (two
supervised layers of one sample), 60 audited boxes of realistic sizes. Prints each figure
beside its target.

    cmake --build build --target python_visa_loss_bench
"""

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

SHAPES = [("car", 1.9, 4.6, 1.7), ("truck", 2.5, 7.5, 3.0), ("bus", 2.9, 11.0, 3.4),
          ("pedestrian", 0.7, 0.7, 1.8), ("traffic_cone", 0.4, 0.4, 1.0),
          ("barrier", 2.4, 0.6, 1.0)]


def main():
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
    ms, zero_ms = [], []
    for step in range(30):
        logits.grad = None
        t0 = time.perf_counter()
        total, parts = loss_fn(logits, [frame, frame], label_t, seed=step)
        total.backward()
        ms.append((time.perf_counter() - t0) * 1e3)
        # What any loss on these logits pays too (cross-entropy included): the dense gradient.
        t0 = time.perf_counter()
        torch.zeros_like(logits)
        zero_ms.append((time.perf_counter() - t0) * 1e3)
    ms.sort()
    rep = loss_fn.last_reports[0]
    print(f"python_visa_loss_bench: ce_input (2, 18, 200, 200, 16) float32 CPU, 60 boxes "
          f"({rep['counts']['tax_boxes']} tax, {rep['counts']['graph_nodes']} graph nodes), "
          f"{len(rep['voxels'])} voxels with gradient per frame")
    p50 = statistics.median(ms)
    dense = statistics.median(zero_ms)
    visa_per_frame = (p50 - dense) / 2
    load = os.getloadavg()[0]
    print(f"VisaLoss forward + backward, one thread: p50 {p50:.1f} ms per call of 2 frames "
          f"(best {ms[0]:.1f}, p90 {ms[int(len(ms) * 0.9)]:.1f}), of which the dense zero "
          f"gradient {dense:.1f} ms (no target: every loss on these logits pays it)")
    print(f"VISA's own cost per frame (grounding, 2 passes of the C++ core, gather, scatter): "
          f"{visa_per_frame:.1f} ms   target <= 20 ms   "
          f"{'OK' if visa_per_frame <= 20 else 'MISSED'}   [load average {load:.2f}]")


if __name__ == "__main__":
    main()
