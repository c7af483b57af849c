"""`VisaLoss`: the VISA losses as a torch.nn.Module, the C++ core doing the work.

    loss_fn = visa.torch.VisaLoss(audits, grid="surroundocc")      # paper defaults
    total, parts = loss_fn(logits, frames, labels, seed=step)
    # logits: (F, C, X, Y, Z) on any device (channels_last=True: (F, X, Y, Z, C)); any leading
    # dims are flattened to the F frames. labels: (F, X, Y, Z) occupancy values, any device.
    # total: 0-dim tensor on logits.device, differentiable; parts: {"tax", "attr", "graph"}
    # (detached, same reduction), for logging.

What happens per frame: the C++ core grounds the boxes, computes the losses and d(total)/d(logit)
for each voxel they read (a few thousand of the 640,000), reading CPU logits where they are;
for logits on another device (or in half precision) it first lists those voxels, and only their
rows are gathered on the logits' device and copied to the CPU. Backward puts the rows back at
their voxels (every other voxel gets zero gradient).
Reduction over frames: "mean" (default) or "sum".
"""

import json
import warnings
import weakref
from typing import Dict, Optional, Sequence, Tuple, Union

import numpy as np

try:
    import torch as _torch
except ImportError as _e:  # visa itself works without torch; this module is the loss
    raise ImportError("visa.torch needs PyTorch (torch >= 1.13; any CUDA build, since the "
                      "extension visa._core does not link torch): install torch in this "
                      f"environment ({_e})") from _e

from visa import VisaZeroLossWarning, _core
from visa import options as _make_options

__all__ = ["VisaLoss"]

# False: every call takes the two-pass path (tests compare the two paths on the CPU).
_ONE_PASS = True


class _Batch:
    """What forward computed and backward needs (not tensors autograd tracks)."""

    def __init__(self):
        # Every gradient row of every frame: its frame, its voxel ((M, 1) each, on the logits'
        # device) and its values ((M, C), times the reduction's scale, in the logits' dtype):
        # backward is zeros and one index_put_ with these (the classes broadcast), nothing else.
        self.scatter_frame = None
        self.scatter_voxel = None
        self.scatter_values = None
        self.reports = []
        self.usage = _core.BoxUsage()  # of every frame's boxes
        self.scale = 1.0
        self.channels_last = False
        self.scratch = None  # the VisaLoss's _Scratch


class _Scratch:
    """Buffers a VisaLoss reuses from call to call: fresh memory costs page faults, which cost
    more than VISA's own work on a loaded machine. The gathered rows are scratch within one
    forward; the gradient values are reused only once the batch that held them is gone (its
    backward has run and the graph is freed), so that two graphs alive at once never share.
    A training loop keeps the last step's loss (and so its graph) alive while the next forward
    runs: a few value buffers take turns."""

    MAX_VALUE_BUFFERS = 3

    def __init__(self):
        self.bufs = {}
        self.values_owners = []  # per pooled value buffer: weakref to the _Batch holding it

    def get(self, key, shape, dtype, device):
        n = int(np.prod(shape))
        t = self.bufs.get(key)
        if t is None or t.numel() < n or t.dtype != dtype or t.device != device:
            t = _torch.empty(max(n, 1), dtype=dtype, device=device)
            self.bufs[key] = t
        return t[:n].view(*shape)

    def values_for(self, batch, shape, dtype, device):
        free = [k for k, owner in enumerate(self.values_owners) if owner() is None]
        if free:
            k = free[0]
        elif len(self.values_owners) < self.MAX_VALUE_BUFFERS:
            k = len(self.values_owners)
            self.values_owners.append(None)
        else:
            return _torch.empty(shape, dtype=dtype, device=device)  # all in use
        self.values_owners[k] = weakref.ref(batch)
        return self.get(("values", k), shape, dtype, device)


