"""docs/pytorch.md's GaussianWorld and OccWorld snippets, extracted from the page and run as
written on tensors of the shapes, dtypes and label conventions of those codebases (their files
and commits are named on the page): GaussianWorld's registered loss over `ce_input`
(F, 18, 200, 200, 16) and int64 `ce_label` (17 empty) in the SurroundOcc grid, the sample
token carried in its per-frame metas; OccWorld's VAE `logits` (bs, F, 200, 200, 16, 18),
channels last, against int64 `input_occs` (bs, F, 200, 200, 16) in the Occ3D grid, the tokens
carried in the dataset's metas. Each gives a positive VISA loss and a gradient at the boxes."""

import json
import os
import re
import sys
import textwrap

import numpy as np
import torch

import synth
import visa
import visa.torch

DOC = os.path.join(os.environ["VISA_SOURCE_DIR"], "docs", "pytorch.md")


def _blocks(section):
    """The ```python blocks of a '## <section>' of the page, dedented, in order."""
    text = open(DOC, encoding="utf-8").read()
    body = text.split(f"\n## {section}\n", 1)[1].split("\n## ", 1)[0]
    return [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)\n *```", body, re.S)]


def _export(tmp_path, records):
    path = tmp_path / "audits.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return str(path)


def _gaussianworld_package(tmp_path, code):
    """A package `gw_loss` standing in for GaussianWorld's loss/: a registry with
    register_module() (mmengine's Registry, as loss/__init__.py makes GPD_LOSS) and BaseLoss
    as loss/ce_loss.py uses it (weight; inputs picked from the result dict by input_dict;
    loss_func computes), with the page's loss/visa_loss.py in it."""
    pkg = tmp_path / "gw_loss"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent("""
        class _Registry:
            def __init__(self):
                self.module_dict = {}
            def register_module(self):
                def add(cls):
                    self.module_dict[cls.__name__] = cls
                    return cls
                return add
        GPD_LOSS = _Registry()
    """))
    (pkg / "base_loss.py").write_text(textwrap.dedent("""
        import torch
        class BaseLoss(torch.nn.Module):
            def __init__(self, weight=1.0):
                super().__init__()
                self.weight = weight
            def forward(self, inputs):
                args = {k: inputs[v] for k, v in self.input_dict.items()}
                return self.weight * self.loss_func(**args)
    """))
    (pkg / "visa_loss.py").write_text(code)
    sys.path.insert(0, str(tmp_path))
    try:
        import gw_loss.visa_loss  # noqa: F401
        from gw_loss import GPD_LOSS
    finally:
        sys.path.remove(str(tmp_path))
    return GPD_LOSS


def test_gaussianworld_snippets(tmp_path):
    dataset_step, loss_file, config, loop_step = _blocks("GaussianWorld")
    assert "metas = {'scene_name': scene_name, 'sample_token': info['token']}" in dataset_step
    frames, labels, records = synth.make_scene(n_frames=1)
    frame = frames[0]
    # The dataset: one sample of a scene; its metas as __getitem__ builds them (metas_seq of
    # [metas] per frame), one sequence in the batch.
    scope = {"scene_name": "scene-0061", "info": {"token": frame.sample_token}}
    exec(dataset_step, scope)
    metas = [[[scope["metas"]]]]
    registry = _gaussianworld_package(tmp_path, loss_file)
    assert "dict(type='VisaLoss'" in config
    loss = registry.module_dict["VisaLoss"](weight=1.0, audits=_export(tmp_path, records))
    # The head's result dict: F = 2 supervised encoder layers of the same sample.
    ce_label = torch.from_numpy(labels.astype(np.int64)).expand(2, *synth.GRID.dims).clone()
    ce_label[ce_label == 0] = 17  # SurroundOcc: 17 empty
    ce_input = torch.randn((2, 18, 200, 200, 16), dtype=torch.float32, requires_grad=True)
    result_dict = {"ce_input": ce_input, "ce_label": ce_label}
    exec(loop_step, {"result_dict": result_dict, "i": 0, "metas": metas,
                     "visa_frames": {f.sample_token: f for f in frames}})
    assert result_dict["visa_frame"] is frame
    total = loss(result_dict)
    total.backward()
    assert total.item() > 0
    grad = ce_input.grad
    assert torch.count_nonzero(grad) > 0
    at_boxes = ce_label[:, None].expand_as(grad).clone()
    assert torch.all(grad[(at_boxes < 1) | (at_boxes > 11)] == 0), "gradient only at boxes"


def test_occworld_snippets(tmp_path):
    dataset_step, setup, loop_step = _blocks("OccWorld")
    occ3d = visa.grid("occ3d")
    frames, labels, records = synth.make_scene(n_frames=4, grid=occ3d)
    # The dataset: return_len = 2 consecutive samples of a scene from idx, two scenes in the
    # batch (bs = 2); custom_collate_fn_temporal makes metas a list of bs dicts.
    metas = []
    for b in range(2):
        scene = {"infos": {"scene-a": [{"token": f.sample_token} for f in frames]}}

        class Dataset:
            nusc_infos = scene["infos"]
            return_len = 2

        scope = {"self": Dataset(), "scene_name": "scene-a", "idx": 2 * b,
                 "metas": {"scene_token": "scene-a"}}
        exec(dataset_step, scope)
        metas.append(scope["metas"])
    assert [m["sample_tokens"] for m in metas] == [[f.sample_token for f in frames[:2]],
                                                   [f.sample_token for f in frames[2:]]]
    export = _export(tmp_path, records)
    setup = setup.replace("'data/visa/audits.jsonl'", repr(export))
    by_token = {f.sample_token: f for f in frames}
    scope = {"data_path": "data/nuscenes"}
    visa_frames_calls = []
    real = visa.frames_from_nuscenes
    visa.frames_from_nuscenes = lambda *a, **k: visa_frames_calls.append((a, k)) or by_token
    try:
        exec(setup, scope)
    finally:
        visa.frames_from_nuscenes = real
    assert visa_frames_calls == [(("data/nuscenes",), {"grid": "occ3d"})]
    # The VAE's output and the labels as train.py holds them.
    input_occs = torch.from_numpy(labels.astype(np.int64)).reshape(2, 2, *occ3d.dims).clone()
    input_occs[input_occs == 0] = 17  # Occ3D: 17 free
    logits = torch.randn((2, 2, 200, 200, 16, 18), dtype=torch.float32, requires_grad=True)
    rec = torch.nn.functional.cross_entropy(logits.flatten(0, 4), input_occs.flatten())
    loop = dict(scope, metas=metas, result_dict={"logits": logits}, input_occs=input_occs,
                global_iter=7, loss=rec, loss_dict={"RecLoss": rec.item()})
    exec(loop_step, loop)
    assert [f.sample_token for f in loop["frames"]] == [f.sample_token for f in frames]
    loop["loss"].backward()
    assert set(loop["loss_dict"]) == {"RecLoss", "visa_tax", "visa_attr", "visa_graph"}
    assert loop["loss_dict"]["visa_tax"] > 0
    # The VISA part of the gradient, alone: nonzero only at voxels of the object classes.
    logits.grad = None
    vl, _ = loop["visa_loss"](logits, loop["frames"], input_occs, seed=7)
    vl.backward()
    touched = logits.grad.abs().sum(-1) > 0
    assert touched.any()
    assert torch.all((input_occs[touched] >= 1) & (input_occs[touched] <= 10))
