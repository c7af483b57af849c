#!/usr/bin/env bash
# Installs every Debian 12 package that the build, the tests, the benchmarks and the demo need.
# Non-interactive and idempotent; run as root on a fresh machine:
#   sudo bash deploy/setup.sh
# Only the OpenCV modules the code uses are installed (libopencv-dev pulls in GTK and Qt).
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang clang-format
  libclang-rt-14-dev   # libFuzzer's runtime for the fuzz preset (clang-14 does not pull it in)
  # libraries
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libsqlite3-dev sqlite3
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libcurl4-openssl-dev nlohmann-json3-dev libeigen3-dev
  libcpp-httplib-dev   # HTTP server of the VLM simulator (tests tooling)
  libsimdjson-dev      # streaming parse of the multi-hundred-MB nuScenes tables
  libzip-dev           # Occ3D labels.npz reader
  libtomlplusplus-dev  # server config file
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-grpcio openssl
  slurm-wlm munge      # the Slurm recipe's end-to-end test: a one-node cluster on localhost
  yamllint             # lint of the Kubernetes manifests in deploy/k8s
  curl                 # the Slurm task's /health wait
  # the visa Python package (python/): the pybind11 extension over the trainer and its build
  # headers, PyTorch for visa.torch.VisaLoss (1.13, ~520 MB installed), NumPy, pytest for its
  # tests, and grpc_tools to generate the Python gRPC client from proto/
  python3-dev pybind11-dev python3-torch python3-numpy python3-pytest python3-grpc-tools
)

if [ "$(id -u)" -ne 0 ]; then
  echo "setup.sh: must run as root (it calls apt-get install)" >&2
  exit 1
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup.sh: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "setup.sh: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup.sh: done"
