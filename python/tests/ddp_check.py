"""The DDP recipe (python/examples/ddp_train.py) run by torchrun on 2 ranks and on 1, against one
real `visa serve`; shared by test_ddp.py and test_pip_install.py (which runs it with the venv's
interpreter)."""

import json
import os
import subprocess

import torch

import synth
import visa
import serving

RECIPE = os.path.join(os.environ["VISA_SOURCE_DIR"], "python", "examples", "ddp_train.py")


def write_batch(served, path):
    """Two frames whose boxes are the served audits' instances, their labels and per-voxel
    features, saved for the recipe."""
    frames, labels = serving.frames_of(served["crops"], visa, synth)
    gen = torch.Generator().manual_seed(3)
    features = torch.randn((len(frames), 4, *synth.GRID.dims), generator=gen,
                           dtype=torch.float64)
    torch.save({"features": features, "labels": torch.from_numpy(labels), "frames": frames}, path)


def run_recipe(python, served, d, ranks, env=None):
    """Runs the recipe with `ranks` processes; returns (gradients, per-rank reports)."""
    out = str(d / f"grads-{ranks}.pt")
    # --redirects 1 --tee 2: torch 1.13's torchrun cannot parse its own default "0" under
    # Python 3.11 (its Std flag enum iterates without NONE); any torch takes these.
    p = subprocess.run([python, "-m", "torch.distributed.run", "--standalone", "--nnodes", "1",
                        "--nproc_per_node", str(ranks), "--redirects", "1", "--tee", "2",
                        "--log_dir", str(d / f"torchrun-{ranks}"), RECIPE, "--server", served["address"],
                        "--token-file", served["reader_tokens"], "--batch", str(d / "batch.pt"),
                        "--out", out], capture_output=True, text=True, timeout=600, env=env,
                       cwd=str(d))
    assert p.returncode == 0, p.stdout + p.stderr
    reports = [json.load(open(f"{out}.rank{r}.json")) for r in range(ranks)]
    return torch.load(out), reports


def check_ddp_equals_one_process(python, served, d, env=None):
    write_batch(served, d / "batch.pt")
    ddp, ranks = run_recipe(python, served, d, 2, env)
    one, [single] = run_recipe(python, served, d, 1, env)
    assert [r["world"] for r in ranks] == [2, 2] and single["world"] == 1
    assert [r["frames"] for r in ranks] == [["sample-0"], ["sample-1"]]
    for r in ranks:
        assert r["visa"] > 0, r  # VISA's loss took part on both ranks
        assert r["fetch"]["source_calls"] >= 1, "each rank fetched from the server itself"
    # Both losses are means over frames and DDP averages the ranks' gradients.
    assert abs(sum(r["visa"] for r in ranks) / 2 - single["visa"]) < 1e-9
    assert set(ddp) == set(one) == {"proj.weight", "proj.bias"}
    for k in one:
        diff = (ddp[k] - one[k]).abs().max().item()
        assert diff <= 1e-6, (k, diff)
        assert one[k].abs().max().item() > 1e-3, k
    return ranks, single
