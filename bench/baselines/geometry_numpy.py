#!/usr/bin/python3
"""Baseline for bench/run: the nuScenes devkit's per-box geometry in numpy, as the devkit and
the scripts built on it run it: for each (box, camera) the global box is moved into the ego
frame and then the camera frame (Box.translate / Box.rotate), its 8 corners are computed
(Box.corners), the ones in front are projected (view_points), the tight box is the bounds of
their convex hull cut by the image (post_process_coords, which uses shapely; here a monotone
chain hull and a rectangle clip), and the visible corners are counted (box_in_image's test).
Reads the pairs that geometry_bench --dump wrote, checks every value against the C++ one, then
times the pass.

    /usr/bin/python3 bench/baselines/geometry_numpy.py --dump DIR [--limit N] [--json FILE]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import figures  # noqa: E402

X = np.array([1, 1, 1, 1, -1, -1, -1, -1], dtype=np.float64)
Y = np.array([1, -1, -1, 1, 1, -1, -1, 1], dtype=np.float64)
Z = np.array([1, 1, -1, -1, 1, 1, -1, -1], dtype=np.float64)


def rotation(w, x, y, z):
    """pyquaternion's rotation_matrix of a unit quaternion (w, x, y, z)."""
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def hull(points):
    pts = sorted(set(points))
    if len(pts) < 3:
        return pts
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def clip(poly, axis, bound, keep_ge):
    out = []
    inside = (lambda p: p[axis] >= bound) if keep_ge else (lambda p: p[axis] <= bound)
    for i, b in enumerate(poly):
        a = poly[i - 1]
        ia, ib = inside(a), inside(b)
        if ia != ib:
            t = (bound - a[axis]) / (b[axis] - a[axis])
            out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
        if ib:
            out.append(b)
    return out


def project_box(row):
    """(has_tight, x0, y0, x1, y1, visible_corners, depth) of one box in one camera."""
    c = row[0:3]
    w, l, h = row[3:6]
    rb = rotation(*row[6:10])
    re, te = rotation(*row[10:14]), row[14:17]
    rc, tc = rotation(*row[17:21]), row[21:24]
    k = row[24:33].reshape(3, 3)
    width, height = row[33], row[34]
    # global -> ego -> camera (devkit: translate(-t), rotate(q.inverse))
    c = re.T @ (c - te)
    rb = re.T @ rb
    c = rc.T @ (c - tc)
    rb = rc.T @ rb
    corners = rb @ np.vstack((l / 2 * X, w / 2 * Y, h / 2 * Z)) + c[:, None]
    front = corners[:, corners[2] > 0]
    nan = float("nan")
    if front.shape[1] == 0:
        return (0.0, nan, nan, nan, nan, 0.0, c[2])
    uv = k @ front
    uv = uv[:2] / uv[2:3]
    visible = float(np.sum((uv[0] > 0) & (uv[0] < width) & (uv[1] > 0) & (uv[1] < height)
                           & (front[2] > 1.0)))
    poly = hull(list(zip(uv[0].tolist(), uv[1].tolist())))
    if len(poly) >= 3:
        poly = clip(poly, 0, 0.0, True)
        poly = clip(poly, 0, width, False)
        poly = clip(poly, 1, 0.0, True)
        poly = clip(poly, 1, height, False)
    if len(poly) < 3:
        return (0.0, nan, nan, nan, nan, visible, c[2])
    xs, ys = [p[0] for p in poly], [p[1] for p in poly]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    if x1 - x0 <= 0 or y1 - y0 <= 0:
        return (0.0, nan, nan, nan, nan, visible, c[2])
    return (1.0, x0, y0, x1, y1, visible, c[2])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", required=True, help="directory written by geometry_bench --dump")
    ap.add_argument("--limit", type=int, default=0, help="only the first N pairs (0 = all)")
    ap.add_argument("--json", help="write the figures here (bench/run's schema)")
    a = ap.parse_args()
    meta = json.load(open(os.path.join(a.dump, "meta.json")))
    rows = np.fromfile(os.path.join(a.dump, "inputs.f64")).reshape(-1, len(meta["inputs"]))
    want = np.fromfile(os.path.join(a.dump, "outputs.f64")).reshape(-1, len(meta["outputs"]))
    if a.limit:
        rows, want = rows[:a.limit], want[:a.limit]
    t0, c0 = time.perf_counter(), time.process_time()
    got = np.array([project_box(r) for r in rows])
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    # Values checked equal to the C++ ones (tight box within 1e-6 px, same corner counts).
    if not np.array_equal(got[:, 0], want[:, 0]):
        raise SystemExit(f"geometry_numpy: tight box presence differs in "
                         f"{int((got[:, 0] != want[:, 0]).sum())} of {len(rows)} pairs")
    if not np.array_equal(got[:, 5], want[:, 5]):
        raise SystemExit("geometry_numpy: visible corner counts differ")
    has = got[:, 0] == 1
    box_err = float(np.abs(got[has, 1:5] - want[has, 1:5]).max()) if has.any() else 0.0
    depth_err = float(np.abs(got[:, 6] - want[:, 6]).max())
    if box_err > 1e-6 or depth_err > 1e-9:
        raise SystemExit(f"geometry_numpy: tight box differs by {box_err} px, depth by {depth_err}")
    rate = len(rows) / cpu
    print(f"geometry_numpy: {len(rows)} box-camera pairs ({int(has.sum())} with a tight box) equal "
          f"to C++ (max diff {box_err:.1e} px); {rate:.0f} pairs per CPU-second "
          f"(wall {len(rows) / wall:.0f}/s)")
    if a.json:
        f = figures.Figures("geometry_numpy")
        f.add("box-camera pairs per CPU-second", rate, "pairs/s")
        f.add("boxes (6 cameras each) per CPU-second", rate / 6, "boxes/s")
        f.param("pairs", len(rows))
        f.param("max_abs_diff_px", box_err)
        f.write(a.json)


if __name__ == "__main__":
    main()
