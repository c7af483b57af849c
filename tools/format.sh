#!/usr/bin/env bash
# clang-format over every C++ file the project tracks.
#   tools/format.sh          reformat in place
#   tools/format.sh --check  list files that differ from the style and exit 1 if any
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cc' '*.h' '*.cpp' '*.hpp' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
if [ "${1:-}" = "--check" ]; then
  # --dry-run -Werror names each file that differs; files are checked in parallel.
  bad=$(printf '%s\0' "${files[@]}" |
    xargs -0 -P "$(nproc)" -n 16 clang-format --style=file --dry-run -Werror 2>&1 |
    sed -nE 's/^([^ :][^:]*):[0-9]+:[0-9]+: error:.*/\1/p' | sort -u || true)
  if [ -n "$bad" ]; then
    sed 's/.*/not formatted: & (run tools\/format.sh)/' <<<"$bad"
    exit 1
  fi
  echo "format: ${#files[@]} files clean"
  exit 0
fi
clang-format --style=file -i "${files[@]}"
echo "format: ${#files[@]} files formatted"
