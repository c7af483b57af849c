#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds what `visa demo` runs (not the tests), and runs the
# main job end to end on generated data (the README's main-job command). Run from anywhere as
# root:
#   sudo bash deploy/run-demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup.sh
cmake --preset default > /dev/null
# The binaries the demo runs: visa itself, the dataset generator, the VLM simulator, the noisy
# detector and the trainer demo (app/demo_command.cc names them). Building every test would take
# most of the time on a small machine; deploy/run-tests.sh builds those.
SECONDS=0
cmake --build --preset default -j "$(nproc)" \
  --target visa visa_gen_dataset visa_vlm_sim_bin visa_noisy_detections visa_train_demo
echo "run-demo: built in ${SECONDS} s"
exec ./build/bin/visa demo "$@"
