#!/usr/bin/env bash
# Merges the shard banks of the audit array into $VISA_OUT/bank. submit.sh makes it depend on
# the whole array (afterok), so it runs once every shard finished.
#SBATCH --job-name=visa-merge
#SBATCH --output=%x-%j.out
set -euo pipefail
"$VISA_BIN" merge --out "$VISA_OUT/bank" --shards "${VISA_BANK_SHARDS:-16}" "$VISA_OUT"/shards/*
