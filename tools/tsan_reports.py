#!/usr/bin/python3
"""Sorts ThreadSanitizer reports into those in project code and those inside libraries we do not
build (Debian's gRPC, abseil, OpenSSL are not instrumented, so their own locking is invisible to
TSan and their internals report races that are not races).

    TSAN_OPTIONS="halt_on_error=0 log_path=$DIR/tsan suppressions=tests/tsan.supp" ctest ...
    tools/tsan_reports.py $DIR [--source-root .]

A report is the project's when, in any of its stacks, the innermost frame that is not a
sanitizer interceptor (memcpy, free, pthread_mutex_lock, ...) is in a file under the source root
(generated protobuf code under build*/ excluded). Prints a summary line per kind and every
project report whole; exits 1 when there is one, 0 otherwise.
"""

import argparse
import collections
import os
import re
import sys

# "    #0 Bump() /src/race.cc:5:46 (race+0xd4391) (BuildId: c99d...)" or, without debug info,
# "    #1 <null> <null> (libcpp-httplib.so.0.11+0x6ead2)".
FRAME = re.compile(r"^\s+#\d+ (?P<func>.+?) (?P<file>\S+?)(?::\d+(?::\d+)?)? \((?P<mod>[^)]*)\)"
                   r"(?: \(BuildId: [0-9a-f]+\))?$")
INTERCEPTORS = re.compile(
    r"^(__interceptor_|__tsan_|__sanitizer_|operator new|operator delete|(__)?mem(cpy|move|set|cmp)"
    r"|str(len|cmp|ncmp|chr|dup)|free|malloc|calloc|realloc|posix_memalign|pthread_|__libc_)")


def reports(text):
    """Yields each report as a list of lines (from WARNING to the closing ==== line)."""
    cur = None
    for line in text.splitlines():
        if "WARNING: ThreadSanitizer:" in line:
            cur = [line]
        elif cur is not None:
            cur.append(line)
            if line.startswith("=================="):
                yield cur
                cur = None
    if cur:
        yield cur


def stacks(report):
    """The frames of each stack of a report, innermost first: [(func, file, module)]."""
    out, cur = [], None
    for line in report:
        m = FRAME.match(line)
        if m:
            if cur is None:
                cur = []
                out.append(cur)
            cur.append((m.group("func"), m.group("file"), m.group("mod")))
        else:
            cur = None
    return out


def is_ours(path, root):
    p = os.path.realpath(path) if os.path.isabs(path) else path
    if not p.startswith(root + os.sep):
        return False
    rel = os.path.relpath(p, root)
    return not rel.startswith("build")


def classify(report, root):
    for frames in stacks(report):
        for func, where, mod in frames:
            if INTERCEPTORS.match(func) or "libtsan" in mod:
                continue
            if is_ours(where, root):
                return "ours", f"{func} {os.path.relpath(where, root)}"
            break  # the innermost real frame is a library's
    return "library", None


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  TSAN_OPTIONS=\"halt_on_error=0 exitcode=0 log_path=/tmp/tsan/r "
        "suppressions=$PWD/tests/tsan.supp\" ctest --preset tsan\n"
        "  tools/tsan_reports.py /tmp/tsan --source-root .")
    ap.add_argument("dir", help="directory of TSan log files (log_path's directory)")
    ap.add_argument("--source-root", default=os.getcwd())
    args = ap.parse_args()
    root = os.path.realpath(args.source_root)
    kinds = collections.Counter()
    ours = []
    files = sorted(os.listdir(args.dir)) if os.path.isdir(args.dir) else []
    for name in files:
        with open(os.path.join(args.dir, name), errors="replace") as f:
            for r in reports(f.read()):
                verdict, where = classify(r, root)
                kind = r[0].split("ThreadSanitizer:")[1].split("(")[0].strip()
                kinds[(verdict, kind)] += 1
                if verdict == "ours":
                    ours.append((name, where, r))
    for (verdict, kind), n in sorted(kinds.items()):
        print(f"tsan: {n:5d} {kind} in {'project code' if verdict == 'ours' else 'libraries'}")
    for name, where, r in ours:
        print(f"\n--- {name}: {where}")
        print("\n".join(r))
    print(f"tsan: {len(files)} log files, {sum(kinds.values())} reports, {len(ours)} in project code")
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main())
