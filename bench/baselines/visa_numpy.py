#!/usr/bin/python3
"""Baseline for bench/run: VISA's grounding, three losses and sparse gradient for one dense frame
in numpy, as a researcher would write it from the paper, on the frame trainer_bench dumps
(trainer_bench --dump DIR). The same computation as trainer/visa_frame.cc (grounding, the same
seeded samples and caps, L_tax, L_attr, L_graph, d(total)/d(logit)); before timing it checks
that its losses and gradient equal the C++ ones within tolerance, so the comparison is honest.

    /usr/bin/python3 bench/baselines/visa_numpy.py --dump DIR [--iters 20] [--json FILE]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from detrandom import DetRandom, fnv1a64, mix64_array, mix_seed  # noqa: E402
import figures  # noqa: E402

TINY = 1e-300
K_PRIORITY, K_VOXEL = 1, 2
NC_OBJ, NA = 10, 10


class Frame:
    """The dumped frame: grid, labels, logits, boxes and their audits, options."""

    def __init__(self, d):
        meta = json.load(open(os.path.join(d, "frame.json")))
        g = meta["grid"]
        self.dims = np.array(g["dims"])
        self.gmin = np.array(g["min"], dtype=np.float64)
        self.vs = np.array(g["voxel_size"], dtype=np.float64)
        self.nc = meta["classes"]
        self.labels = np.fromfile(os.path.join(d, "labels.u8"), dtype=np.uint8).reshape(self.dims)
        self.logits = np.fromfile(os.path.join(d, "logits.f32"),
                                  dtype=np.float32).reshape(-1, self.nc)
        self.M = np.array(meta["matrix"], dtype=np.float64)
        self.o = meta["options"]
        self.sample_token = meta["sample_token"]
        self.boxes = meta["boxes"]
        for b in self.boxes:
            b["R"] = np.array(b["rotation_colmajor"], dtype=np.float64).reshape(3, 3).T
        self.result = meta["result"]
        self.grad_voxels = np.fromfile(os.path.join(d, "grad_voxels.i64"), dtype=np.int64)
        self.grad_values = np.fromfile(os.path.join(d, "grad_values.f64"),
                                       dtype=np.float64).reshape(-1, self.nc)


def target(b, o):
    """The box's teacher signal after the paper's filters (trainer/box_target.cc)."""
    a = b["audit"]
    q, r = a["confidence"], a["reliability"]
    t = {"gt": b["cls"], "vlm": a["cls"], "conf": [c for c, _ in a["confusions"]]}
    reliable = r >= o["tau_r"]
    t["tax"] = reliable and q >= o["tau_q"]
    if t["tax"]:
        s = np.zeros(NC_OBJ)
        s[a["cls"]] += q
        for c, g in a["confusions"]:
            s[c] += g
        t["s"] = s / s.sum() if s.sum() > 0 else np.eye(NC_OBJ)[a["cls"]]
        t["w_tax"] = r * max(q, o["q_weight_floor"])
    t["u"] = np.array(a["attributes"], dtype=bool)
    t["attr"] = reliable
    t["w_attr"] = r
    t["graph"] = reliable and bool(t["u"].any())
    t["r_graph"] = r
    return t


def ground(f, b, seed):
    """Matched voxels of a box (enlarged by box_scale, same class label), capped and sampled."""
    o = f.o
    size = np.array(b["size"]) * o["box_scale"]
    half = 0.5 * np.array([size[1], size[0], size[2]])  # box frame: x length, y width, z height
    c, R = np.array(b["center"]), b["R"]
    ext = np.abs(R) @ half
    lo, hi = c - ext, c + ext
    first = np.ceil((lo - f.gmin) / f.vs - 0.5)
    last = np.floor((hi - f.gmin) / f.vs - 0.5)
    if not np.all(first <= last):
        return None
    first = np.maximum(first, 0).astype(int)
    last = np.minimum(f.dims - 1, last).astype(int)
    if np.any(first > last):
        return None
    ii, jj, kk = [np.arange(first[a], last[a] + 1) for a in range(3)]
    centers = [(ix + 0.5) * f.vs[a] + f.gmin[a] for a, ix in enumerate((ii, jj, kk))]
    px, py, pz = np.meshgrid(*centers, indexing="ij")
    p = np.stack([px - c[0], py - c[1], pz - c[2]], axis=-1)
    local = p @ R  # R^T (p - c) for each voxel
    inside = np.all(np.abs(local) <= half, axis=-1)
    sub = f.labels[first[0]:last[0] + 1, first[1]:last[1] + 1, first[2]:last[2] + 1]
    keep = inside & (sub == b["cls"] + 1)
    i, j, k = np.nonzero(keep)
    vox = ((i + first[0]) * f.dims[1] + (j + first[1])) * f.dims[2] + (k + first[2])
    if len(vox) < o["min_voxels"] or len(vox) == 0:
        return None
    return sample_voxels(vox, o, seed)


def sample_voxels(vox, o, seed):
    """The matched voxels (ascending) capped as trainer/grounding.cc caps them: a seeded partial
    shuffle when there are more than the graph cap. (voxels, n_inst, n_graph)."""
    n = len(vox)
    cap_inst = max(o["max_instance_voxels"], 1)
    cap_graph = max(min(o["max_graph_voxels"], cap_inst), 1)
    if n > cap_graph:
        vox = vox.tolist()
        rng = DetRandom(seed)
        for a in range(min(n, cap_inst)):
            if a >= n - 1:
                break
            s = a + rng.below(n - a)
            vox[a], vox[s] = vox[s], vox[a]
        vox = np.array(vox[:cap_inst], dtype=np.int64)
    return vox, len(vox), min(len(vox), cap_graph)


def select(boxes, cap, eligible):
    """Indices of the boxes whose target is eligible, the cap lowest priorities, in order."""
    idx = [i for i, b in enumerate(boxes) if eligible(b["t"])]
    idx.sort(key=lambda i: boxes[i]["prio"])  # stable, like std::stable_sort
    return idx[:max(cap, 0)]


def graph_edges(o, targets, prio, frame_seed):
    """The scene graph's edges between nodes with these targets and priorities: (a, b, positive,
    weight) arrays, after the pair cap; which pairs are edges never depends on the logits."""
    n = len(targets)
    U = np.array([t["u"] for t in targets], dtype=np.float64)
    r = np.array([t["r_graph"] for t in targets])
    inter = U @ U.T
    card = U.sum(axis=1)
    uni = card[:, None] + card[None, :] - inter
    jac = np.where(uni == 0, 0.0, inter / np.where(uni == 0, 1, uni))
    vlm = np.array([t["vlm"] for t in targets])
    conf = np.zeros((n, NC_OBJ), dtype=bool)
    for k, t in enumerate(targets):
        conf[k, t["conf"]] = True
    compat = (vlm[:, None] == vlm[None, :]) | conf[np.arange(n)[None, :], vlm[:, None]] \
        | conf[np.arange(n)[:, None], vlm[None, :]]
    a_idx, b_idx = np.triu_indices(n, k=1)
    ja, co = jac[a_idx, b_idx], compat[a_idx, b_idx]
    pos = (ja >= o["jaccard_pos"]) | co
    neg = ~pos & (ja <= o["jaccard_neg"]) & ~co
    valid = pos | neg
    a_idx, b_idx, pos = a_idx[valid], b_idx[valid], pos[valid]
    prio = np.array(prio, dtype=np.uint64)
    pa, pb = prio[a_idx], prio[b_idx]
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    inner = mix64_array(lo ^ mix64_array(hi))  # MixSeed(min, max)
    epr = mix64_array(np.uint64(frame_seed) ^ mix64_array(inner))
    if len(epr) > max(o["max_graph_pairs"], 0):
        keep = np.argsort(epr, kind="stable")[:max(o["max_graph_pairs"], 0)]
        a_idx, b_idx, pos = a_idx[keep], b_idx[keep], pos[keep]
    return a_idx, b_idx, pos, np.minimum(r[a_idx], r[b_idx])


def compute(f):
    """Losses and the sparse gradient of the frame: (losses dict, voxels, values)."""
    o = f.o
    ch = np.array(o["object_channels"])
    M, notM = f.M, 1.0 - f.M
    frame_seed = mix_seed(o["seed"], fnv1a64(f.sample_token))
    boxes = []
    for b in f.boxes:
        box_seed = mix_seed(frame_seed, fnv1a64(b["instance_token"]))
        t = target(b, o)
        if not (t["tax"] or t["attr"] or t["graph"]):
            continue
        g = ground(f, b, mix_seed(box_seed, K_VOXEL))
        if g is None:
            continue
        vox, n_inst, n_graph = g
        z = f.logits[vox].astype(np.float64)
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=1, keepdims=True)
        boxes.append({"t": t, "vox": vox, "n_inst": n_inst, "n_graph": n_graph, "p": p,
                      "prio": mix_seed(box_seed, K_PRIORITY),
                      "pbar": p.mean(axis=0), "pbar_g": p[:n_graph].mean(axis=0),
                      "g_inst": np.zeros(f.nc), "g_graph": np.zeros(f.nc), "used": False})

    def obj_probs(pbar):
        s = max(pbar[ch].sum(), TINY)
        return pbar[ch] / s, s

    out = {"tax": 0.0, "attr": 0.0, "graph": 0.0}
    inst = select(boxes, o["max_instance_boxes"], lambda t: t["tax"] or t["attr"])
    tax_set = [i for i in inst if boxes[i]["t"]["tax"]]
    attr_set = [i for i in inst if boxes[i]["t"]["attr"]]
    for i in tax_set:
        b, t = boxes[i], boxes[i]["t"]
        b["used"] = True
        scale = t["w_tax"] / len(tax_set)
        tc = (1 - o["alpha"]) * np.eye(NC_OBJ)[t["gt"]] + o["alpha"] * t["s"]
        nz = tc != 0
        pb = np.maximum(b["pbar"][ch], TINY)
        out["tax"] += scale * -(tc[nz] * np.log(pb[nz])).sum()
        b["g_inst"][ch[nz]] += o["lambda_tax"] * scale * (-tc[nz] / pb[nz])
    for i in attr_set:
        b, t = boxes[i], boxes[i]["t"]
        b["used"] = True
        p, s = obj_probs(b["pbar"])
        on, off = np.maximum(p @ M, TINY), np.maximum(p @ notM, TINY)
        u = t["u"]
        out["attr"] += t["w_attr"] / len(attr_set) * -np.where(u, np.log(on), np.log(off)).sum() / NA
        d_on = np.where(u, -1.0 / (NA * on), 0.0)
        d_off = np.where(u, 0.0, -1.0 / (NA * off))
        dp = M @ d_on + notM @ d_off
        scale = o["lambda_attr"] * t["w_attr"] / len(attr_set)
        b["g_inst"][ch] += scale * (dp - dp @ p) / s

    nodes = select(boxes, o["max_graph_boxes"], lambda t: t["graph"])
    counts = {"pos": 0, "neg": 0}
    if nodes:
        for i in nodes:
            boxes[i]["used"] = True
        P = np.array([obj_probs(boxes[i]["pbar_g"])[0] for i in nodes])
        S = np.array([obj_probs(boxes[i]["pbar_g"])[1] for i in nodes])
        U_hat = P @ M
        norm = np.maximum(np.sqrt((U_hat ** 2).sum(axis=1)), TINY)
        a_idx, b_idx, pos, w = graph_edges(o, [boxes[i]["t"] for i in nodes],
                                           [boxes[i]["prio"] for i in nodes], frame_seed)
        z = w.sum()
        if z > 0:
            rho = (U_hat[a_idx] * U_hat[b_idx]).sum(axis=1) / (norm[a_idx] * norm[b_idx])
            hinge = ~pos & (rho > o["margin"])
            out["graph"] = (np.where(pos, w * (1 - rho), 0).sum()
                            + np.where(hinge, w * (rho - o["margin"]), 0).sum()) / z
            d_rho = np.where(pos, -w / z, np.where(hinge, w / z, 0.0))
            counts = {"pos": int(pos.sum()), "neg": int((~pos).sum())}
            nxy = (norm[a_idx] * norm[b_idx])[:, None]
            du = np.zeros_like(U_hat)
            np.add.at(du, a_idx, d_rho[:, None] * (U_hat[b_idx] / nxy
                                                   - (rho / norm[a_idx] ** 2)[:, None] * U_hat[a_idx]))
            np.add.at(du, b_idx, d_rho[:, None] * (U_hat[a_idx] / nxy
                                                   - (rho / norm[b_idx] ** 2)[:, None] * U_hat[b_idx]))
            dp = du @ M.T
            dpn = (dp - (dp * P).sum(axis=1, keepdims=True)) / S[:, None]
            for n, i in enumerate(nodes):
                boxes[i]["g_graph"][ch] += o["lambda_graph"] * dpn[n]
    out["total"] = (o["lambda_tax"] * out["tax"] + o["lambda_attr"] * out["attr"]
                    + o["lambda_graph"] * out["graph"])
    out.update(tax_boxes=len(tax_set), attr_boxes=len(attr_set), graph_nodes=len(nodes),
               positive_edges=counts["pos"], negative_edges=counts["neg"])

    vox_parts, row_parts = [], []
    for b in boxes:
        if not b["used"]:
            continue
        h = np.tile(b["g_inst"] / b["n_inst"], (b["n_inst"], 1))
        h[:b["n_graph"]] += b["g_graph"] / b["n_graph"]
        p = b["p"]
        vox_parts.append(b["vox"])
        row_parts.append(p * (h - (h * p).sum(axis=1, keepdims=True)))
    if not vox_parts:
        return out, np.zeros(0, np.int64), np.zeros((0, f.nc))
    allv, allr = np.concatenate(vox_parts), np.concatenate(row_parts)
    # Rows of the same voxel summed (a bincount per channel: np.add.at is much slower), then
    # the voxels in first-touch order.
    uniq, first, inverse = np.unique(allv, return_index=True, return_inverse=True)
    acc = np.stack([np.bincount(inverse, weights=allr[:, c], minlength=len(uniq))
                    for c in range(f.nc)], axis=1)
    order = np.argsort(first, kind="stable")
    return out, uniq[order], acc[order]


def check(f, out, voxels, values):
    """Differences from the C++ result; raises when they exceed the tolerance."""
    r = f.result
    for k in ("tax_boxes", "attr_boxes", "graph_nodes", "positive_edges", "negative_edges"):
        if out[k] != r[k]:
            raise SystemExit(f"visa_numpy: {k} {out[k]} != C++ {r[k]}")
    loss_rel = max(abs(out[k] - r[k]) / max(abs(r[k]), 1e-12) for k in ("tax", "attr", "graph",
                                                                          "total"))
    if not np.array_equal(voxels, f.grad_voxels):
        raise SystemExit(f"visa_numpy: gradient voxels differ ({len(voxels)} vs C++ "
                         f"{len(f.grad_voxels)})")
    grad_err = float(np.abs(values - f.grad_values).max() / max(np.abs(f.grad_values).max(), 1e-300))
    if loss_rel > 1e-9 or grad_err > 1e-9:
        raise SystemExit(f"visa_numpy: values differ from C++: losses rel {loss_rel:.3g}, "
                         f"gradient rel {grad_err:.3g}")
    return loss_rel, grad_err


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", required=True, help="directory written by trainer_bench --dump")
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--json", help="write the figures here (bench/run's schema)")
    a = ap.parse_args()
    f = Frame(a.dump)
    out, voxels, values = compute(f)
    loss_rel, grad_err = check(f, out, voxels, values)
    wall, cpu = [], []
    for _ in range(a.iters):
        t0, c0 = time.perf_counter(), time.process_time()
        compute(f)
        cpu.append((time.process_time() - c0) * 1e3)
        wall.append((time.perf_counter() - t0) * 1e3)
    cpu50, wall50 = float(np.median(cpu)), float(np.median(wall))
    print(f"visa_numpy: {len(f.boxes)} boxes, {len(voxels)} voxels with gradient, equal to C++ "
          f"(losses rel {loss_rel:.1e}, gradient rel {grad_err:.1e}); CPU p50 {cpu50:.2f} ms "
          f"(wall {wall50:.2f} ms) = {1000 / cpu50:.1f} frames per CPU-second")
    if a.json:
        fig = figures.Figures("visa_numpy")
        fig.add("grounding + 3 losses + gradient, CPU time p50", cpu50, "ms")
        fig.add("frames per CPU-second", 1000 / cpu50, "frames/s")
        fig.param("boxes", len(f.boxes))
        fig.param("max_rel_diff_losses", loss_rel)
        fig.param("max_rel_diff_gradient", grad_err)
        fig.write(a.json)


if __name__ == "__main__":
    main()
