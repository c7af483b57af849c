#!/usr/bin/python3
"""Baseline for bench/run: audit generation as a user's script would do it without the audit
server: Python asyncio + aiohttp, at most --inflight requests at once, each crop of the
manifest read from disk, base64-encoded and sent to the OpenAI-compatible endpoint with the
same prompt and decoding settings as `visa serve` (bench/print_audit_request's JSON), each
answer parsed and appended to a JSONL file. Retries 429/5xx and dropped connections up to 5
attempts, as `visa serve` does by default.

    /usr/bin/python3 bench/baselines/generate_aiohttp.py --manifest crops/manifest.jsonl \
        --url http://127.0.0.1:8000/v1 --request request.json --inflight 64 --out audits.jsonl

Prints (and with --json writes) crops/s from the first request to the last line written and
this process's CPU seconds over the same interval (time.process_time: all its threads).
"""

import argparse
import asyncio
import base64
import json
import os
import sys
import time

import aiohttp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import figures  # noqa: E402


async def audit_one(session, url, req, crop, image_path, sem, out, counts):
    async with sem:
        with open(image_path, "rb") as f:
            jpeg = f.read()
        body = {
            "model": req["model"],
            "messages": [{"role": "user", "content": [
                {"type": "image_url",
                 "image_url": {"url": "data:image/jpeg;base64," + base64.b64encode(jpeg).decode()}},
                {"type": "text", "text": req["prompt"]}]}],
            "temperature": req["temperature"],
            "max_tokens": req["max_tokens"],
            "seed": req["seed"],
        }
        for attempt in range(5):
            try:
                async with session.post(url + "/chat/completions", json=body) as resp:
                    if resp.status == 200:
                        answer = await resp.json()
                        break
                    if resp.status != 429 and resp.status < 500:
                        counts["failed"] += 1
                        return
            except aiohttp.ClientError:
                pass
            await asyncio.sleep(0.05 * 2 ** attempt)
        else:
            counts["failed"] += 1
            return
    choice = answer["choices"][0]
    content = choice["message"]["content"]
    try:
        parsed = json.loads(content)
    except ValueError:
        parsed = None
    out.write(json.dumps({"audit_key": crop["audit_key"], "answer": parsed, "raw": content,
                          "finish_reason": choice.get("finish_reason"),
                          "usage": answer.get("usage")}) + "\n")
    counts["ok"] += 1


async def run(a, req, crops, base):
    sem = asyncio.Semaphore(a.inflight)
    counts = {"ok": 0, "failed": 0}
    connector = aiohttp.TCPConnector(limit=a.inflight)
    timeout = aiohttp.ClientTimeout(total=120)
    async with aiohttp.ClientSession(connector=connector, timeout=timeout) as session:
        with open(a.out, "a") as out:
            await asyncio.gather(*(audit_one(session, a.url, req, c,
                                             os.path.join(base, c["image_path"]), sem, out, counts)
                                   for c in crops))
    return counts


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--manifest", required=True)
    ap.add_argument("--url", required=True, help="endpoint base URL, e.g. http://127.0.0.1:8000/v1")
    ap.add_argument("--request", required=True, help="JSON of bench/print_audit_request")
    ap.add_argument("--inflight", type=int, default=64)
    ap.add_argument("--out", required=True, help="JSONL file the answers are appended to")
    ap.add_argument("--json", help="write the figures here (bench/run's schema)")
    a = ap.parse_args()
    req = json.load(open(a.request))
    with open(a.manifest) as f:
        crops = [json.loads(line) for line in f if line.strip()]
    base = os.path.dirname(os.path.abspath(a.manifest))
    t0, c0 = time.perf_counter(), time.process_time()
    counts = asyncio.run(run(a, req, crops, base))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate = counts["ok"] / wall
    print(f"generate_aiohttp: {counts['ok']} audited, {counts['failed']} failed, "
          f"{a.inflight} in flight: {rate:.0f} crops/s, {cpu:.2f} CPU s "
          f"({1000 * cpu / max(counts['ok'], 1):.2f} CPU s per 1,000 crops)")
    if a.json:
        fig = figures.Figures("generate_aiohttp")
        fig.add("crops/s", rate, "crops/s")
        fig.add("CPU seconds per 1,000 crops", 1000 * cpu / max(counts["ok"], 1), "s")
        fig.param("ok", counts["ok"])
        fig.param("failed", counts["failed"])
        fig.param("wall_s", wall)
        fig.param("cpu_s", cpu)
        fig.write(a.json)
    return 0 if counts["failed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
