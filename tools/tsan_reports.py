#!/usr/bin/python3
"""Sorts ThreadSanitizer reports into the project's, gRPC hand-overs and library internals; exits 1
when one is the project's.

    TSAN_OPTIONS="halt_on_error=0 exitcode=0 log_path=$DIR/r suppressions=tests/tsan.supp" ctest ...
    tools/tsan_reports.py $DIR [--source-root .]

Debian's gRPC, abseil, protobuf and OpenSSL are not built with ThreadSanitizer, so the locks and
atomics inside them are invisible to it. Two kinds of report follow from that and are counted,
not failed on:
  - library internals: an access made by a library's own code (a std:: frame counts as its
    caller's), such as gRPC's poller touching its own state from two threads;
  - gRPC hand-overs: one access made by gRPC's inline code in /usr/include/grpcpp (or protobuf
    code it called) on an object the project handed to it or got from it: deserializing into a
    request, the virtual call into a reactor, the reactor's own atomics, a reactor deleted in
    OnDone. gRPC orders these itself; server/grpc_handoff.h tells TSan about the orderings it
    can (a reactor's callbacks), and these are the ones it cannot, since they happen inside gRPC
    before control reaches the project.
A report is the project's when every access in it (or, for a report that is not a data race,
its first stack) was made by project code: the innermost frame that is not a sanitizer
interceptor, a std:: template, protobuf's runtime or generated message code is in a file under
the source root. Those are races between the project's own threads and handlers, which is what
TSan can still judge here; they are printed whole.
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
# A stack whose header says it is an access: "  Read of size 8 at ... by thread T2:",
# "  Previous atomic write of size 4 ...".
ACCESS = re.compile(r"^\s+(Previous )?(atomic )?(read|write) of size", re.IGNORECASE)
GRPC_MODULE = re.compile(r"^lib(grpc|gpr|upb|address_sorting|absl)")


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
    """Each stack of a report as (header line, frames innermost first: [(func, file, module)])."""
    out, cur, header = [], None, ""
    for line in report:
        m = FRAME.match(line)
        if m:
            if cur is None:
                cur = []
                out.append((header, cur))
            cur.append((m.group("func"), m.group("file"), m.group("mod")))
        else:
            cur = None
            if line.strip():
                header = line
    return out


def is_ours(path, root):
    """A frame's file is the project's: under root and not in a build tree. A relative path (a
    compiler cache's base_dir, or -fdebug-prefix-map, writes them relative to the build folder)
    is the project's when, without its leading ./ and ../, it names a file under root."""
    if os.path.isabs(path):
        p = os.path.realpath(path)
    else:
        parts = [c for c in path.split("/") if c]
        while parts and parts[0] in (".", ".."):
            parts.pop(0)
        if not parts:
            return False
        p = os.path.join(root, *parts)
        if not os.path.isfile(p):
            return False
    if not p.startswith(root + os.sep):
        return False
    rel = os.path.relpath(p, root)
    return not rel.startswith("build")


def actor(frames, root):
    """Who made an access: 'project', 'grpc' or 'library', by its innermost deciding frame."""
    for func, where, mod in frames:
        if INTERCEPTORS.match(func) or "libtsan" in mod:
            continue
        if "/include/c++/" in where or "/google/protobuf/" in where or "libprotobuf" in mod:
            continue  # std:: and protobuf: their caller decides
        if where.endswith(".grpc.pb.h") or where.endswith(".grpc.pb.cc"):
            return "grpc"  # the generated service: gRPC's dispatch into a handler
        if where.endswith(".pb.cc") or where.endswith(".pb.h"):
            continue  # generated message code: its caller decides
        if "/grpcpp/" in where or "/include/grpc/" in where or GRPC_MODULE.match(mod):
            return "grpc"
        if is_ours(where, root):
            return "project"
        return "library"
    return "library"


def classify(report, root):
    """'project', 'grpc hand-over' or 'library', and for the project's, where."""
    all_stacks = stacks(report)
    access = [frames for header, frames in all_stacks if ACCESS.match(header)]
    if not access:  # not a data race (lock order, thread leak...): its first stack decides
        access = [frames for _, frames in all_stacks[:1]]
    actors = [actor(frames, root) for frames in access]
    if actors and all(a == "project" for a in actors):
        for func, where, mod in access[0]:
            if is_ours(where, root):
                return "project", f"{func} {os.path.relpath(where, root)}"
        return "project", "?"
    if "grpc" in actors:
        return "grpc hand-over", None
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
                if verdict == "project":
                    ours.append((name, where, r))
    for (verdict, kind), n in sorted(kinds.items()):
        print(f"tsan: {n:5d} {kind}: {verdict}")
    for name, where, r in ours:
        print(f"\n--- {name}: {where}")
        print("\n".join(r))
    print(f"tsan: {len(files)} log files, {sum(kinds.values())} reports, {len(ours)} in project code")
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main())
