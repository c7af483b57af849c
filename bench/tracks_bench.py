#!/usr/bin/python3
"""VISA from a detector instead of annotations, on the synthetic dataset with the VLM simulator:
the same scenes audited from their annotations and from `visa track`'s tracks of a noisy
detector (visa_noisy_detections) at two noise levels.

    bench/tracks_bench.py [--build build] [--scenes 6] [--samples 8] [--seed 7] [--json out.json]

Per source, against the ground truth (GT: the dataset's boxes of the ten classes):
  recall @ 2 m       GT boxes matched by a tracked box within 2 m (centre, ground plane; one to
                     one per sample, nearest pairs first, any class)
  ID switches        changes of the matched track id along a GT instance's matched frames
  fragmented         GT instances matched by two or more track ids
  false tracks       tracks none of whose boxes matches a GT box
  usable audits      instances (GT instances, or tracks) whose audit is usable: valid or
                     repaired, class confidence >= tau_q and visual reliability >= tau_r (0.20,
                     trainer/visa_options.h)
  class agreement    usable audits whose class is the class of the GT instance they are of
                     (a track: the GT instance its crop's box matches; none: disagreement)
  GT grounded        share of the GT boxes' volume (the voxels they ground, up to the voxel
                     size) over all frames whose box is grounded by a usable audit: its own
                     instance's, or the matched track's
One dataset is generated and extracted once per source; each source is audited into its own
bank against its own simulator process. Needs the Release build of visa, visa_vlm_sim,
visa_gen_dataset and visa_noisy_detections.
"""

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reaudit_bench import Sim, read_jsonl, run, usable  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VERSION = "v1.0-trainval"
MATCH_M = 2.0  # the devkit tracking benchmark's dist_th_tp
LEVELS = {
    "low": dict(center_sigma=0.25, size_sigma=0.05, yaw_sigma=0.05, velocity_sigma=0.3,
                miss_rate=0.10, false_positives=0.5, confusion_rate=0.05),
    "high": dict(center_sigma=0.6, size_sigma=0.15, yaw_sigma=0.2, velocity_sigma=1.0,
                 miss_rate=0.25, false_positives=2.0, confusion_rate=0.15),
}
CATEGORY_CLASS = {
    "movable_object.barrier": "barrier", "vehicle.bicycle": "bicycle", "vehicle.bus.bendy": "bus",
    "vehicle.bus.rigid": "bus", "vehicle.car": "car", "vehicle.construction":
    "construction_vehicle", "vehicle.motorcycle": "motorcycle", "human.pedestrian.adult":
    "pedestrian", "human.pedestrian.child": "pedestrian", "human.pedestrian.construction_worker":
    "pedestrian", "human.pedestrian.police_officer": "pedestrian", "movable_object.trafficcone":
    "traffic_cone", "vehicle.trailer": "trailer", "vehicle.truck": "truck"}


def ground_truth(nus):
    """sample token -> [(instance token, class, x, y, volume)], samples in time order."""
    def table(name):
        with open(os.path.join(nus, VERSION, name + ".json")) as f:
            return json.load(f)
    cats = {c["token"]: c["name"] for c in table("category")}
    inst = {i["token"]: CATEGORY_CLASS.get(cats[i["category_token"]]) for i in table("instance")}
    samples = sorted(table("sample"), key=lambda s: (s["scene_token"], s["timestamp"]))
    gt = {s["token"]: [] for s in samples}
    for a in table("sample_annotation"):
        cls = inst[a["instance_token"]]
        if cls and a["sample_token"] in gt:
            w, l, h = a["size"]
            gt[a["sample_token"]].append((a["instance_token"], cls, a["translation"][0],
                                          a["translation"][1], w * l * h))
    scene_of = {s["token"]: s["scene_token"] for s in samples}
    return gt, scene_of


def tracked_boxes(path):
    """sample token -> [(tracking id, class, x, y)] of a tracking file (both sections)."""
    with open(path) as f:
        t = json.load(f)
    out = defaultdict(list)
    for section in ("results", "visa_extra_results"):
        for token, boxes in t.get(section, {}).items():
            for b in boxes:
                out[token].append((b["tracking_id"], b["tracking_name"], b["translation"][0],
                                   b["translation"][1]))
    return out


def match(gt, tracks):
    """(sample, GT index) -> tracking id: nearest pairs first within MATCH_M, one to one."""
    m = {}
    for token, boxes in gt.items():
        pairs = []
        for i, g in enumerate(boxes):
            for j, t in enumerate(tracks.get(token, [])):
                d = math.hypot(g[2] - t[2], g[3] - t[3])
                if d <= MATCH_M:
                    pairs.append((d, i, j))
        used_g, used_t = set(), set()
        for d, i, j in sorted(pairs):
            if i in used_g or j in used_t:
                continue
            used_g.add(i)
            used_t.add(j)
            m[(token, i)] = tracks[token][j][0]
    return m


def audits(visa, sim_bin, work, name, manifest, seed):
    sim = Sim(sim_bin, work, name, seed)
    bank = os.path.join(work, name + "-bank")
    try:
        run([visa, "audit", "--manifest", manifest, "--vlm", sim.url, "--bank", bank,
             "--bank-shards", "1", "--inflight", "16"])
    finally:
        sim.stop()
    out = bank + ".jsonl"
    run([visa, "export", "--bank", bank, "--out", out])
    return {(r["crop"].get("instance_key") or r["crop"]["audit_key"]): r for r in read_jsonl(out)}