class _VisaFunction(_torch.autograd.Function):
    @staticmethod
    def forward(ctx, logits, batch, plan):
        # Fresh memory is what costs here (page faults: a 92 MB dense gradient takes longer than
        # VISA's work): each row set is allocated once, in its final dtype and layout.
        shape = logits.shape[-4:]
        n_classes = shape[-1] if batch.channels_last else shape[0]
        n_voxels = logits.shape[-4:].numel() // n_classes
        # (frames, voxels, classes) or (frames, classes, voxels): a view when logits allow one.
        flat = logits.detach().reshape(-1, n_voxels, n_classes) if batch.channels_last else \
            logits.detach().reshape(-1, n_classes, n_voxels)
        parts = np.zeros(4)  # tax, attr, graph, total
        grads = []  # (frame, voxels, rows) of each frame with gradient
        for f, p in enumerate(plan):
            src = flat[f] if batch.channels_last else flat[f].t()  # (voxels, classes)
            voxels = p["voxels"]
            if voxels is None:  # one pass: the core reads the CPU logits where they are
                r = _core.frame_from_logits(p["frame"], p["grid"], p["labels"], src.numpy(),
                                            p["audits"], p["options"], p["prior"])
            else:  # two passes: only the touched voxels' rows cross to the CPU
                idx = _torch.from_numpy(voxels).to(logits.device)
                gathered = batch.scratch.get("gathered", (len(voxels), n_classes),
                                             logits.dtype, logits.device)
                _torch.index_select(src, 0, idx, out=gathered)
                rows = batch.scratch.get("rows", (len(voxels), n_classes), _torch.float64,
                                         _torch.device("cpu"))
                rows.copy_(gathered)
                rows = rows.numpy()  # (N, C), C order
                r = _core.frame_from_rows(p["frame"], p["grid"], p["labels"], voxels, rows,
                                          p["audits"], p["options"], p["prior"])
            batch.usage.merge(r.pop("usage"))
            parts += [r["tax"], r["attr"], r["graph"], r["total"]]
            batch.reports.append(r)
            if len(r["voxels"]):
                grads.append((f, r["voxels"], r["grad"]))
        if grads:
            m = sum(len(v) for _, v, _ in grads)
            on_cpu = logits.device.type == "cpu"
            values = batch.scratch.values_for(batch, (m, n_classes), logits.dtype,
                                              logits.device) if on_cpu else \
                _torch.empty((m, n_classes), dtype=logits.dtype)
            frame_of = _torch.empty((m, 1), dtype=_torch.int64)
            at = 0
            for f, v, g in grads:
                values[at:at + len(v)].copy_(_torch.from_numpy(g))
                frame_of[at:at + len(v)] = f
                at += len(v)
            if batch.scale != 1.0:
                values.mul_(batch.scale)
            voxel_of = _torch.from_numpy(np.concatenate([v for _, v, _ in grads])).view(m, 1)
            batch.scatter_values = values.to(logits.device)
            batch.scatter_frame = frame_of.to(logits.device)
            batch.scatter_voxel = voxel_of.to(logits.device)
        parts *= batch.scale
        ctx.batch = batch
        ctx.logits_shape = logits.shape
        ctx.logits_dtype = logits.dtype
        ctx.logits_device = logits.device
        ctx.n_classes = n_classes
        out = _torch.tensor(parts, dtype=logits.dtype, device=logits.device)
        total, rest = out[3].clone(), out[:3].clone()
        ctx.mark_non_differentiable(rest)
        return total, rest

    @staticmethod
    def backward(ctx, grad_total, grad_rest):
        # The dense gradient: zeros, then every frame's rows in one index_put_ (the floor any
        # sparse gradient of these logits pays; python_visa_loss_bench measures it beside this).
        batch = ctx.batch
        grad = _torch.zeros(ctx.logits_shape, dtype=ctx.logits_dtype, device=ctx.logits_device)
        if batch.scatter_values is not None:
            values = batch.scatter_values
            # loss.backward() seeds 1: no multiply then (checked on the CPU only, where it
            # costs no device synchronization).
            if grad_total.device.type != "cpu" or float(grad_total) != 1.0:
                values = values * grad_total.to(ctx.logits_dtype)
            _put_rows(grad, ctx.n_classes, batch.channels_last, batch.scatter_frame,
                      batch.scatter_voxel, values)
        return grad, None, None


