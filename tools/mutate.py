#!/usr/bin/python3
"""Mutation testing by hand: does the suite catch one-line bugs a real change could make?

Each mutant in tools/mutants.json replaces one exact piece of text in one file (it must occur
exactly once there) and names the ctest tests expected to catch it. For each mutant this script
applies it, rebuilds the named targets incrementally, runs those tests, and restores the file
(also on Ctrl-C or an error), then reports the mutant as

  killed    a named test failed (or the mutant did not compile: reported apart as "no build")
  survived  every named test passed: the suite is blind to that bug
  error     the text was not found once, or a test could not be run

and ends with one line:  mutate: N mutants, K killed, S survived, B no build, E errors
Exit status 0 only when every mutant was killed.

  tools/mutate.py                         # every mutant, build/ (the default preset)
  tools/mutate.py --build-dir build --only occlusion,tau-r
  tools/mutate.py --list                  # the mutants and what should kill each
  tools/mutate.py --check                 # each mutant's text occurs once in its file (no build)

First it builds the named targets and runs every named test on the unmutated tree: a test that
already fails would "kill" any mutant, so the run stops there (--no-baseline skips this).
Run from anywhere; it changes files in the working tree only for the duration of one mutant.
Not part of CI (each mutant is a rebuild); run it after changing tests or thresholds. --check
is in the suite (ctest mutants_check_test): a file split or a line reworded leaves a mutant that
can only end as an error, and --check names it and what to do (while a run has a mutant
applied, that mutant's text is not found either).
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load(path):
    with open(path) as f:
        mutants = json.load(f)
    ids = set()
    for m in mutants:
        for key in ("id", "file", "find", "replace", "targets", "tests", "why"):
            if key not in m:
                raise SystemExit(f"mutate: {path}: mutant {m.get('id', '?')} has no '{key}'")
        if m["id"] in ids:
            raise SystemExit(f"mutate: {path}: mutant id {m['id']} twice")
        ids.add(m["id"])
        if m["find"] == m["replace"]:
            raise SystemExit(f"mutate: {path}: mutant {m['id']} changes nothing")
    return mutants


def check(mutants):
    """The mutants whose text does not occur exactly once in their file, as messages."""
    problems = []
    for m in mutants:
        path = os.path.join(ROOT, m["file"])
        try:
            with open(path, encoding="utf-8") as f:
                count = f.read().count(m["find"])
        except OSError as e:
            problems.append(f"{m['id']}: cannot read {m['file']} ({e.strerror}); point 'file' "
                            "at the file that now holds the text")
            continue
        if count != 1:
            problems.append(f"{m['id']}: its 'find' text occurs {count} times in {m['file']} "
                            "(must be once): point 'file' at where the code moved, or update "
                            "'find' and 'replace' to the code as it reads now")
    return problems


def run(cmd, timeout, log):
    with open(log, "a") as out:
        out.write(f"\n$ {' '.join(cmd)}\n")
        out.flush()
        try:
            return subprocess.run(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT,
                                  timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            out.write(f"timed out after {timeout} s\n")
            return None


class Applied:
    """The mutant in the file for the duration of a with-block; the original back after it."""

    def __init__(self, path, find, replace):
        self.path, self.find, self.replace = path, find, replace
        self.original = None

    def __enter__(self):
        with open(self.path, encoding="utf-8") as f:
            text = f.read()
        count = text.count(self.find)
        if count != 1:
            raise LookupError(f"the text to mutate occurs {count} times in {self.path}")
        self.original = text
        with open(self.path, "w", encoding="utf-8") as f:
            f.write(text.replace(self.find, self.replace))
        return self

    def __exit__(self, *exc):
        if self.original is not None:
            with open(self.path, "w", encoding="utf-8") as f:
                f.write(self.original)
        return False


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mutants", default=os.path.join(ROOT, "tools", "mutants.json"))
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build"))
    ap.add_argument("--only", default="", help="comma-separated mutant ids")
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    ap.add_argument("--check", action="store_true",
                    help="check that each mutant's text occurs once in its file, and stop")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--log", default=os.path.join(ROOT, "build", "mutate.log"))
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip checking that the named tests pass before mutating")
    args = ap.parse_args()

    mutants = load(args.mutants)
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - {m["id"] for m in mutants}
        if unknown:
            raise SystemExit(f"mutate: --only: no mutant {', '.join(sorted(unknown))}")
        mutants = [m for m in mutants if m["id"] in wanted]
    if args.check:
        problems = check(mutants)
        for p in problems:
            print(f"mutate: --check: {p}", file=sys.stderr)
        if problems:
            return 1
        print(f"mutate: --check: {len(mutants)} mutants, each text found once in its file")
        return 0
    if args.list:
        for m in mutants:
            print(f"{m['id']:32} {m['file']}\n    {m['why']}\n    caught by: {m['tests']}")
        return 0
    if not os.path.isdir(args.build_dir):
        raise SystemExit(f"mutate: --build-dir {args.build_dir} does not exist; configure it "
                         "first (cmake --preset default)")
    os.makedirs(os.path.dirname(args.log), exist_ok=True)
    open(args.log, "w").close()

    # Ctrl-C restores the file of the mutant in progress (the with-block's exit runs).
    def interrupted(*_):
        raise KeyboardInterrupt()

    signal.signal(signal.SIGTERM, interrupted)
    started = time.time()
    targets = sorted({t for m in mutants for t in m["targets"]})
    if not args.no_baseline:
        # A test that fails without any mutant says nothing about one: the named tests must pass
        # on the tree as it is first.
        if run(["cmake", "--build", args.build_dir, "-j", str(args.jobs), "--target", *targets],
               3600, args.log) != 0:
            raise SystemExit(f"mutate: the unmutated tree does not build; see {args.log}")
        # One ctest per distinct pattern (CMake's regular expressions allow few groups).
        for tests in sorted({m["tests"] for m in mutants}):
            if run(["ctest", "--test-dir", args.build_dir, "-R", tests, "--no-tests=error",
                    "--timeout", "600"], 3600, args.log) != 0:
                raise SystemExit(f"mutate: the tests {tests} fail on the unmutated tree, so no "
                                 f"mutant can be judged by them; see {args.log} (or pass "
                                 "--no-baseline)")
        print(f"mutate: baseline: the named tests pass unmutated ({time.time() - started:.0f} s)",
              flush=True)
    counts = {"killed": 0, "survived": 0, "no build": 0, "error": 0}
    for i, m in enumerate(mutants, 1):
        path = os.path.join(ROOT, m["file"])
        t0 = time.time()
        try:
            with Applied(path, m["find"], m["replace"]):
                rc = run(["cmake", "--build", args.build_dir, "-j", str(args.jobs), "--target",
                          *m["targets"]], 1800, args.log)
                if rc != 0:
                    verdict = "no build"
                else:
                    rc = run(["ctest", "--test-dir", args.build_dir, "-R", m["tests"],
                              "--no-tests=error", "--timeout", "600"], 3600, args.log)
                    verdict = "survived" if rc == 0 else "killed" if rc is not None else "error"
        except LookupError as e:
            verdict = "error"
            with open(args.log, "a") as out:
                out.write(f"\n{m['id']}: {e}\n")
        except KeyboardInterrupt:
            print(f"\nmutate: interrupted at {m['id']}; {m['file']} restored", file=sys.stderr)
            return 130
        counts[verdict] += 1
        print(f"[{i}/{len(mutants)}] {verdict:8} {m['id']} ({time.time() - t0:.0f} s)", flush=True)
    # A final build of the same targets puts their binaries back to the unmutated sources.
    run(["cmake", "--build", args.build_dir, "-j", str(args.jobs), "--target", *targets], 3600,
        args.log)
    print(f"mutate: {len(mutants)} mutants, {counts['killed']} killed, {counts['survived']} "
          f"survived, {counts['no build']} no build, {counts['error']} errors "
          f"({time.time() - started:.0f} s; log {args.log})")
    return 0 if counts["killed"] == len(mutants) else 1


if __name__ == "__main__":
    sys.exit(main())
