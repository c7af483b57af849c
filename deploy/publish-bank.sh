#!/usr/bin/env bash
# Publishes a bank written on node-local storage to shared storage: checks every page of it
# (`visa check`), copies it beside DEST under a temporary name, syncs the copy, then renames it
# into place, so that whoever reads DEST (the merge, trainers) sees no bank or the whole checked
# one, never a half-copied directory. A bank is written only on a local disk (docs/storage.md);
# reading it from shared storage is fine. A DEST that exists (a rerun) is replaced.
#
#   deploy/publish-bank.sh LOCAL_BANK DEST
#
# VISA_BIN names the visa binary (default: visa on PATH). Installed as visa-publish-bank.
set -euo pipefail
usage="usage: publish-bank.sh LOCAL_BANK DEST"
src=${1:?$usage}
dest=${2:?$usage}
visa=${VISA_BIN:-visa}
[ -d "$src" ] || { echo "publish-bank: no bank directory '$src'" >&2; exit 2; }
if ! "$visa" check --bank "$src"; then
  echo "publish-bank: $src fails \`visa check\`; not published (rerun the task to redo it)" >&2
  exit 1
fi
dest=${dest%/}
parent=$(dirname "$dest")
name=$(basename "$dest")
mkdir -p "$parent"
tmp=$(mktemp -d "$parent/.$name.publishing-XXXXXX")
old=""
trap 'rm -rf "$tmp" ${old:+"$old"}' EXIT
# The shard files and the manifest alone. A log (-wal) with frames in it means the writer did not close the bank
# (killed): its rerun finishes and closes it. An empty one, and the -shm, are what any reader
# (visa check too) leaves beside a closed bank: not copied, so that readers of the copy open
# it immutable.
shards=()
for f in "$src"/shard-*-of-*.sqlite; do
  [ -e "$f" ] || continue
  if [ -s "$f-wal" ]; then
    echo "publish-bank: $f-wal holds transactions not yet in $f: the bank's writer did not" \
      "close it (killed?); rerun its visa audit (or merge), which finishes and closes it" >&2
    exit 1
  fi
  shards+=("$f")
done
[ "${#shards[@]}" -gt 0 ] || { echo "publish-bank: no shard file in $src" >&2; exit 1; }
cp -p "${shards[@]}" "$tmp"/
# The bank's manifest (its id and its shards' ids; banks made before manifests have none).
if [ -e "$src/bank-manifest.json" ]; then cp -p "$src/bank-manifest.json" "$tmp"/; fi
sync "$tmp"/* "$tmp"
if [ -e "$dest" ]; then
  old=$(mktemp -d "$parent/.$name.replaced-XXXXXX")
  mv -T "$dest" "$old/bank"
fi
mv -T "$tmp" "$dest"
sync "$parent"
echo "publish-bank: $src checked and published to $dest"
