"""VISA under DistributedDataParallel: one training step of a tiny occupancy head, cross-entropy
plus VISA's loss, on as many ranks as torchrun starts (CPU and gloo here; NCCL on GPUs the
same). Each rank opens its own AuditSource.from_server after torchrun started it (a gRPC
channel does not survive a fork) and reads the audits of its own share of the global batch.

    torchrun --standalone --nproc_per_node 2 python/examples/ddp_train.py \
        --server audit-host:50051 --token-file reader.token --batch batch.pt --out grads.pt

(torch 1.13 under Python 3.11, Debian 12's: add --redirects 1 --tee 2, since that torchrun
cannot parse its default --redirects 0 there.)

--batch: a torch.save'd dict {"features": (N, C_in, X, Y, Z), "labels": (N, X, Y, Z),
"frames": [N visa.Frame]} (visa.Frame pickles); rank r takes frames r*N/W .. (r+1)*N/W - 1.
--out: rank 0 writes the parameters' gradients after DDP's all-reduce (they equal one process's
over the whole batch: both losses are means over frames, and DDP averages over ranks), and every
rank writes its losses and audit-fetch counters to <out>.rank<r>.json.
"""

import argparse
import json

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch.nn.parallel import DistributedDataParallel

import visa
import visa.torch


class OccupancyHead(torch.nn.Module):
    """Per-voxel class scores from per-voxel features: (B, C_in, X, Y, Z) -> (B, 18, X, Y, Z)."""

    def __init__(self, in_channels=4, classes=18):
        super().__init__()
        self.proj = torch.nn.Conv3d(in_channels, classes, kernel_size=1)

    def forward(self, x):
        return self.proj(x)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--token-file", required=True)
    ap.add_argument("--batch", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    dist.init_process_group("gloo")  # torchrun sets RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT
    rank, world = dist.get_rank(), dist.get_world_size()
    audits = visa.AuditSource.from_server(args.server, token_file=args.token_file,
                                          view="training")
    visa_loss = visa.torch.VisaLoss(audits, grid="surroundocc")

    torch.manual_seed(0)  # the same initial weights on every rank (DDP also broadcasts them)
    model = DistributedDataParallel(OccupancyHead().double())

    batch = torch.load(args.batch)
    n = len(batch["frames"])
    if n % world:
        raise SystemExit(f"--batch: {n} frames do not split over {world} ranks")
    mine = slice(rank * n // world, (rank + 1) * n // world)
    features, labels, frames = batch["features"][mine], batch["labels"][mine], \
        batch["frames"][mine]

    logits = model(features)
    ce = F.cross_entropy(logits, labels.long())
    # seed: the same voxel and box sample in every rank and run (fresh per step in training).
    vl, parts = visa_loss(logits, frames, labels, seed=args.seed)
    (ce + vl).backward()

    with open(f"{args.out}.rank{rank}.json", "w") as f:
        json.dump({"world": world, "ce": ce.item(), "visa": vl.item(),
                   "parts": {k: v.item() for k, v in parts.items()},
                   "frames": [fr.sample_token for fr in frames], "fetch": audits.stats()}, f)
    if rank == 0:
        torch.save({k: p.grad for k, p in model.module.named_parameters()}, args.out)
    dist.destroy_process_group()


if __name__ == "__main__":
    main()
