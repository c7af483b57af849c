"""The package's value types for humans and for multiprocessing: Frame, Box and Options pickle
exactly (a DataLoader with workers and torch.multiprocessing.spawn ship them), their reprs and
VisaLoss's say what they hold, `import visa` does not import torch, and the extension links no
torch library (so one build serves any torch)."""

import glob
import json
import os
import pickle
import subprocess
import sys

import torch
import torch.multiprocessing as mp
from torch.utils.data import DataLoader, Dataset

import visa
import visa.torch

PKG = os.path.dirname(visa.__file__)


def _frame():
    boxes = [visa.Box(instance_token="6dd2cbf4", box_index=0, cls="bus", center=(10.0, 0.5, 1.7),
                      size=(2.9, 11.0, 3.4), yaw=0.3),
             visa.Box(instance_token="a1", box_index=2, cls="car", center=(-3.25, 7.0, -0.5),
                      size=(1.9, 4.6, 1.7), rotation=(0.9, 0.0, 0.1, 0.42))]
    return visa.Frame(scene_token="scene-1", sample_token="sample-7", frame_index=3, boxes=boxes)


def _same_frame(a, b):
    assert (a.scene_token, a.sample_token, a.frame_index) == \
        (b.scene_token, b.sample_token, b.frame_index)
    assert len(a.boxes) == len(b.boxes)
    for x, y in zip(a.boxes, b.boxes):
        assert (x.instance_token, x.box_index, x.cls, x.center, x.size, x.rotation) == \
            (y.instance_token, y.box_index, y.cls, y.center, y.size, y.rotation)
    assert a.audit_keys() == b.audit_keys()


def test_frame_box_and_options_pickle_exactly():
    f = _frame()
    for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1):
        _same_frame(pickle.loads(pickle.dumps(f, protocol)), f)
    b = pickle.loads(pickle.dumps(f.boxes[1]))
    assert b.rotation == f.boxes[1].rotation  # as stored: not normalized again
    o = visa.options(use_graph=False, lambda_tax=0.05, seed=11, object_channels=list(range(1, 11)))
    o2 = pickle.loads(pickle.dumps(o))
    assert o2.to_json() == o.to_json() and o2.seed == 11


def test_reprs_say_what_they_hold():
    f = _frame()
    assert repr(f) == ("Frame(sample_token='sample-7', scene_token='scene-1', frame_index=3, "
                       "boxes=2: 1 bus, 1 car)")
    assert repr(f.boxes[0]) == ("Box(cls='bus', instance_token='6dd2cbf4', box_index=0, "
                                "center=(10.00, 0.50, 1.70), size=(2.90, 11.00, 3.40), yaw=0.30)")
    assert repr(visa.options()) == "Options(paper defaults)"
    assert repr(visa.options(use_graph=False, lambda_tax=0.05)) == \
        "Options(lambda_tax=0.05, use_graph=False)"
    loss = visa.torch.VisaLoss(visa.AuditSource.from_records([]), grid="occ3d",
                               options={"use_graph": False}, channels_last=True, seed=5)
    text = repr(torch.nn.Sequential(loss))
    assert ("VisaLoss(grid='occ3d', channels_last=True, reduction='mean', seed=5, "
            "options={'use_graph': False}, audits=<visa.AuditSource records '<records>', "
            "0 records>)") in text
    assert "options=paper defaults" in repr(visa.torch.VisaLoss(visa.AuditSource.from_records([])))


class _Frames(Dataset):
    def __init__(self, n):
        self.frames = [visa.Frame(sample_token=f"s{i}", frame_index=i, boxes=_frame().boxes)
                       for i in range(n)]

    def __len__(self):
        return len(self.frames)

    def __getitem__(self, i):
        return self.frames[i], torch.full((2,), i)


def _collate(items):
    return [f for f, _ in items], torch.stack([t for _, t in items])


def test_a_dataloader_with_workers_ships_frames():
    data = _Frames(8)
    loader = DataLoader(data, batch_size=3, num_workers=2, collate_fn=_collate)
    got = [f for frames, _ in loader for f in frames]
    assert [f.sample_token for f in got] == [f"s{i}" for i in range(8)]
    for a, b in zip(got, data.frames):
        _same_frame(a, b)


def _spawned(rank, frame, options_json, out_dir):
    # In a fresh interpreter (spawn): the frame and options arrived by pickle.
    with open(os.path.join(out_dir, f"rank{rank}.json"), "w") as f:
        json.dump({"keys": frame.audit_keys(), "repr": repr(frame),
                   "options": visa._core.Options.from_json(options_json).to_json()}, f)


def test_mp_spawn_ships_frames_and_options(tmp_path):
    f, o = _frame(), visa.options(use_graph=False)
    # The options object itself crosses too (pickled as an argument).
    mp.spawn(_spawned, args=(f, o.to_json(), str(tmp_path)), nprocs=2, join=True)
    mp.spawn(_spawned_options, args=(o, str(tmp_path)), nprocs=1, join=True)
    for rank in range(2):
        got = json.load(open(tmp_path / f"rank{rank}.json"))
        assert got["keys"] == f.audit_keys() and got["repr"] == repr(f)
        assert got["options"] == o.to_json()
    assert json.load(open(tmp_path / "options.json")) == o.to_json()


def _spawned_options(rank, options, out_dir):
    with open(os.path.join(out_dir, "options.json"), "w") as f:
        json.dump(options.to_json(), f)


def test_import_visa_does_not_import_torch():
    p = subprocess.run([sys.executable, "-c",
                        "import sys, visa, visa.client\n"
                        "visa.AuditSource.from_records([])\n"
                        "print('torch' in sys.modules)\n"
                        "import visa.torch\n"
                        "print('torch' in sys.modules)\n"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "True"]


def test_the_extension_links_no_torch_library():
    [core] = glob.glob(os.path.join(PKG, "_core*.so"))
    needed = subprocess.run(["readelf", "-d", core], capture_output=True, text=True,
                            check=True).stdout
    libs = [line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line]
    assert libs, needed
    assert not [lib for lib in libs if "torch" in lib or "c10" in lib], libs
    # The whole closure too, as the loader resolves it.
    resolved = subprocess.run(["ldd", core], capture_output=True, text=True, check=True).stdout
    assert "torch" not in resolved and "libc10" not in resolved, resolved
    assert "not found" not in resolved, resolved