def _put_rows(grad, n_classes, channels_last, frame_of, voxel_of, values):
    """grad[frame, :, voxel] = values row by row (channels first; [frame, voxel, :] channels
    last), as one index_put_ whose class index broadcasts: no (M, C) index is made."""
    n_voxels = grad.shape[-4:].numel() // n_classes
    classes = _torch.arange(n_classes, device=grad.device).view(1, n_classes)
    if channels_last:
        view, index = grad.view(-1, n_voxels, n_classes), (frame_of, voxel_of, classes)
    else:
        view, index = grad.view(-1, n_classes, n_voxels), (frame_of, classes, voxel_of)
    view.index_put_(index, values)


class VisaLoss(_torch.nn.Module):
    """L_VISA = lambda_tax L_tax + lambda_attr L_attr + lambda_graph L_graph over a batch.

    audits: a visa.AuditSource. grid: "surroundocc" (GaussianWorld, GaussianFormer; 200x200x16,
    LIDAR_TOP frame) or "occ3d" (OccWorld; 200x200x16, ego frame). options: visa.options(...)
    or a dict of its fields (default: the paper's). channels_last: logits are (..., X, Y, Z, C)
    instead of (..., C, X, Y, Z). reduction: "mean" or "sum" over the frames.

    A call whose boxes no loss used, boxes mostly outside the grid, and a share of used boxes
    below `warn_below_share` over `warn_every` calls each raise a visa.VisaZeroLossWarning
    naming the most common reason; last_reports says per box why each loss did not use it
    (box["not_used"], e.g. {"tax": "few_voxels"}).

    Sampling (the voxel and box caps, the edge cap, jitter): each call draws a fresh sample
    unless a seed is given, so that over epochs every object of a crowded frame gets its turn.
    The fresh seed comes from torch's default generator (torch.manual_seed makes a run
    repeat) and is kept in `last_seed`. A seed is given by forward(..., seed=s) for that call,
    or for every call by seed=s here or a non-zero options seed; the same seed gives the same
    sample.
    """

    def __init__(self, audits, grid: Union[str, "_core.Grid"] = "surroundocc",
                 options: Union[None, dict, "_core.Options"] = None, channels_last: bool = False,
                 reduction: str = "mean", warn_every: int = 100, warn_below_share: float = 0.1,
                 seed: Optional[int] = None) -> None:
        super().__init__()
        if reduction not in ("mean", "sum"):
            raise ValueError(f"reduction {reduction!r}: expected 'mean' or 'sum'")
        if isinstance(options, dict):
            options = _make_options(**options)
        self.audits = audits
        self.grid = _core.grid(grid) if isinstance(grid, str) else grid
        self.options = options if options is not None else _core.Options()
        self.channels_last = bool(channels_last)
        self.reduction = reduction
        self.last_reports = []  # per frame of the last call: losses, counts, per-box report
        self._monitor = _core.UsageMonitor(self.grid, int(warn_every), float(warn_below_share))
        fields = json.loads(self.options.to_json())
        self._dataset_prior = fields.get("prior") == "dataset_confusion"
        if seed is None and fields.get("seed", 0) != 0:
            seed = fields["seed"]
        self.seed = None if seed is None else int(seed)
        self.last_seed = None  # the seed of the last call's sample
        self._scratch = _Scratch()
        lambdas = ("lambda_tax", "lambda_attr", "lambda_graph")
        if all(fields.get(k) == 0 for k in lambdas):
            paper = json.loads(_core.Options().to_json())
            warnings.warn("lambda_tax, lambda_attr and lambda_graph are all 0: the VISA loss is 0 "
                          "whatever the logits; set one above 0 (the paper's: " +
                          ", ".join(f"{k}={paper[k]}" for k in lambdas) + ")",
                          VisaZeroLossWarning, stacklevel=2)

    def extra_repr(self) -> str:
        """What print(model) shows: the grid, the layout, the reduction, the seed, the options
        that differ from the paper's, and the audit source (its kind and origin)."""
        changed = _changed_options(self.options)
        parts = [f"grid={self.grid.name!r}", f"channels_last={self.channels_last}",
                 f"reduction={self.reduction!r}",
                 f"seed={self.seed}" if self.seed is not None else "seed=fresh per call",
                 f"options={changed}" if changed else "options=paper defaults",
                 f"audits={self.audits!r}"]
        return ", ".join(parts)

    def touched_voxels(self, frame: "_core.Frame", labels, num_classes: int = 18,
                       seed: Optional[int] = None) -> np.ndarray:
        """The flat voxel indices ([x, y, z] C order) whose logits this frame's losses read."""
        opts = self._options(seed)
        self.audits.fetch(frame.audit_keys())
        return _core.touched_voxels(frame, self.grid, _labels_array(labels, self.grid), num_classes,
                                    self.audits._impl, opts, self._prior(opts))

    def forward(self, logits: "_torch.Tensor", frames: Sequence["_core.Frame"], labels,
                seed: Optional[int] = None) -> Tuple["_torch.Tensor", Dict[str, "_torch.Tensor"]]:
        """(total, {"tax", "attr", "graph"}) for the frames; see the module doc for shapes."""
        dims = tuple(self.grid.dims)
        layout = (f"(frames..., X, Y, Z, C) = (F, {dims[0]}, {dims[1]}, {dims[2]}, C)"
                  if self.channels_last else
                  f"(frames..., C, X, Y, Z) = (F, C, {dims[0]}, {dims[1]}, {dims[2]})")
        if not isinstance(logits, _torch.Tensor):
            raise ValueError(f"logits: expected a torch.Tensor {layout}, got "
                             f"{type(logits).__name__}")
        if logits.dim() < 5:
            raise ValueError(f"logits: got shape {tuple(logits.shape)}; expected {layout} for "
                             f"the {self.grid.name} grid (a single frame needs a leading 1)")
        if not logits.is_floating_point():
            raise ValueError(f"logits: expected floating point, got {logits.dtype}")
        spatial = tuple(logits.shape[-4:-1] if self.channels_last else logits.shape[-3:])
        if spatial != dims:
            other = tuple(logits.shape[-3:] if self.channels_last else logits.shape[-4:-1])
            hint = ""
            if other == dims:
                hint = (" (the logits look channels first: drop channels_last=True)"
                        if self.channels_last else
                        " (the logits look channels last: pass channels_last=True)")
            raise ValueError(f"logits: got shape {tuple(logits.shape)}; expected {layout} for "
                             f"the {self.grid.name} grid{hint}")
        num_classes = logits.shape[-1] if self.channels_last else logits.shape[-4]
        n_frames = int(np.prod(logits.shape[:-4]))
        if n_frames == 0:
            raise ValueError(f"logits: got shape {tuple(logits.shape)}, which holds 0 frames; "
                             f"expected {layout} with F >= 1 (an empty batch has no loss: skip "
                             "the step, or leave it out of the data loader)")
        frames = _frame_list(frames)
        if len(frames) != n_frames:
            raise ValueError(f"frames: {len(frames)} given for {n_frames} frames of logits")
        label_list = _split_labels(labels, n_frames, self.grid)
        opts = self._options(seed)
        prior = self._prior(opts)
        keys = [k for fr in frames for k in fr.audit_keys()]
        self.audits.fetch(keys)
        # CPU logits of a dtype the core reads (float32, float64) take one pass over the logits
        # in place; others (a GPU, half precision) first list the voxels the losses read, so
        # that only those rows are gathered and converted. Both give the same result.
        one_pass = _ONE_PASS and logits.device.type == "cpu" and \
            logits.dtype in (_torch.float32, _torch.float64)
        plan = []
        for fr, lab in zip(frames, label_list):
            voxels = None if one_pass else _core.touched_voxels(
                fr, self.grid, lab, num_classes, self.audits._impl, opts, prior)
            plan.append({"frame": fr, "grid": self.grid, "labels": lab, "voxels": voxels,
                         "dims": dims, "audits": self.audits._impl, "options": opts,
                         "prior": prior})
        batch = _Batch()
        batch.scratch = self._scratch
        batch.scale = 1.0 / max(n_frames, 1) if self.reduction == "mean" else 1.0
        batch.channels_last = self.channels_last
        total, rest = _VisaFunction.apply(logits, batch, plan)
        self.last_reports = batch.reports
        for message in self._monitor.observe(batch.usage):
            warnings.warn(message, VisaZeroLossWarning, stacklevel=2)
        if batch.usage.boxes == 0:
            warnings.warn(f"no box in the {len(frames)} frame(s) given (boxes=[]): the VISA "
                          "losses are 0; give each Frame its annotated boxes (visa.Box) or build "
                          "the frames with visa.frames_from_nuscenes", VisaZeroLossWarning,
                          stacklevel=2)
        return total, {"tax": rest[0], "attr": rest[1], "graph": rest[2]}

    def prefetch(self, frames: Sequence["_core.Frame"]) -> None:
        """Starts loading the audits of these frames (the next batch) in the background."""
        self.audits.prefetch([k for fr in frames for k in fr.audit_keys()])

    def _options(self, seed):
        if seed is None:
            seed = self.seed
        if seed is None:
            seed = int(_torch.randint(0, 2**62, (1,)).item())  # fresh, from torch's generator
        self.last_seed = int(seed)
        o = self.options.copy()
        o.seed = int(seed)
        return o

    def _prior(self, opts):
        return self.audits.dataset_prior(self.options) if self._dataset_prior else None


