"""The build step of `pip install ./python` (pyproject.toml): the project's CMake builds the
target visa_python (the extension visa._core, the gRPC modules, the Python sources, assembled in
<build>/python/visa), and that directory becomes the wheel's `visa` package.

Which CMake tree: $VISA_CMAKE_BUILD_DIR when set (an existing tree, e.g. `build` of `cmake
--preset default`; it is brought up to date with `cmake --build`, a no-op when it is), else
python/build/cmake, configured here for this interpreter (Release, no tests or benchmarks;
kept, so a second install only rebuilds what changed). The CMake tree's interpreter must be
this one: a tree built for another Python is refused, naming both.
"""

import os
import re
import shutil
import subprocess
import sys
import sysconfig

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.dist import Distribution

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def project_version():
    """The version of CMakeLists.txt's project() (what `visa version` prints)."""
    text = open(os.path.join(ROOT, "CMakeLists.txt"), encoding="utf-8").read()
    m = re.search(r"project\(\s*visa\s+VERSION\s+([0-9][0-9.]*)", text)
    if not m:
        sys.exit(f"setup.py: no `project(visa VERSION x.y.z)` in {ROOT}/CMakeLists.txt")
    return m.group(1)


def _run(argv):
    print("setup.py:", " ".join(argv), flush=True)
    subprocess.run(argv, check=True)


def cmake_build_dir(temp_root):
    """The CMake tree with an up-to-date visa_python target."""
    jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(os.cpu_count() or 2)
    given = os.environ.get("VISA_CMAKE_BUILD_DIR")
    if given:
        build = os.path.abspath(given)
        if not os.path.isfile(os.path.join(build, "CMakeCache.txt")):
            sys.exit(f"setup.py: VISA_CMAKE_BUILD_DIR={given} is not a CMake build tree (no "
                     "CMakeCache.txt); configure one first (cmake --preset default) or unset it")
    else:
        build = os.path.join(temp_root, "cmake")
        if not os.path.isfile(os.path.join(build, "CMakeCache.txt")):
            _run(["cmake", "-S", ROOT, "-B", build, "-DCMAKE_BUILD_TYPE=Release",
                  "-DVISA_BUILD_TESTS=OFF", "-DVISA_BUILD_BENCH=OFF", "-DVISA_PYTHON=ON",
                  f"-DPython_EXECUTABLE={sys.executable}"]
                 + (["-G", "Ninja"] if shutil.which("ninja") else []))
    _run(["cmake", "--build", build, "--target", "visa_python", "-j", jobs])
    return build


def check_interpreter(pkg):
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    built = [f for f in os.listdir(pkg) if f.startswith("_core.") and f.endswith(".so")]
    if f"_core{suffix}" not in built:
        sys.exit(f"setup.py: {pkg} holds {built or 'no extension'}, but this interpreter "
                 f"({sys.executable}) imports _core{suffix}: point VISA_CMAKE_BUILD_DIR at a "
                 "tree configured with -DPython_EXECUTABLE for it, or unset it")


class CMakeBuildExt(build_ext):
    """build_ext that builds through CMake and copies the assembled package (extension, gRPC
    modules, Python sources) into the wheel's tree."""

    def run(self):
        temp_root = os.path.abspath(self.build_temp)
        pkg = os.path.join(cmake_build_dir(temp_root), "python", "visa")
        check_interpreter(pkg)
        dest = os.path.join(self.build_lib, "visa")
        if os.path.isdir(dest):
            shutil.rmtree(dest)
        shutil.copytree(pkg, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


class BinaryDistribution(Distribution):
    """The wheel holds a compiled extension: a platform wheel, installed into platlib."""

    def has_ext_modules(self):
        return True


setup(version=project_version(), packages=[], distclass=BinaryDistribution,
      cmdclass={"build_ext": CMakeBuildExt})
