#!/usr/bin/env bash
# deploy/publish-bank.sh with the real visa binary: a checked bank is published whole (shard
# files only, no temporary name left) and a rerun replaces it; a bank whose writer did not close
# it, a bank that fails `visa check` and a missing one are refused, and the published copy stays
# as it was.
#   tests/publish_bank_test.sh VISA_BIN
set -euo pipefail
visa=${1:?usage: publish_bank_test.sh VISA_BIN}
publish=$(cd "$(dirname "$0")/.." && pwd)/deploy/publish-bank.sh
d=$(mktemp -d /tmp/publish_bank_test.XXXXXX)
trap 'rm -rf "$d"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
: > "$d/empty.jsonl"
"$visa" import --bank "$d/local" --in "$d/empty.jsonl" --bank-shards 2 > /dev/null 2>&1
"$visa" check --bank "$d/local" > /dev/null 2>&1  # a reader leaves an empty -wal and a -shm

VISA_BIN=$visa bash "$publish" "$d/local" "$d/shared/bank" > "$d/out" 2>&1 || fail "$(cat "$d/out")"
grep -q "checked and published to $d/shared/bank" "$d/out" || fail "no report: $(cat "$d/out")"
got=$(cd "$d/shared/bank" && ls -A | tr '\n' ' ')
[ "$got" = "bank-manifest.json shard-00000-of-00002.sqlite shard-00001-of-00002.sqlite " ] ||
  fail "published: $got"
[ -z "$(ls -A "$d/shared" | grep -v '^bank$')" ] || fail "left in shared/: $(ls -A "$d/shared")"
"$visa" check --bank "$d/shared/bank" > /dev/null 2>&1 || fail "the copy fails visa check"
id=$("$visa" check --bank "$d/shared/bank" 2>&1 | sed -n 's/.*bank id \([0-9a-f]*\).*/\1/p')

# A rerun replaces the copy.
VISA_BIN=$visa bash "$publish" "$d/local" "$d/shared/bank" > "$d/out" 2>&1 || fail "rerun: $(cat "$d/out")"
[ -z "$(ls -A "$d/shared" | grep -v '^bank$')" ] || fail "left after a rerun: $(ls -A "$d/shared")"

# A writer that did not close the bank: transactions still in its -wal.
cp -r "$d/local" "$d/killed"
printf 'frames' > "$d/killed/shard-00001-of-00002.sqlite-wal"
if VISA_BIN=$visa bash "$publish" "$d/killed" "$d/shared/bank" > "$d/out" 2>&1; then
  fail "published a bank with a non-empty -wal"
fi
grep -q "did not close it" "$d/out" || fail "no reason: $(cat "$d/out")"

# A bank that fails visa check.
cp -r "$d/local" "$d/bad"
rm -f "$d/bad"/*-wal "$d/bad"/*-shm
printf 'not a database, not at all, no' | dd of="$d/bad/shard-00000-of-00002.sqlite" bs=1 seek=0 \
  conv=notrunc status=none
if VISA_BIN=$visa bash "$publish" "$d/bad" "$d/shared/bank" > "$d/out" 2>&1; then
  fail "published a bank that fails visa check"
fi
grep -q "not published" "$d/out" || fail "no reason: $(cat "$d/out")"

# No bank at all.
if VISA_BIN=$visa bash "$publish" "$d/none" "$d/shared/bank" > "$d/out" 2>&1; then
  fail "published a missing bank"
fi
grep -q "no bank directory" "$d/out" || fail "no reason: $(cat "$d/out")"

# Through all of it the copy stayed the first one, whole.
"$visa" check --bank "$d/shared/bank" 2>&1 | grep -q "$id" || fail "the published copy changed"
[ -z "$(ls -A "$d/shared" | grep -v '^bank$')" ] || fail "left behind: $(ls -A "$d/shared")"
echo "publish_bank_test: OK"