def _frame_list(frames) -> list:
    """`frames` as a list of visa.Frame, or a ValueError saying what was given and what to pass."""
    how = ("pass a list of visa.Frame, one per frame of logits (from visa.frames_from_nuscenes: "
           "[frames[token] for token in batch_tokens])")
    if isinstance(frames, _core.Frame):
        raise ValueError(f"frames: got one visa.Frame; {how}, e.g. [frame] for a single frame")
    if isinstance(frames, (str, bytes)):
        raise ValueError(f"frames: got a string ({frames[:40]!r}); {how}")
    if isinstance(frames, dict):
        raise ValueError(f"frames: got a dict of {len(frames)} entries (frames_from_nuscenes' "
                         f"token -> Frame?); {how}")
    frames = list(frames)
    for i, fr in enumerate(frames):
        if isinstance(fr, str):
            raise ValueError(f"frames[{i}]: got a sample token ({fr!r}), not a visa.Frame; {how}")
        if not isinstance(fr, _core.Frame):
            raise ValueError(f"frames[{i}]: got {type(fr).__name__}, not a visa.Frame; {how}")
    return frames


def _changed_options(options) -> Dict[str, object]:
    """The fields of `options` that differ from the paper's defaults (the seed aside)."""
    mine, paper = json.loads(options.to_json()), json.loads(_core.Options().to_json())
    return {k: v for k, v in mine.items() if k != "seed" and paper.get(k) != v}


