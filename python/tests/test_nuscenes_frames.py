"""visa.frames_from_nuscenes against the nuScenes devkit's construction, written here in numpy
(the devkit and pyquaternion are not Debian packages): on a generated nuScenes-format dataset,
each sample's boxes are built as the devkit does (sample['anns'] from the annotation table in
table order, NuScenes.get_box in the global frame, then translate by -ego translation, rotate by
the inverse ego rotation, and for the LIDAR_TOP frame the same with the calibrated sensor), and
the frames the C++ reader gives must hold the same boxes, tokens and indices. Also: readable
reprs, the class is required and a bad one lists the valid ones, and bad arguments raise the
exception that fits."""

import json
import os
import re
import subprocess

import numpy as np
import pytest

import visa

GEN = os.path.join(os.environ["VISA_BUILD_DIR"], "bin", "visa_gen_dataset")
VERSION = "v1.0-trainval"


@pytest.fixture(scope="module")
def dataroot(tmp_path_factory):
    root = tmp_path_factory.mktemp("nus")
    p = subprocess.run([GEN, "--out", str(root), "--scenes", "3", "--val-scenes", "1",
                        "--samples-per-scene", "4", "--objects-per-scene", "60", "--seed", "2",
                        "--no-images", "--no-occupancy"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    return str(root)


# Quaternions as numpy arrays (w, x, y, z), as pyquaternion stores them.
def q_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def q_inv(q):
    q = np.asarray(q, dtype=float)
    return np.array([q[0], -q[1], -q[2], -q[3]]) / np.dot(q, q)


def q_matrix(q):
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class DevkitBox:
    """nuscenes.utils.data_classes.Box: center, wlh, orientation; translate and rotate."""

    def __init__(self, center, wlh, orientation):
        self.center = np.array(center, dtype=float)
        self.wlh = np.array(wlh, dtype=float)
        self.orientation = np.array(orientation, dtype=float)

    def translate(self, x):
        self.center += x

    def rotate(self, q):
        self.center = q_matrix(q) @ self.center
        self.orientation = q_mul(q, self.orientation)


class DevkitTables:
    """The part of nuscenes.NuScenes that building frames uses: the tables and their reverse
    index (sample['anns'] in table order, sample['data'][channel] for key frames)."""

    def __init__(self, root, version):
        def load(name):
            with open(os.path.join(root, version, name + ".json")) as f:
                return json.load(f)
        self.tables = {t: load(t) for t in
                       ("scene", "sample", "sample_data", "sample_annotation", "instance",
                        "category", "calibrated_sensor", "sensor", "ego_pose")}
        self.by_token = {t: {r["token"]: r for r in rows} for t, rows in self.tables.items()}
        for s in self.tables["sample"]:
            s["anns"], s["data"] = [], {}
        for a in self.tables["sample_annotation"]:
            inst = self.get("instance", a["instance_token"])
            a["category_name"] = self.get("category", inst["category_token"])["name"]
            self.get("sample", a["sample_token"])["anns"].append(a["token"])
        for sd in self.tables["sample_data"]:
            if sd["is_key_frame"]:
                cs = self.get("calibrated_sensor", sd["calibrated_sensor_token"])
                channel = self.get("sensor", cs["sensor_token"])["channel"]
                self.get("sample", sd["sample_token"])["data"][channel] = sd["token"]

    def get(self, table, token):
        return self.by_token[table][token]

    def get_box(self, ann_token):
        a = self.get("sample_annotation", ann_token)
        return DevkitBox(a["translation"], a["size"], a["rotation"])


def devkit_frame(nusc, sample_token, grid_frame):
    """docs/pytorch.md's former devkit recipe, line for line."""
    sample = nusc.get("sample", sample_token)
    index, s = 0, sample
    while s["prev"]:
        s, index = nusc.get("sample", s["prev"]), index + 1
    sd = nusc.get("sample_data", sample["data"]["LIDAR_TOP"])
    pose = nusc.get("ego_pose", sd["ego_pose_token"])
    cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
    boxes = []
    for i, ann_token in enumerate(sample["anns"]):
        ann = nusc.get("sample_annotation", ann_token)
        cls = visa.class_of_category(ann["category_name"])
        if cls is None:
            continue
        b = nusc.get_box(ann_token)
        b.translate(-np.array(pose["translation"]))
        b.rotate(q_inv(pose["rotation"]))
        if grid_frame == "lidar":
            b.translate(-np.array(cs["translation"]))
            b.rotate(q_inv(cs["rotation"]))
        boxes.append(dict(instance_token=ann["instance_token"], box_index=i, cls=cls,
                          center=b.center, size=b.wlh, rotation=b.orientation))
    return dict(scene_token=sample["scene_token"], frame_index=index, boxes=boxes)


def scene_order(nusc, scene_names):
    tokens = []
    for scene in nusc.tables["scene"]:
        if scene["name"] not in scene_names:
            continue
        t = scene["first_sample_token"]
        while t:
            tokens.append(t)
            t = nusc.get("sample", t)["next"]
    return tokens


@pytest.mark.parametrize("grid,grid_frame", [("occ3d", "ego"), ("surroundocc", "lidar")])
def test_frames_equal_the_devkit_construction(dataroot, grid, grid_frame):
    nusc = DevkitTables(dataroot, VERSION)
    names = [s["name"] for s in nusc.tables["scene"]]
    frames = visa.frames_from_nuscenes(dataroot, VERSION, split="train", grid=grid)
    # The first two scenes carry train names, the last a val name.
    assert list(frames) == scene_order(nusc, names[:2])
    n_boxes = n_anns = 0
    for token, f in frames.items():
        n_anns += len(nusc.get("sample", token)["anns"])
        want = devkit_frame(nusc, token, grid_frame)
        assert f.sample_token == token
        assert f.scene_token == want["scene_token"]
        assert f.frame_index == want["frame_index"]
        assert [b.box_index for b in f.boxes] == [b["box_index"] for b in want["boxes"]]
        for got, exp in zip(f.boxes, want["boxes"]):
            assert got.instance_token == exp["instance_token"]
            assert got.cls == exp["cls"]
            np.testing.assert_allclose(got.center, exp["center"], atol=1e-9)
            np.testing.assert_allclose(got.size, exp["size"], atol=1e-12)
            q, e = np.array(got.rotation), exp["rotation"] / np.linalg.norm(exp["rotation"])
            assert min(np.abs(q - e).max(), np.abs(q + e).max()) < 1e-9
        n_boxes += len(f.boxes)
    assert n_boxes > 20  # the comparison compared something
    # Some annotations are of categories VISA ignores (animal, debris, ...): skipped, yet
    # counted in the box indices compared above.
    assert n_anns > n_boxes

    val = visa.frames_from_nuscenes(dataroot, VERSION, split="val", grid=grid)
    assert list(val) == scene_order(nusc, names[2:])
    every = visa.frames_from_nuscenes(dataroot, VERSION, split=None, grid=grid)
    assert list(every) == scene_order(nusc, names)
    # A validation sample looked up in the training frames (the validation loop of a recipe
    # that built split="train"): the split that holds it and what to pass, not a bare KeyError.
    token = next(iter(val))
    with pytest.raises(KeyError, match=rf"sample token '{token}' is not among the \d+ frames of "
                                       rf"split 'train' of {VERSION}: it is a sample of split "
                                       r"'val'; build the frames with split=None") as e:
        frames[token]
    assert isinstance(e.value, visa.NotFound)
    assert every[token].sample_token == token
    with pytest.raises(KeyError, match=r"'no-such-sample' is not among .* \(nor in another split"):
        frames["no-such-sample"]
    assert frames.get("no-such-sample") is None  # get() still answers None


def test_frames_and_boxes_print_readably(dataroot):
    frames = visa.frames_from_nuscenes(dataroot, VERSION)
    f = next(iter(frames.values()))
    r = repr(f)
    assert r.startswith("Frame(sample_token='" + f.sample_token + "'")
    assert "frame_index=0" in r and "boxes=%d" % len(f.boxes) in r
    b = visa.Box(instance_token="6dd2", box_index=3, cls="bus", center=(10, 0, 1.7),
                 size=(2.9, 11, 3.4), yaw=np.pi / 2)
    assert repr(b) == ("Box(cls='bus', instance_token='6dd2', box_index=3, center=(10.00, 0.00, "
                       "1.70), size=(2.90, 11.00, 3.40), yaw=1.57)")
    assert repr(visa.Frame(sample_token="s", boxes=[b, b])) == (
        "Frame(sample_token='s', scene_token='', frame_index=-1, boxes=2: 2 bus)")


def test_box_class_is_required_and_checked():
    with pytest.raises(TypeError):
        visa.Box(instance_token="a", box_index=0, center=(0, 0, 0), size=(1, 1, 1))
    with pytest.raises(ValueError) as e:
        visa.Box(cls="buss", center=(0, 0, 0), size=(1, 1, 1))
    msg = str(e.value)
    assert "did you mean 'bus'?" in msg
    for c in ("car", "truck", "traffic_cone", "pedestrian", "barrier"):
        assert c in msg


def test_bad_arguments_raise_what_fits(dataroot, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such directory"):
        visa.frames_from_nuscenes(str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match=rf"has no v1.0-mini/ table directory \(pass "
                                                rf"version='{VERSION}', the tables found there"):
        visa.frames_from_nuscenes(dataroot, version="v1.0-mini")
    (tmp_path / "empty-root").mkdir()
    with pytest.raises(FileNotFoundError, match=r"pass version= the name of the directory that "
                                                r"holds sample.json"):
        visa.frames_from_nuscenes(str(tmp_path / "empty-root"))
    with pytest.raises(ValueError, match="grid 'occ'"):
        visa.frames_from_nuscenes(dataroot, VERSION, grid="occ")
    with pytest.raises(ValueError, match="^unknown split 'training' \\(train, val,") as e:
        visa.frames_from_nuscenes(dataroot, VERSION, split="training")
    assert str(e.value).count("'training'") == 1, "the split is named once"
    with pytest.raises(ValueError, match="split 'test'"):
        visa.frames_from_nuscenes(dataroot, VERSION, split="test")  # a v1.0-test split


def test_the_gaussianworld_recipes_frames_serve_its_validation_loop(dataroot):
    """docs/pytorch.md's GaussianWorld step 4 builds the frames once, and its validation loop
    looks up validation samples in them: the call as written there covers both splits."""
    doc = open(os.path.join(os.environ["VISA_SOURCE_DIR"], "docs", "pytorch.md")).read()
    calls = re.findall(r"`(visa_frames = visa\.frames_from_nuscenes\(cfg\.data_path[^`]*)`", doc)
    assert len(calls) == 1, calls
    scope = {"visa": visa, "cfg": type("Cfg", (), {"data_path": dataroot})}
    exec(calls[0], scope)
    visa_frames = scope["visa_frames"]
    for split in ("train", "val"):
        for token in visa.frames_from_nuscenes(dataroot, VERSION, split=split):
            assert visa_frames[token].sample_token == token, (split, token)
