"""Synthetic VISA frames for the Python tests: boxes in the SurroundOcc grid, dense occupancy
labels that fill each box with its class (plus some voxels of another class inside, which
the same-class filter must drop), and audit records in the export's JSON form."""

import math

import numpy as np

import visa

CLASSES = ["barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle",
           "pedestrian", "traffic_cone", "trailer", "truck"]
ATTRS = ["vehicle_like", "large_vehicle", "long_body", "box_shaped_object", "two_wheeler",
         "vulnerable_road_user", "traffic_control_object", "construction_like_object",
         "static_obstacle", "thin_vertical_object"]
GRID = visa.grid("surroundocc")


def label_of(cls):
    return CLASSES.index(cls) + 1


def fill_box(labels, center, size, yaw, value, grid=GRID):
    """Sets `value` at every voxel whose center lies in the box (w, l, h; yaw about z)."""
    mn, vs, dims = np.array(grid.min), np.array(grid.voxel_size), np.array(grid.dims)
    half = 0.5 * math.hypot(size[0], size[1])
    lo = np.maximum(((np.array(center) - [half, half, size[2] / 2] - mn) / vs).astype(int), 0)
    hi = np.minimum(((np.array(center) + [half, half, size[2] / 2] - mn) / vs).astype(int) + 1,
                    dims)
    ii, jj, kk = np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi)], indexing="ij")
    p = (np.stack([ii, jj, kk], -1) + 0.5) * vs + mn - np.array(center)
    c, s = math.cos(yaw), math.sin(yaw)
    along = c * p[..., 0] + s * p[..., 1]  # box x: length
    across = -s * p[..., 0] + c * p[..., 1]  # box y: width
    inside = ((np.abs(along) <= size[1] / 2) & (np.abs(across) <= size[0] / 2)
              & (np.abs(p[..., 2]) <= size[2] / 2))
    labels[ii[inside], jj[inside], kk[inside]] = value


def audit(key, frame, cls, q, r, confusions=(), attrs=(), annotation_class=None, status="valid"):
    return {
        "crop": {"audit_key": key, "instance_token": key, "scene_token": frame["scene"],
                 "sample_token": frame["sample"], "frame_index": frame["index"],
                 "annotation_class": annotation_class or cls},
        "status": status,
        "audit": {"nuScenes_class": cls, "class_confidence": q,
                  "possible_confusions": [{"class": c, "confidence": g} for c, g in confusions],
                  "attributes": {a: a in attrs for a in ATTRS}, "visual_reliability": r},
    }


# (token, class, center, size (w, l, h), yaw, audit or None)
def _scene_boxes(small):
    s = 0.5 if small else 1.0
    return [
        ("bus0", "bus", (6.2, 3.1, -0.3), (2.6 * s, 10.5 * s, 3.0 * s), 0.3,
         ("truck", 0.7, 0.8, [("bus", 0.3), ("trailer", 0.2)],
          ["vehicle_like", "large_vehicle", "long_body", "box_shaped_object"])),
        ("car0", "car", (-8.1, 4.4, -1.0), (1.9 * s, 4.6 * s, 1.6 * s), -0.7,
         ("car", 0.9, 0.9, [("truck", 0.1)], ["vehicle_like", "box_shaped_object"])),
        ("ped0", "pedestrian", (2.3, -7.6, -0.9), (0.8, 0.8, 1.8 * s), 0.0,
         ("pedestrian", 0.8, 0.6, [], ["vulnerable_road_user", "thin_vertical_object"])),
        ("cone0", "traffic_cone", (-3.3, -5.1, -1.2), (0.9, 0.9, 1.2), 0.0,
         ("barrier", 0.5, 0.5, [("traffic_cone", 0.4)],
          ["traffic_control_object", "static_obstacle"])),
        ("truck0", "truck", (14.0, -9.0, 0.0), (2.8 * s, 8.0 * s, 3.4 * s), 1.2, None),
        ("", "car", (-14.0, -12.0, -1.0), (1.9 * s, 4.4 * s, 1.6 * s), 2.0,
         ("car", 0.15, 0.9, [], ["vehicle_like", "box_shaped_object"])),
    ]


def make_scene(n_frames=2, small=False, shift=0.6, grid=GRID):
    """(frames, labels uint8 (F, X, Y, Z), audit records). Boxes move by `shift` m per frame.

    small=True gives a few voxels per box (for the full-Jacobian gradcheck)."""
    frames, records = [], []
    labels = np.zeros((n_frames, *grid.dims), dtype=np.uint8)
    seen = set()
    for f in range(n_frames):
        meta = {"scene": "scene-synth", "sample": f"sample-{f}", "index": f}
        boxes = []
        for b, (tok, cls, center, size, yaw, aud) in enumerate(_scene_boxes(small)):
            c = (center[0] + shift * f, center[1], center[2])
            fill_box(labels[f], c, size, yaw, label_of(cls), grid)
            # A few voxels of another class inside the box: the same-class filter drops them.
            fill_box(labels[f], (c[0], c[1], c[2] - size[2] / 2 + 0.25),
                     (size[0] / 2, size[1] / 2, 0.5), yaw, 11, grid)
            boxes.append(visa.Box(instance_token=tok, box_index=b, cls=cls, center=c, size=size,
                                  yaw=yaw))
            key = tok or f"scene-synth/{f}/{b}"
            if aud is not None and key not in seen:
                seen.add(key)
                records.append(audit(key, meta, aud[0], aud[1], aud[2], aud[3], aud[4],
                                     annotation_class=cls))
        frames.append(visa.Frame(scene_token=meta["scene"], sample_token=meta["sample"],
                                 frame_index=f, boxes=boxes))
    return frames, labels, records
