#!/usr/bin/python3
"""Baselines for bench/run of the trainer's audit queries, one process, one thread, asking for
batches of random keys from the same key file as bench/query_bench:
  --mode dict    load the JSONL export (`visa export`) into a dict keyed by audit_key, as a
                 training script would; start-up time (and memory), then lookups/s
  --mode sqlite  Python's sqlite3 on the bank's shard files (read-only), each key looked up
                 in its shard (Fnv1a64(key) % N, docs/storage.md) with one
                 `SELECT * FROM items WHERE audit_key IN (...)` per shard and batch

    /usr/bin/python3 bench/baselines/query_python.py --mode dict --export audits.jsonl \
        --keys keys.txt [--batch 64] [--seconds 3] [--json FILE]
    /usr/bin/python3 bench/baselines/query_python.py --mode sqlite --bank bank/ --keys keys.txt
"""

import argparse
import glob
import json
import os
import random
import re
import sqlite3
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from detrandom import fnv1a64  # noqa: E402
import figures  # noqa: E402


def rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


def open_dict(export):
    audits = {}
    with open(export) as f:
        for line in f:
            r = json.loads(line)
            audits[r["audit_key"]] = r
    return lambda keys: [audits[k] for k in keys], len(audits)


def open_sqlite(bank):
    paths = sorted(glob.glob(os.path.join(bank, "shard-*-of-*.sqlite")))
    if not paths:
        raise SystemExit(f"query_python: no shard files in {bank}")
    n = int(re.search(r"-of-(\d+)\.sqlite$", paths[0]).group(1))
    conns = [sqlite3.connect(f"file:{p}?mode=ro", uri=True) for p in paths]

    def lookup(keys):
        by_shard = {}
        for k in keys:
            by_shard.setdefault(fnv1a64(k) % n, []).append(k)
        rows = []
        for s, ks in by_shard.items():
            q = "SELECT * FROM items WHERE audit_key IN (%s)" % ",".join("?" * len(ks))
            rows.extend(conns[s].execute(q, ks).fetchall())
        return rows

    count = sum(c.execute("SELECT count(*) FROM items WHERE status IS NOT NULL").fetchone()[0]
                for c in conns)
    return lookup, count


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("dict", "sqlite"), required=True)
    ap.add_argument("--export", help="JSONL export (--mode dict)")
    ap.add_argument("--bank", help="bank directory (--mode sqlite)")
    ap.add_argument("--keys", required=True)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=3)
    ap.add_argument("--json")
    a = ap.parse_args()
    keys = [k for k in open(a.keys).read().split("\n") if k]
    rss0 = rss_mb()
    t0 = time.perf_counter()
    lookup, records = open_dict(a.export) if a.mode == "dict" else open_sqlite(a.bank)
    startup = time.perf_counter() - t0
    memory = rss_mb() - rss0
    rng = random.Random(1)
    lat = []
    n = 0
    until = time.perf_counter() + a.seconds
    while time.perf_counter() < until:
        ask = [keys[rng.randrange(len(keys))] for _ in range(a.batch)]
        t = time.perf_counter()
        got = lookup(ask)
        lat.append((time.perf_counter() - t) * 1e3)
        if len(got) != len(set(ask)) and len(got) != len(ask):
            raise SystemExit(f"query_python: {len(got)} records for {len(ask)} keys")
        n += a.batch
    elapsed = sum(lat) / 1e3
    lat.sort()
    p50, p99 = lat[len(lat) // 2], lat[int(0.99 * (len(lat) - 1))]
    rate = n / elapsed
    print(f"query_python --mode {a.mode}: {records} records, start-up {startup:.2f} s "
          f"(+{memory:.0f} MB), batches of {a.batch}: p50 {p50:.3f} ms, p99 {p99:.3f} ms, "
          f"{rate:.0f} lookups/s")
    if a.json:
        f = figures.Figures(f"query_python_{a.mode}")
        f.add("start-up (load / open)", startup, "s")
        f.add("memory after start-up", memory, "MB")
        f.add("batch p50 latency", p50, "ms")
        f.add("batch p99 latency", p99, "ms")
        f.add("lookups/s", rate, "lookups/s")
        f.param("records", records)
        f.param("batch", a.batch)
        f.write(a.json)


if __name__ == "__main__":
    main()
