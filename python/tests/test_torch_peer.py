"""The PyTorch peer of VisaLoss (bench/baselines/visa_torch.py: the losses in vectorized
PyTorch, autograd for the gradient) gives the C++ core's losses and gradient on the same frame
(trainer_bench --dump), so that timing the two beside each other compares equal work; and its
check fails when they differ."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

sys.path.insert(0, os.path.join(os.environ["VISA_SOURCE_DIR"], "bench", "baselines"))
import visa_torch  # noqa: E402
from visa_numpy import Frame  # noqa: E402

TRAINER_BENCH = os.path.join(os.environ["VISA_BUILD_DIR"], "bench", "trainer_bench")


@pytest.fixture(scope="module", params=[15, 60])
def dump(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"frame-{request.param}")
    p = subprocess.run([TRAINER_BENCH, "--boxes", str(request.param), "--iters", "1", "--dump",
                        str(d)], capture_output=True, text=True, timeout=300)
    assert p.returncode in (0, 1), p.stderr  # 1: a missed time target, the dump is written
    assert os.path.exists(d / "frame.json"), p.stderr
    return str(d)


def test_losses_and_gradient_equal_the_cpp_core(dump):
    f = Frame(dump)
    loss_rel, grad_rel = visa_torch.check(f)
    assert loss_rel <= 1e-9 and grad_rel <= 1e-9
    # Every loss is exercised, and the gradient is not trivially zero.
    assert f.result["tax_boxes"] > 0 and f.result["graph_nodes"] > 1
    assert np.abs(f.grad_values).max() > 0


def test_the_check_fails_when_a_loss_differs(dump):
    f = Frame(dump)
    f.result["graph"] *= 1 + 1e-6
    with pytest.raises(SystemExit, match="values differ"):
        visa_torch.check(f)


def test_the_check_fails_when_the_gradient_differs(dump):
    f = Frame(dump)
    f.grad_values[len(f.grad_values) // 2, 3] += 1e-6 * np.abs(f.grad_values).max()
    with pytest.raises(SystemExit, match="gradient rel"):
        visa_torch.check(f)


def test_float32_training_run_is_close_to_the_float64_check(dump):
    f = Frame(dump)
    logits = torch.from_numpy(f.logits).requires_grad_(True)
    _, out = visa_torch.step(f, logits)
    assert abs(float(out[3]) - f.result["total"]) <= 1e-4 * abs(f.result["total"])
    assert logits.grad.dtype == torch.float32
