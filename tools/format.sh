#!/usr/bin/env bash
# clang-format over every C++ file the project tracks.
#   tools/format.sh          reformat in place
#   tools/format.sh --check  list files that differ from the style and exit 1 if any
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cc' '*.h' '*.cpp' '*.hpp' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
if [ "${1:-}" = "--check" ]; then
  bad=0
  for f in "${files[@]}"; do
    if ! clang-format --style=file "$f" | cmp -s - "$f"; then
      echo "not formatted: $f (run tools/format.sh)"
      bad=1
    fi
  done
  [ "$bad" -eq 0 ] && echo "format: ${#files[@]} files clean"
  exit "$bad"
fi
clang-format --style=file -i "${files[@]}"
echo "format: ${#files[@]} files formatted"
