"""visa.frames_from_nuscenes(..., tracks=FILE): a tracking submission's boxes in place of the
annotations. On a generated dataset, a tracking file written from the annotations themselves
(one track per instance, the devkit's format, barriers and cones under visa_extra_results) gives
the frames of the annotations with the tracks' keys as instance tokens; a bad file raises
visa.InvalidArgument naming its line and field."""
import json
import os
import subprocess

import numpy as np
import pytest

import visa

GEN = os.path.join(os.environ["VISA_BUILD_DIR"], "bin", "visa_gen_dataset")
VERSION = "v1.0-trainval"
TRACKING = {"bicycle", "bus", "car", "motorcycle", "pedestrian", "trailer", "truck"}


@pytest.fixture(scope="module")
def dataroot(tmp_path_factory):
    root = tmp_path_factory.mktemp("nus")
    p = subprocess.run([GEN, "--out", str(root), "--scenes", "2", "--val-scenes", "1",
                        "--samples-per-scene", "3", "--seed", "5", "--no-images",
                        "--no-occupancy"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return str(root)


def table(root, name):
    with open(os.path.join(root, VERSION, name + ".json")) as f:
        return json.load(f)


def write_tracks(root, path):
    """The val scene's annotations as a tracking file: tracking_id = instance token."""
    cats = {c["token"]: c["name"] for c in table(root, "category")}
    inst = {i["token"]: cats[i["category_token"]] for i in table(root, "instance")}
    val = {f.sample_token for f in visa.frames_from_nuscenes(root, VERSION, split="val").values()}
    results = {t: [] for t in sorted(val)}
    extra = {}
    for a in table(root, "sample_annotation"):
        cls = visa.class_of_category(inst[a["instance_token"]])
        if a["sample_token"] not in val or cls is None:
            continue
        box = dict(sample_token=a["sample_token"], translation=a["translation"], size=a["size"],
                   rotation=a["rotation"], velocity=[0.0, 0.0], tracking_id=a["instance_token"],
                   tracking_name=cls, tracking_score=0.5)
        (results if cls in TRACKING else extra).setdefault(a["sample_token"], []).append(box)
    with open(path, "w") as f:
        json.dump({"meta": {"use_camera": True}, "results": results,
                   "visa_extra_results": extra}, f, indent=1)


def test_tracked_frames_hold_the_tracks_boxes_under_their_keys(dataroot, tmp_path):
    path = tmp_path / "tracks.json"
    write_tracks(dataroot, path)
    gt = visa.frames_from_nuscenes(dataroot, VERSION, split="val")
    tracked = visa.frames_from_nuscenes(dataroot, VERSION, split="val", tracks=path)
    assert list(tracked) == list(gt)
    n = 0
    for token, f in tracked.items():
        want = {b.instance_token: b for b in gt[token].boxes}
        assert len(f.boxes) == len(want)
        for b in f.boxes:
            prefix = "track-" + f.scene_token + "-"
            assert b.instance_token.startswith(prefix), b.instance_token
            exp = want[b.instance_token[len(prefix):]]
            assert b.cls == exp.cls
            np.testing.assert_allclose(b.center, exp.center, atol=1e-9)
            np.testing.assert_allclose(b.size, exp.size, atol=1e-12)
            n += 1
    assert n > 20
    assert any(b.cls in ("barrier", "traffic_cone") for f in tracked.values() for b in f.boxes)


def test_a_bad_tracking_file_names_its_line_and_field(dataroot, tmp_path):
    path = tmp_path / "tracks.json"
    write_tracks(dataroot, path)
    text = path.read_text().replace('"tracking_score": 0.5', '"tracking_score": 1.5', 1)
    path.write_text(text)
    line = next(i + 1 for i, l in enumerate(text.splitlines()) if "1.5" in l)
    with pytest.raises(visa.InvalidArgument, match=rf"tracks.json:\d+: results\[.*\]\[0\]"
                                                   r"\.tracking_score is 1\.500000") as e:
        visa.frames_from_nuscenes(dataroot, VERSION, split="val", tracks=path)
    assert abs(int(str(e.value).split("tracks.json:")[1].split(":")[0]) - line) <= 1
    with pytest.raises(FileNotFoundError, match="tracks"):
        visa.frames_from_nuscenes(dataroot, VERSION, split="val", tracks=tmp_path / "none.json")