def figures(gt, scene_of, chosen, tracks=None):
    """The figures of one source; `tracks` None for the annotations themselves."""
    total_boxes = sum(len(b) for b in gt.values())
    total_volume = sum(g[4] for b in gt.values() for g in b)
    f = {"gt_boxes": total_boxes}
    class_of_gt = {g[0]: g[1] for b in gt.values() for g in b}
    if tracks is None:
        use = {k: r for k, r in chosen.items() if usable(r)}
        agree = sum(1 for k, r in use.items() if r["audit"]["nuScenes_class"] == class_of_gt.get(k))
        grounded = sum(g[4] for b in gt.values() for g in b if g[0] in use)
        f.update(recall=1.0, id_switches=0, fragmented=0, false_tracks=0, tracks=len(class_of_gt))
    else:
        m = match(gt, tracks)
        f["recall"] = len(m) / total_boxes if total_boxes else 0.0
        ids_of = defaultdict(list)  # GT instance -> matched ids in time order
        for token, boxes in gt.items():
            for i, g in enumerate(boxes):
                if (token, i) in m:
                    ids_of[g[0]].append(m[(token, i)])
        f["id_switches"] = sum(sum(1 for a, b in zip(ids, ids[1:]) if a != b)
                               for ids in ids_of.values())
        f["fragmented"] = sum(1 for ids in ids_of.values() if len(set(ids)) > 1)
        all_ids = {(scene_of[token], t[0]) for token, boxes in tracks.items() for t in boxes}
        true_ids = {(scene_of[token], tid) for (token, _), tid in m.items()}
        f["tracks"] = len(all_ids)
        f["false_tracks"] = len(all_ids - true_ids)
        # A track's GT instance: the one its crop's box matches (the crop's sample).
        gt_of_box = {(token, m[(token, i)]): g[0] for token, boxes in gt.items()
                     for i, g in enumerate(boxes) if (token, i) in m}
        use = {}
        agree = 0
        for key, r in chosen.items():
            if not usable(r):
                continue
            tid = key.split("-", 2)[2]
            use[(r["crop"]["scene_token"], tid)] = r
            g = gt_of_box.get((r["crop"]["sample_token"], tid))
            agree += g is not None and r["audit"]["nuScenes_class"] == class_of_gt[g]
        grounded = sum(g[4] for token, boxes in gt.items() for i, g in enumerate(boxes)
                       if (token, i) in m and (scene_of[token], m[(token, i)]) in use)
    f["instances_audited"] = len(chosen)
    f["usable"] = len(use)
    f["class_agreement"] = agree / len(use) if use else 0.0
    f["gt_grounded"] = grounded / total_volume if total_volume else 0.0
    return f


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    args = ap.parse_args()
    bin_dir = os.path.join(os.path.abspath(args.build), "bin")
    visa, sim_bin, gen, noisy = (os.path.join(bin_dir, n) for n in
                                 ("visa", "visa_vlm_sim", "visa_gen_dataset",
                                  "visa_noisy_detections"))
    for b in (visa, sim_bin, gen, noisy):
        if not os.access(b, os.X_OK):
            sys.exit(f"missing {b}: cmake --build {args.build} -j2 --target visa "
                     "visa_vlm_sim_bin visa_gen_dataset visa_noisy_detections")
    work = tempfile.mkdtemp(prefix="visa-tracks-")
    try:
        nus = os.path.join(work, "nus")
        run([gen, "--out", nus, "--scenes", str(args.scenes), "--samples-per-scene",
             str(args.samples), "--seed", str(args.seed), "--no-occupancy"])
        gt, scene_of = ground_truth(nus)
        results = []
        run([visa, "extract", "--dataroot", nus, "--split", "train", "--out", f"{work}/gt"])
        chosen = audits(visa, sim_bin, work, "gt", f"{work}/gt/manifest.jsonl", args.seed)
        results.append(dict(source="annotations", **figures(gt, scene_of, chosen)))
        for level, noise in LEVELS.items():
            det, trk = f"{work}/{level}-det.json", f"{work}/{level}-tracks.json"
            flags = [x for k, v in noise.items() for x in ("--" + k.replace("_", "-"), str(v))]
            run([noisy, "--dataroot", nus, "--split", "train", "--out", det,
                 "--seed", str(args.seed)] + flags)
            run([visa, "track", "--dataroot", nus, "--split", "train", "--detections", det,
                 "--out", trk])
            run([visa, "extract", "--dataroot", nus, "--split", "train", "--tracks", trk,
                 "--out", f"{work}/{level}"])
            chosen = audits(visa, sim_bin, work, level, f"{work}/{level}/manifest.jsonl",
                            args.seed)
            results.append(dict(source=f"tracks, {level} noise", noise=noise,
                                **figures(gt, scene_of, chosen, tracked_boxes(trk))))
        gt_instances = results[0]["tracks"]
        print(f"VISA from annotations vs a tracked noisy detector ({args.scenes} scenes x "
              f"{args.samples} samples, seed {args.seed}; {gt_instances} GT instances, "
              f"{results[0]['gt_boxes']} GT boxes):")
        print(f"{'source':<20} {'recall@2m':>9} {'IDsw':>5} {'frag':>5} {'tracks':>6} "
              f"{'false':>6} {'usable':>7} {'agree':>6} {'grounded':>9}")
        for r in results:
            print(f"{r['source']:<20} {100 * r['recall']:>8.1f}% {r['id_switches']:>5} "
                  f"{r['fragmented']:>5} {r['tracks']:>6} {r['false_tracks']:>6} "
                  f"{r['usable']:>7} {100 * r['class_agreement']:>5.1f}% "
                  f"{100 * r['gt_grounded']:>8.1f}%")
        for level, noise in LEVELS.items():
            print(f"{level} noise: " + ", ".join(f"{k} {v}" for k, v in noise.items()))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"bench": "tracks", "params": vars(args), "results": results}, fh,
                          indent=2)
    finally:
        if args.keep:
            print(f"work directory: {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
