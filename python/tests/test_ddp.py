"""The DistributedDataParallel recipe of docs/pytorch.md (python/examples/ddp_train.py):
`torchrun --nproc_per_node 2` on the CPU (gloo), each rank with its own
AuditSource.from_server against one real `visa serve`, a tiny occupancy head under DDP with
VISA's loss added to cross-entropy; its gradients equal those of one process over the same
global batch, to 1e-6."""

import sys

import pytest

import ddp_check
import serving


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serving.served_bank(tmp_path_factory.mktemp("ddp")) as s:
        yield s


def test_two_ranks_equal_one_process(served, tmp_path):
    ddp_check.check_ddp_equals_one_process(sys.executable, served, tmp_path)