def _labels_array(labels, grid):
    if isinstance(labels, _torch.Tensor):
        labels = labels.detach().to("cpu")
        if labels.is_floating_point():
            raise ValueError("labels: expected integer occupancy values, got floating point")
        labels = labels.numpy()
    a = np.asarray(labels)
    if a.size != grid.voxel_count:
        raise ValueError(f"labels: got shape {a.shape} ({a.size} values); expected one frame of "
                         f"the {grid.name} grid, (X, Y, Z) = {tuple(grid.dims)}")
    if a.dtype != np.uint8:
        if a.size and (a.min() < 0 or a.max() > 255):
            raise ValueError("labels: occupancy values must lie in [0, 255]")
        a = a.astype(np.uint8)
    return np.ascontiguousarray(a).reshape(-1)


def _split_labels(labels, n_frames, grid):
    if isinstance(labels, (list, tuple)):
        if len(labels) != n_frames:
            raise ValueError(f"labels: {len(labels)} given for {n_frames} frames")
        return [_labels_array(lab, grid) for lab in labels]
    arr = labels if isinstance(labels, _torch.Tensor) else np.asarray(labels)
    count = arr.numel() if isinstance(arr, _torch.Tensor) else arr.size
    if count != n_frames * grid.voxel_count:
        d = tuple(grid.dims)
        raise ValueError(f"labels: got shape {tuple(arr.shape)}; expected (frames..., X, Y, Z) = "
                         f"({n_frames}, {d[0]}, {d[1]}, {d[2]}) for {n_frames} frames of the "
                         f"{grid.name} grid, or a list of {n_frames} arrays {d}")
    labels = arr
    flat = labels.reshape(n_frames, -1)
    return [_labels_array(flat[f], grid) for f in range(n_frames)]
