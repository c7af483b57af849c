"""VISA for PyTorch trainers: the VISA losses (L_tax, L_attr, L_graph) computed by the C++ core.

    import visa, visa.torch
    audits = visa.AuditSource.from_jsonl("audits.jsonl")        # or .from_bank("bank/")
    loss_fn = visa.torch.VisaLoss(audits, grid="surroundocc")
    frames = visa.frames_from_nuscenes("data/nuscenes", grid="surroundocc")  # token -> Frame
    total, parts = loss_fn(logits, [frames[sample_token]], labels)  # logits (F, 18, X, Y, Z)
    (main_loss + total).backward()

See docs/pytorch.md. `visa._core` is the C++ extension; `visa.v1` the generated gRPC modules;
`visa.client` the gRPC client (grpcio only); `visa.errors` the errors (visa.Error and its
subclasses, also here). `import visa` does not import torch: `visa.torch` does, when used.
"""

import json as _json
from typing import Any as _Any
from typing import Dict as _Dict
from typing import Optional as _Optional

from visa.errors import (Error, FailedPrecondition, InvalidArgument, NotFound,  # noqa: F401
                         PermissionDenied, Unauthenticated, Unavailable)

try:
    from visa._version import __version__  # written by the build (python/CMakeLists.txt)
except ImportError:  # the sources themselves, not a build
    __version__ = "0+unknown"


class VisaZeroLossWarning(UserWarning):
    """VisaLoss used none (or persistently few) of the boxes given, or most boxes lie outside
    the grid: the VISA losses are 0 (or near it) for a reason the message names. Filter it with
    warnings.filterwarnings("ignore", category=visa.VisaZeroLossWarning), or make it an error
    with "error"."""


# The C++ extension. Without it (a checkout without a build, a platform it was not built for)
# visa.client and visa.errors still work; the names that need it raise ImportError saying so.
try:
    from visa._core import Box, Frame, Grid, class_of_category, grid  # noqa: F401
    from visa._core import Options as _Options
    from visa._core import frames_from_nuscenes as _frames_from_nuscenes
    from visa.fetch import AuditSource  # noqa: F401
    _core_error = None
except ImportError as _e:
    _core_error = _e

    def __getattr__(name: str) -> _Any:
        if name in ("AuditSource", "Box", "Frame", "Grid", "class_of_category", "grid"):
            raise ImportError(
                f"visa.{name} needs the C++ extension visa._core, which did not import "
                f"({_core_error}); install the package with `pip install ./python` (it builds "
                "the extension), or use visa.client, which needs only grpcio") from _core_error
        raise AttributeError(f"module 'visa' has no attribute {name!r}")

__all__ = ["AuditSource", "Box", "Error", "FailedPrecondition", "Frame", "Grid",
           "InvalidArgument", "NotFound", "PermissionDenied", "Unauthenticated", "Unavailable",
           "VisaZeroLossWarning", "__version__", "class_of_category", "frames_from_nuscenes",
           "grid", "options"]


_SPLITS = ("train", "val", "test", "mini_train", "mini_val")


class _Frames(dict):
    """frames_from_nuscenes' dict: a sample token it lacks raises visa.NotFound (a KeyError)
    saying which split holds the sample and what to pass, not a bare KeyError."""

    def __init__(self, frames, dataroot, version, split, grid_name):
        super().__init__(frames)
        self._how = (str(dataroot), version, split, grid_name)

    def __missing__(self, token):
        dataroot, version, split, grid_name = self._how
        where = None
        for other in (s for s in _SPLITS if split is not None and s != split):
            try:  # an error path: reading the other splits' tables once is acceptable here
                if token in _frames_from_nuscenes(dataroot, version, other, grid_name):
                    where = other
                    break
            except (ValueError, FileNotFoundError):
                continue  # a split this version does not have
        built = f"the {len(self)} frames of split {split!r} of {version}"
        if where is not None:
            raise NotFound(f"sample token {token!r} is not among {built}: it is a sample of split "
                           f"{where!r}; build the frames with split=None (every scene, for the "
                           f"training and the validation loop) or split={where!r}")
        raise NotFound(f"sample token {token!r} is not among {built} at {dataroot} (nor in another "
                       "split): is it a sample token of this dataroot and version?")


def frames_from_nuscenes(dataroot: str, version: str = "v1.0-trainval",
                         split: _Optional[str] = "train", grid: str = "occ3d",
                         tracks: _Optional[str] = None) -> _Dict[str, "Frame"]:
    """The training frames of a nuScenes split, read by the C++ reader (no devkit needed).

    Returns a dict sample token -> visa.Frame, in scene order: the split's scenes as they come in
    the scene table, each scene's samples in time order (so `frames.values()` walks the split the
    way a sequential loader does, and `frames[metas["sample_token"]]` looks one up). Each frame
    holds the sample's boxes of the 10 object classes in the grid's frame ("occ3d": the ego frame
    at the LIDAR_TOP key frame; "surroundocc": the LIDAR_TOP frame), in `sample['anns']` order,
    with their instance tokens; `box_index` is the annotation's position in `sample['anns']`.

    `split`: "train", "val" (v1.0-mini: its mini splits), "test", "mini_train", "mini_val", or
    None for every scene (what a loop that also validates needs); the split's scenes missing
    from the tables are skipped. A sample token the dict lacks raises visa.NotFound (a KeyError)
    naming the split that holds it and what to pass. Raises
    FileNotFoundError for a missing dataroot or table, ValueError for a bad split or grid.
    Reading v1.0-trainval's tables takes seconds; do it once at start-up.

    `tracks`: a nuScenes tracking submission (`visa track`'s output, or any tracker's) whose
    boxes take the place of the annotations: each frame holds the tracked boxes of its sample,
    with the tracker's class and the track's key `track-<scene token>-<tracking id>` as the
    instance token, the key `visa extract --tracks` gives their crops (docs/tracks.md). A file
    that does not validate raises visa.InvalidArgument naming its line, record and field.
    """
    if _core_error is not None:
        __getattr__("Frame")
    return _Frames(_frames_from_nuscenes(str(dataroot), version, split, grid,
                                         None if tracks is None else str(tracks)),
                   dataroot, version, split, grid)


def options(**fields: _Any) -> "_Options":
    """VisaOptions with the given fields changed from the paper's defaults.

    The names are those of trainer/visa_options.h (lambda_tax, use_graph, label_filter="same_class",
    prior="dataset_confusion", seed, object_channels=[...], ...); an unknown name or a bad value
    raises ValueError naming it.
    """
    if _core_error is not None:
        __getattr__("Frame")
    return _Options.from_json(_json.dumps(fields))
