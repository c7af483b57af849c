#!/usr/bin/env bash
# Fails unless `deploy/setup.sh runtime` (what the image's final stage installs) brings, with
# its dependencies, every Debian package that holds a library the binaries link or open
# (runtime-packages.sh). CI runs it on the built visa, visa_vlm_sim and visa_gen_dataset.
#   deploy/docker/check-runtime-group.sh BINARY...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ $# -gt 0 ] || { echo "usage: check-runtime-group.sh BINARY..." >&2; exit 2; }
closure=$(apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks \
  --no-replaces --no-enhances $(bash "$here/../setup.sh" --list runtime) \
  | grep -v '^ ' | sed 's/:.*$//' | sort -u)
# A sanitizer build (CI checks the ci preset's binaries) also links the compiler's sanitizer
# runtime (libclang_rt.* from libclang-rt-14-dev); no image ships such a build, so that package
# is not the runtime group's to bring.
sanitizer_runtimes='^(libclang-rt-[0-9]+-dev|libasan[0-9]*|libubsan[0-9]*|libtsan[0-9]*)$'
needed=$(for bin in "$@"; do bash "$here/runtime-packages.sh" "$bin"; done | sort -u \
  | grep -Ev "$sanitizer_runtimes" || true)
missing=$(comm -23 <(echo "$needed") <(echo "$closure"))
if [ -n "$missing" ]; then
  echo "check-runtime-group: the binaries need packages that \`setup.sh runtime\` does not" \
    "install; add them to its runtime group:" $missing >&2
  exit 1
fi
echo "check-runtime-group: $(echo "$needed" | wc -l) packages, all brought by setup.sh runtime"
