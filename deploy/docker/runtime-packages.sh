#!/usr/bin/env bash
# Prints the Debian packages that hold the shared libraries BINARY links, one per line: what the
# runtime image must install. Used by deploy/docker/Dockerfile; CI runs it on the built binary.
set -euo pipefail
bin=${1:?usage: runtime-packages.sh BINARY}
ldd "$bin" | awk '/=> \// {print $3}' | while read -r lib; do
  real=$(readlink -f "$lib")
  dpkg -S "$lib" 2>/dev/null || dpkg -S "$real" 2>/dev/null || dpkg -S "${lib#/usr}" 2>/dev/null || true
done | cut -d: -f1 | sort -u
