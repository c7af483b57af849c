"""`pip install --no-build-isolation ./python` into a fresh `python3 -m venv
--system-site-packages` (torch, numpy and grpcio from Debian), reusing this build tree
(VISA_CMAKE_BUILD_DIR, so no second compile), then from a folder outside the repository: the
package imports from the venv, its version is `visa version`'s, it fetches audits from a real
`visa serve`, VisaLoss runs forward and backward, and the 2-rank DDP recipe passes with the
venv's interpreter; `pip uninstall visa` leaves nothing behind."""

import glob
import os
import subprocess
import textwrap

import pytest

import ddp_check
import serving

SOURCE = os.environ["VISA_SOURCE_DIR"]
BUILD = os.environ["VISA_BUILD_DIR"]


def _run(argv, **kw):
    p = subprocess.run(argv, capture_output=True, text=True, timeout=900, **kw)
    assert p.returncode == 0, f"{argv}:\n{p.stdout}\n{p.stderr}"
    return p.stdout


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    d = tmp_path_factory.mktemp("venv")
    _run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(d / "env")])
    python = str(d / "env" / "bin" / "python")
    # The environment the user's shell would have: no PYTHONPATH into the build tree.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(VISA_CMAKE_BUILD_DIR=BUILD, PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1")
    _run([python, "-m", "pip", "install", "--no-build-isolation", os.path.join(SOURCE, "python")],
         env=env, cwd=str(d))
    site = _run([python, "-c", "import sysconfig; print(sysconfig.get_path('platlib'))"],
                env=env).strip()
    return {"python": python, "env": env, "dir": d, "site": site}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serving.served_bank(tmp_path_factory.mktemp("pip-served")) as s:
        yield s


def test_installed_package_serves_a_training_step(venv, served, tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    assert not str(outside).startswith(SOURCE)
    script = textwrap.dedent(f"""
        import sys
        import visa, visa.client
        print(visa.__file__)
        print(visa.__version__)
        print("torch" in sys.modules)
        import torch, visa.torch
        audits = visa.AuditSource.from_server({served['address']!r},
                                              token_file={served['reader_tokens']!r})
        keys = {served['keys']!r}
        print(audits.fetch(keys + ["missing-key"]))
        import numpy as np
        sys.path.insert(0, {os.path.join(SOURCE, 'python', 'tests')!r})
        import synth, serving
        frames, labels = serving.frames_of({served['crops']!r}, visa, synth)
        logits = torch.randn((2, 18, 200, 200, 16), dtype=torch.float64, requires_grad=True)
        total, parts = visa.torch.VisaLoss(audits)(logits, frames, labels, seed=2)
        total.backward()
        print(total.item() > 0, int(torch.count_nonzero(logits.grad)) > 0)
    """)
    out = _run([venv["python"], "-c", script], env=venv["env"], cwd=str(outside)).splitlines()
    assert out[0].startswith(venv["site"]), out
    version = _run([os.path.join(BUILD, "bin", "visa"), "version"]).split()[1]
    assert out[1] == version
    assert out[2] == "False"  # import visa does not import torch
    assert out[3] == "['missing-key']"
    assert out[4] == "True True"
    # pip's own view of it.
    shown = _run([venv["python"], "-m", "pip", "show", "visa"], env=venv["env"])
    assert f"Version: {version}" in shown
    # The installed extension links no torch library.
    [core] = glob.glob(os.path.join(venv["site"], "visa", "_core*.so"))
    needed = _run(["readelf", "-d", core])
    assert "(NEEDED)" in needed and "torch" not in needed and "c10" not in needed
    for f in ("py.typed", "_core.pyi", "errors.py", "v1/audit_service_pb2.py"):
        assert os.path.isfile(os.path.join(venv["site"], "visa", f)), f


def test_ddp_recipe_in_the_venv(venv, served, tmp_path):
    env = dict(venv["env"], VISA_SOURCE_DIR=SOURCE)
    ddp_check.check_ddp_equals_one_process(venv["python"], served, tmp_path, env)


def test_a_build_dir_that_is_no_cmake_tree_is_refused(venv, tmp_path):
    env = dict(venv["env"], VISA_CMAKE_BUILD_DIR=str(tmp_path))
    p = subprocess.run([venv["python"], "-m", "pip", "install", "--no-build-isolation",
                        os.path.join(SOURCE, "python")], env=env, capture_output=True, text=True,
                       timeout=300, cwd=str(tmp_path))
    assert p.returncode != 0
    assert f"VISA_CMAKE_BUILD_DIR={tmp_path} is not a CMake build tree" in p.stdout + p.stderr


def test_uninstall_leaves_nothing(venv):
    _run([venv["python"], "-m", "pip", "uninstall", "-y", "visa"], env=venv["env"])
    left = [p for p in os.listdir(venv["site"]) if p.lower().startswith("visa")]
    assert left == [], left
    p = subprocess.run([venv["python"], "-c", "import visa"], env=venv["env"],
                       capture_output=True, text=True, cwd=str(venv["dir"]))
    assert p.returncode != 0 and "No module named 'visa'" in p.stderr
