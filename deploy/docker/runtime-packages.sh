#!/usr/bin/env bash
# Prints the Debian packages that hold the shared libraries BINARY links, one per line: what the
# runtime image must install. Used by deploy/docker/Dockerfile; CI runs it on the built binary.
set -euo pipefail
bin=${1:?usage: runtime-packages.sh BINARY}
# One dpkg -S for every library (each call reads the whole package database: one per library
# took 48 s in CI). Each library is asked under its path, its resolved path and its path
# without /usr (Debian 12 merges /lib into /usr/lib; dpkg knows one of them).
paths=()
while read -r lib; do
  paths+=("$lib" "$(readlink -f "$lib")" "${lib#/usr}")
done < <(ldd "$bin" | awk '/=> \// {print $3}')
# The libraries it opens at run time (imaging/image_codec.h opens OpenCV's image codecs by
# soname, so ldd does not list them), and what they link.
while read -r soname; do
  lib=$(ldconfig -p | awk -v n="$soname" '$1 == n {print $NF; exit}')
  [ -n "$lib" ] || continue
  while read -r dep; do
    paths+=("$dep" "$(readlink -f "$dep")" "${dep#/usr}")
  done < <({ echo "$lib"; ldd "$lib" | awk '/=> \// {print $3}'; })
done < <(grep -aoE 'libopencv_imgcodecs\.so\.[0-9]+' "$bin" | sort -u)
{ dpkg -S "${paths[@]}" 2>/dev/null || true; } | cut -d: -f1 | sort -u
