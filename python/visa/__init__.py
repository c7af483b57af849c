"""VISA for PyTorch trainers: the VISA losses (L_tax, L_attr, L_graph) computed by the C++ core.

    import visa, visa.torch
    audits = visa.AuditSource.from_jsonl("audits.jsonl")        # or .from_bank("bank/")
    loss_fn = visa.torch.VisaLoss(audits, grid="surroundocc")
    frame = visa.Frame(scene_token=..., sample_token=..., frame_index=3, boxes=[
        visa.Box(instance_token="6dd2...", box_index=0, cls="bus",
                 center=(x, y, z), size=(w, l, h), yaw=yaw)])    # boxes in the grid's frame
    total, parts = loss_fn(logits, [frame], labels)             # logits (F, 18, X, Y, Z)
    (main_loss + total).backward()

See docs/pytorch.md. `visa._core` is the C++ extension; `visa.v1` the generated gRPC modules.
"""

import json as _json


class VisaZeroLossWarning(UserWarning):
    """VisaLoss used none (or persistently few) of the boxes given, or most boxes lie outside
    the grid: the VISA losses are 0 (or near it) for a reason the message names. Filter it with
    warnings.filterwarnings("ignore", category=visa.VisaZeroLossWarning), or make it an error
    with "error"."""


from visa._core import Box, Frame, Grid, class_of_category, grid  # noqa: F401
from visa._core import Options as _Options
from visa.fetch import AuditSource  # noqa: F401

__all__ = ["AuditSource", "Box", "Frame", "Grid", "VisaZeroLossWarning", "class_of_category", "grid",
           "options"]


def options(**fields):
    """VisaOptions with the given fields changed from the paper's defaults.

    The names are those of trainer/visa_options.h (lambda_tax, use_graph, label_filter="same_class",
    prior="dataset_confusion", seed, object_channels=[...], ...); an unknown name or a bad value
    raises ValueError naming it.
    """
    return _Options.from_json(_json.dumps(fields))
