#!/usr/bin/python3
"""The PyTorch peer of VisaLoss: the VISA losses as a researcher would write them in vectorized
PyTorch, autograd giving the gradient, on the frame trainer_bench dumps (trainer_bench --dump
DIR). It also documents the math:

  grounding   box b's voxels: the voxel centres inside the box enlarged by box_scale (tested in
              the box's own frame) whose label is the box's class; capped by a seeded sample
  pooling     p_v = softmax(z_v) per voxel, pbar_b = mean of p_v over the box's voxels (pbar_g
              over its first n_graph voxels, for the graph)
  L_tax       sum_b w_b / |T| * CE(t_b, pbar_b[object channels]), t_b = (1 - alpha) onehot(gt)
              + alpha s_b (the audit's class and confusions)
  L_attr      sum_b r_b / |A| * mean_a BCE(u_b,a, u_hat_b,a), u_hat = p_obj M (the class-to-
              attribute matrix), p_obj = pbar's object channels renormalized
  L_graph     over the node pairs (positive: similar attributes or compatible classes; negative:
              dissimilar): sum w_e (1 - rho_e) [positive] + w_e max(0, rho_e - margin)
              [negative], over sum w_e; rho_e the cosine of the two nodes' u_hat
  total       lambda_tax L_tax + lambda_attr L_attr + lambda_graph L_graph

The same seeded samples and caps as trainer/visa_frame.cc (from visa_numpy.py: which voxels and
which pairs never depend on the logits). Before timing it checks that its losses and gradient
equal the C++ ones (float64) and exits 1 when they differ; it then times forward + backward in
float32, as training runs it (the dense gradient that autograd makes included).

    /usr/bin/python3 bench/baselines/visa_torch.py --dump DIR [--iters 10] [--json FILE]
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import figures  # noqa: E402
from detrandom import fnv1a64, mix_seed  # noqa: E402
from visa_numpy import (K_PRIORITY, K_VOXEL, NA, TINY, Frame, graph_edges, sample_voxels,  # noqa: E402
                        select, target)


def ground(f, b, labels, seed):
    """The box's matched voxels by a box test on the voxel centres (torch), then the caps."""
    o = f.o
    size = torch.tensor(b["size"], dtype=torch.float64) * o["box_scale"]
    half = 0.5 * torch.stack([size[1], size[0], size[2]])  # box frame: x length, y width, z height
    c = torch.tensor(b["center"], dtype=torch.float64)
    R = torch.from_numpy(b["R"])
    gmin, vs = torch.from_numpy(f.gmin), torch.from_numpy(f.vs)
    ext = R.abs() @ half
    first = torch.ceil((c - ext - gmin) / vs - 0.5)
    last = torch.floor((c + ext - gmin) / vs - 0.5)
    if not bool((first <= last).all()):
        return None
    dims = torch.from_numpy(f.dims)
    first = first.clamp(min=0).long()
    last = torch.minimum(dims - 1, last.long())
    if bool((first > last).any()):
        return None
    axes = [torch.arange(int(first[a]), int(last[a]) + 1) for a in range(3)]
    centres = torch.stack(torch.meshgrid(*[(ax + 0.5) * vs[a] + gmin[a]
                                           for a, ax in enumerate(axes)], indexing="ij"), -1)
    local = (centres - c) @ R  # R^T (p - c) per voxel centre
    inside = (local.abs() <= half).all(-1)
    sub = labels[axes[0][0]:axes[0][-1] + 1, axes[1][0]:axes[1][-1] + 1,
                 axes[2][0]:axes[2][-1] + 1]
    i, j, k = torch.nonzero(inside & (sub == b["cls"] + 1), as_tuple=True)
    vox = ((i + first[0]) * f.dims[1] + (j + first[1])) * f.dims[2] + (k + first[2])
    if len(vox) < o["min_voxels"] or len(vox) == 0:
        return None
    return sample_voxels(vox.numpy(), o, seed)


