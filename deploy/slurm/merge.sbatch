#!/usr/bin/env bash
# Merges the shard banks of the audit array (published on shared storage, read there) into one
# bank written on node-local storage, then publishes it to $VISA_OUT/bank
# (deploy/publish-bank.sh: `visa check`, a copy under a temporary name, a rename into place).
# submit.sh makes it depend on the whole array (afterok), so it runs once every shard finished.
#SBATCH --job-name=visa-merge
#SBATCH --output=%x-%j.out
set -euo pipefail
local_bank=${VISA_LOCAL_DIR:-${TMPDIR:-/tmp}}/visa-merge-$SLURM_JOB_ID
rm -rf "$local_bank"
"$VISA_BIN" merge --out "$local_bank" --bank-shards "${VISA_BANK_SHARDS:-16}" "$VISA_OUT"/shards/*
VISA_BIN=$VISA_BIN "${VISA_PUBLISH:-visa-publish-bank}" "$local_bank" "$VISA_OUT/bank"
rm -rf "$local_bank"
