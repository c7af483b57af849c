"""`cmake --install build --component python` gives a package that the system Python imports
from the install directory alone (no build tree, no PYTHONPATH to the sources)."""

import os
import subprocess
import sys
import sysconfig


def test_installed_package_imports_and_computes(tmp_path):
    build = os.environ["VISA_BUILD_DIR"]
    env = dict(os.environ, DESTDIR=str(tmp_path))
    p = subprocess.run(["cmake", "--install", build, "--component", "python"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    cache = open(os.path.join(build, "CMakeCache.txt")).read()
    line = next(l for l in cache.splitlines() if l.startswith("VISA_PYTHON_INSTALL_DIR:"))
    site = str(tmp_path) + line.split("=", 1)[1]
    assert os.path.isfile(os.path.join(site, "visa", "torch.py"))
    script = (
        "import torch, visa, visa.torch, visa.client\n"
        "from visa.v1 import version_pb2\n"
        "print(visa.__file__)\n"
        "f = visa.Frame(sample_token='s', boxes=[visa.Box(instance_token='a', box_index=0,"
        " cls='car', center=(0.2, 0.3, -1.0), size=(1.9, 4.5, 1.6))])\n"
        "labels = torch.zeros(1, 200, 200, 16, dtype=torch.uint8)\n"
        "print(len(visa.torch.VisaLoss(visa.AuditSource.from_records([])).touched_voxels(f, labels[0])))\n"
        "try:\n"
        "    visa.AuditSource.from_server('127.0.0.1:1', token='t', timeout=3)\n"
        "except ConnectionError as e:\n"
        "    print('UNAVAILABLE' in str(e))\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = site
    p = subprocess.run([sys.executable, "-c", script], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.split()
    assert lines[0].startswith(site), lines
    assert lines[1] == "0"  # no audits: nothing touched
    assert lines[2] == "True"  # the gRPC source works from the installed extension
    # The default destination is the interpreter's own platform site directory.
    assert line.split("=", 1)[1] == sysconfig.get_path("platlib")