class Plan:
    """What does not depend on the logits: each box's target and voxels, the loss sets, the
    graph's edges (grounding included, timed with the losses)."""

    def __init__(self, f):
        o = f.o
        labels = torch.from_numpy(f.labels)
        frame_seed = mix_seed(o["seed"], fnv1a64(f.sample_token))
        self.boxes = []
        for b in f.boxes:
            box_seed = mix_seed(frame_seed, fnv1a64(b["instance_token"]))
            t = target(b, o)
            if not (t["tax"] or t["attr"] or t["graph"]):
                continue
            g = ground(f, b, labels, mix_seed(box_seed, K_VOXEL))
            if g is None:
                continue
            self.boxes.append({"t": t, "vox": g[0], "n_inst": g[1], "n_graph": g[2],
                               "prio": mix_seed(box_seed, K_PRIORITY)})
        inst = select(self.boxes, o["max_instance_boxes"], lambda t: t["tax"] or t["attr"])
        self.tax = [i for i in inst if self.boxes[i]["t"]["tax"]]
        self.attr = [i for i in inst if self.boxes[i]["t"]["attr"]]
        self.nodes = select(self.boxes, o["max_graph_boxes"], lambda t: t["graph"])
        self.edges = None
        if self.nodes:
            self.edges = graph_edges(o, [self.boxes[i]["t"] for i in self.nodes],
                                     [self.boxes[i]["prio"] for i in self.nodes], frame_seed)
        # Rows of every used box, concatenated, and which box (and graph row) each is.
        used = sorted(set(self.tax) | set(self.attr) | set(self.nodes))
        self.slot = {i: n for n, i in enumerate(used)}
        self.rows = torch.from_numpy(np.concatenate([self.boxes[i]["vox"] for i in used]))
        self.owner = torch.cat([torch.full((self.boxes[i]["n_inst"],), n, dtype=torch.long)
                                for n, i in enumerate(used)])
        self.graph_row = torch.cat([torch.arange(self.boxes[i]["n_inst"]) <
                                    self.boxes[i]["n_graph"] for i in used])
        self.n_inst = torch.tensor([self.boxes[i]["n_inst"] for i in used], dtype=torch.float64)
        self.n_graph = torch.tensor([self.boxes[i]["n_graph"] for i in used],
                                    dtype=torch.float64)


def losses(f, plan, logits):
    """(tax, attr, graph, total) as tensors differentiable in logits ((voxels, classes))."""
    o = f.o
    dt = logits.dtype
    ch = torch.tensor(o["object_channels"])
    M = torch.from_numpy(f.M).to(dt)
    B = len(plan.n_inst)
    p = torch.softmax(logits[plan.rows], dim=1)  # (rows, classes)
    pbar = torch.zeros(B, f.nc, dtype=dt).index_add(0, plan.owner, p) / plan.n_inst.to(dt)[:, None]
    pbar_g = torch.zeros(B, f.nc, dtype=dt).index_add(
        0, plan.owner[plan.graph_row], p[plan.graph_row]) / plan.n_graph.to(dt)[:, None]
    zero = torch.zeros((), dtype=dt)

    def obj_probs(pb):
        s = pb[:, ch].sum(1).clamp(min=TINY)
        return pb[:, ch] / s[:, None]

    tax = zero
    if plan.tax:
        T = [plan.boxes[i]["t"] for i in plan.tax]
        tc = torch.tensor(np.array([(1 - o["alpha"]) * np.eye(len(ch))[t["gt"]] + o["alpha"] * t["s"]
                                    for t in T]), dtype=dt)
        w = torch.tensor([t["w_tax"] for t in T], dtype=dt) / len(T)
        pb = pbar[[plan.slot[i] for i in plan.tax]][:, ch].clamp(min=TINY)
        tax = (w * -(tc * pb.log()).sum(1)).sum()
    attr = zero
    if plan.attr:
        A = [plan.boxes[i]["t"] for i in plan.attr]
        u = torch.tensor(np.array([t["u"] for t in A]))
        w = torch.tensor([t["w_attr"] for t in A], dtype=dt) / len(A)
        pobj = obj_probs(pbar[[plan.slot[i] for i in plan.attr]])
        on, off = (pobj @ M).clamp(min=TINY), (pobj @ (1 - M)).clamp(min=TINY)
        attr = (w * -torch.where(u, on.log(), off.log()).sum(1) / NA).sum()
    graph = zero
    if plan.nodes:
        a, b, pos, w = plan.edges
        a, b, pos, w = torch.from_numpy(a), torch.from_numpy(b), torch.from_numpy(pos), \
            torch.from_numpy(w).to(dt)
        if float(w.sum()) > 0:
            u_hat = obj_probs(pbar_g[[plan.slot[i] for i in plan.nodes]]) @ M
            norm = u_hat.norm(dim=1).clamp(min=TINY)
            rho = (u_hat[a] * u_hat[b]).sum(1) / (norm[a] * norm[b])
            graph = (torch.where(pos, w * (1 - rho), zero).sum()
                     + torch.where(~pos & (rho > o["margin"]), w * (rho - o["margin"]),
                                   zero).sum()) / w.sum()
    total = o["lambda_tax"] * tax + o["lambda_attr"] * attr + o["lambda_graph"] * graph
    return tax, attr, graph, total


def step(f, logits):
    """One forward + backward from scratch (grounding included): the losses and the gradient."""
    logits.grad = None
    plan = Plan(f)
    out = losses(f, plan, logits)
    out[3].backward()
    return plan, out


def check(f):
    """Max relative differences from the C++ result in the dump (float64); exits 1 above 1e-9."""
    logits = torch.from_numpy(f.logits.astype(np.float64)).requires_grad_(True)
    plan, out = step(f, logits)
    r = f.result
    counts = {"tax_boxes": len(plan.tax), "attr_boxes": len(plan.attr),
              "graph_nodes": len(plan.nodes)}
    for k, v in counts.items():
        if v != r[k]:
            raise SystemExit(f"visa_torch: {k} {v} != C++ {r[k]}")
    loss_rel = max(abs(float(x) - r[k]) / max(abs(r[k]), 1e-12)
                   for x, k in zip(out, ("tax", "attr", "graph", "total")))
    expected = np.zeros_like(f.logits, dtype=np.float64)
    expected[f.grad_voxels] = f.grad_values
    got = logits.grad.numpy()
    grad_rel = float(np.abs(got - expected).max() / max(np.abs(expected).max(), 1e-300))
    if loss_rel > 1e-9 or grad_rel > 1e-9:
        raise SystemExit(f"visa_torch: values differ from C++: losses rel {loss_rel:.3g}, "
                         f"gradient rel {grad_rel:.3g}")
    return loss_rel, grad_rel


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", required=True, help="directory written by trainer_bench --dump")
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--json", help="write the figures here (bench/run's schema)")
    a = ap.parse_args()
    torch.set_num_threads(1)
    f = Frame(a.dump)
    loss_rel, grad_rel = check(f)
    logits = torch.from_numpy(f.logits).requires_grad_(True)  # float32, as in training
    voxels = torch.from_numpy(f.grad_voxels)
    ones = torch.ones(len(voxels), f.nc)
    # This thread's CPU time (torch on one thread), as the C++ core's and VisaLoss's are timed.
    cpu = time.thread_time
    total_ms, less_floor = [], []
    for _ in range(a.iters + 1):
        # The dense gradient's floor on the same tensor, in the same memory state as the step's
        # backward (the last gradient just freed), as python_visa_loss_bench measures it:
        # zeros_like and one index_put_ of the touched rows.
        logits.grad = None
        t0 = cpu()
        g = torch.zeros_like(logits)
        g.index_put_((voxels,), ones)
        t1 = cpu()
        del g
        t2 = cpu()
        step(f, logits)
        t3 = cpu()
        total_ms.append((t3 - t2) * 1e3)
        less_floor.append((t3 - t2 - (t1 - t0)) * 1e3)
    ms, own = statistics.median(total_ms[1:]), statistics.median(less_floor[1:])
    print(f"visa_torch: {len(f.boxes)} boxes, equal to C++ (losses rel {loss_rel:.1e}, gradient "
          f"rel {grad_rel:.1e}); forward + backward p50 {ms:.2f} ms CPU time per frame (float32, "
          f"one thread, grounding and the dense gradient included), {own:.2f} ms less the dense "
          f"gradient's floor")
    if a.json:
        fig = figures.Figures("visa_torch")
        fig.add("forward + backward per frame, p50", ms, "ms")
        fig.add("forward + backward per frame less the dense-gradient floor, p50", own, "ms")
        fig.param("boxes", len(f.boxes))
        fig.param("max_rel_diff_losses", loss_rel)
        fig.param("max_rel_diff_gradient", grad_rel)
        fig.write(a.json)


if __name__ == "__main__":
    main()
