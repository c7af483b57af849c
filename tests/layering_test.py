#!/usr/bin/python3
"""The layer order of ARCHITECTURE.md, enforced on every `#include` of the tracked sources.

Each folder is a component. A component may include its own headers and those of the
components its entry in DEPS lists, nothing else; DEPS is a DAG, so no folder-level cycle can
form. No source file outside the tests is over MAX_LINES lines. Beside the order, the invariants of ARCHITECTURE.md: only storage/ includes sqlite3.h,
core/ does no I/O, gRPC, libcurl and OpenCV only where EXTERNAL allows them, and the maths
(trainer/) includes no storage, client or API header, in its tests neither (MATHS_ONLY). Only the wire's components (API_USERS) include the generated visa/v1 API
headers.

Every folder holding tracked sources is in DEPS (a new folder is placed in the order, not left
unchecked). The project's headers end in .h and are included with quotes by their path from
the root ("core/status.h"); <...> is for external headers only.

Tests (`*_test.cc`) of a component may also include the test tooling (tests/tooling/, sim/, and
the storage test support); tool and benchmark mains (`*_main.cc`, bench/) may include cli/.

    layering_test.py              check the tree (VISA_SOURCE_DIR or this file's repository)
    layering_test.py --self-test  also check that planted violations are caught
    layering_test.py --picture    print ARCHITECTURE.md's layer picture, drawn from DEPS
    layering_test.py --write-picture  redraw it in ARCHITECTURE.md
Exit 0 when clean; otherwise each violation on a line of its own, and exit 1.
"""
import os
import re
import subprocess
import sys

# component -> the components it may include (besides itself). ARCHITECTURE.md's layer picture
# is drawn from this table (`layering_test.py --picture`), and the test fails when they differ.
DEPS = {
    "core": [],
    "fileio": ["core"],
    "imaging": ["core"],
    "cli": ["core"],
    "proto": [],
    "proto_convert": ["core", "proto"],
    "storage": ["core", "fileio"],
    "nuscenes": ["core", "fileio"],
    "vlm": ["core", "fileio"],
    "tracks": ["core", "fileio", "nuscenes"],
    # The audit engine: no gRPC, no API messages (its progress is core/work_progress.h).
    "audit": ["core", "fileio", "imaging", "storage", "vlm"],
    # The service's configuration file (visa.toml): its options, reader and checks; no gRPC,
    # so `visa audit` reads it without the server.
    "config": ["core", "fileio", "storage", "audit"],
    # The gRPC front end over the engine.
    "server": ["core", "fileio", "proto", "proto_convert", "storage", "audit", "config"],
    "client": ["core", "fileio", "proto", "proto_convert"],
    "extract": ["core", "fileio", "imaging", "nuscenes", "tracks"],
    # The losses, grounding and metrics: no storage, client or API (MATHS_ONLY holds it).
    "trainer": ["core", "fileio", "nuscenes", "tracks"],
    "report": ["core", "fileio", "imaging", "proto", "storage"],
    "sim": ["core", "fileio", "vlm", "nuscenes", "tracks"],
    # The trainer's audit sources (an export, a bank, a server) and the fetcher over them.
    "fetch": ["core", "storage", "client", "trainer"],
    "app": ["core", "fileio", "imaging", "cli", "proto", "proto_convert", "storage", "nuscenes",
            "tracks", "vlm", "audit", "config", "server", "client", "extract", "trainer", "fetch",
            "report"],
    "python": ["core", "fileio", "proto", "proto_convert", "storage", "nuscenes", "tracks",
               "client", "trainer", "fetch"],
    "testing": ["core", "fileio"],
    # End-to-end tests and benchmarks drive the product from outside: every library, the test
    # tooling, never app/ (they run the `visa` binary instead).
    "tests": ["core", "fileio", "imaging", "cli", "proto", "proto_convert", "storage", "nuscenes",
              "tracks", "vlm", "audit", "config", "server", "client", "extract", "trainer", "fetch",
              "report", "sim", "testing",
              "tests"],
    "bench": ["core", "fileio", "imaging", "cli", "proto", "proto_convert", "storage", "nuscenes",
              "tracks", "vlm", "audit", "config", "server", "client", "extract", "trainer", "fetch",
              "report", "sim", "testing",
              "tests"],
}
# The maths component and what none of its files, tests included, may include: a user of the
# losses links no SQLite or gRPC (the audit sources are fetch/; CMakeLists.txt checks the link).
MATHS_ONLY = {"trainer": ["storage", "client", "proto", "proto_convert", "server", "fetch"]}
MAX_LINES = 600  # a source file outside the tests; above it, a file has several jobs
# A function of the command line (app/, not its tests) parses flags, calls a library and
# prints: above this many lines it holds work that belongs in a library.
MAX_COMMAND_LINES = 80
# The commands still over it, each at most as long as it is now (it may shrink, not grow; one
# that drops to the limit must leave this table).
LONG_COMMANDS = {}
# A command's error, warning and report lines on stderr have one shape, printed by cli/errors.h
# (cli::Fail, cli::Error, cli::Warn, cli::Note): no statement of app/ writes a "visa <cmd>: "
# literal (or a command-name constant and ": ") to stderr by hand.
HAND_WRITTEN_LINE = re.compile(r'"visa( [a-z][\w-]*)?: |<<\s*k\w*(Cmd|Command)\s*<<\s*": ')
TO_STDERR = re.compile(r"\bstd::(cerr|clog)\b|\bstderr\b")
# Files still being converted to cli/errors.h; each must leave once it has no such line.
HAND_WRITTEN_ALLOWED = set()
TEST_EXTRA = ["testing", "sim"]  # what a component's *_test.cc may include besides DEPS
MAIN_EXTRA = ["cli"]  # what a tool's *_main.cc may include besides DEPS

# External headers: a pattern and the components allowed to include it (tests and benchmarks
# of those components alike). Everything not listed is free (the standard library, Eigen,
# nlohmann-json, ...).
EXTERNAL = [
    (r"sqlite3\.h$", ["storage"]),
    (r"^(grpcpp|grpc)/", ["proto", "proto_convert", "server", "client", "app", "python", "tests",
                          "bench"]),
    (r"^curl/", ["vlm", "server"]),
    (r"^opencv2/", ["imaging", "extract", "report", "sim", "audit", "server", "app", "testing",
                    "tests", "bench"]),
    (r"^(jpeglib|png)\.h$", ["audit"]),
    (r"^httplib\.h$", ["sim"]),
    (r"^pybind11/", ["python"]),
]
# The API messages (generated "visa/v1/..." headers) are the wire's: only the conversions, the
# gRPC server and client (and the tests and benchmarks that drive the wire) include them; the
# others use core types, or the client's API that returns them.
API_USERS = ["proto", "proto_convert", "server", "client", "tests", "bench"]
API_HEADER = re.compile(r"^visa/v1/")
# core/ does no I/O: no files, sockets, processes or terminals (callers pass bytes in).
CORE_NO_IO = re.compile(r"^(fstream|filesystem|unistd\.h|fcntl\.h|sys/.*|iostream|netinet/.*|"
                        r"arpa/.*|dirent\.h)$")


# Source files, by name: those the checks read.
SOURCE_GLOBS = ["*.cc", "*.h", "*.hpp", "*.hh", "*.hxx", "*.inc", "*.ipp", "*.cpp", "*.cxx", "*.c"]
PROJECT_HEADER = re.compile(r"\.h$")  # the one extension of the project's headers
# The generated API headers' top folder ("visa/v1/audit.pb.h"); <grpc/...> is gRPC's own.
GENERATED_ROOT = "visa"


# Test support that lives beside its component (it needs the component's internals) and that
# other components' tests include as test tooling.
TEST_SUPPORT = {"storage/sample_records", "storage/power_cut_vfs", "storage/sqlite_floor",
                "vlm/http_floor",
                "storage/test_bank"}


def is_test(path):
    return os.path.basename(path).endswith("_test.cc") or "/tests/" in path


def component_of(path):
    """The component of a tracked file, by folder; None for files outside any component."""
    parts = path.split("/")
    if parts[0] == "tests":
        return "testing" if len(parts) > 2 and parts[1] == "tooling" else "tests"
    if parts[0] in ("visa", "grpc"):  # generated headers, included by their proto path
        return "proto"
    if parts[0] in DEPS:
        return parts[0]
    return None


def allowed(comp, path):
    deps = set(DEPS[comp]) | {comp}
    base = os.path.basename(path)
    if is_test(path):
        deps |= set(TEST_EXTRA)
    if base.endswith("_main.cc") or comp == "bench":
        deps |= set(MAIN_EXTRA)
    return deps


def is_project_include(inc):
    """Whether an include path names a header of the project (a component's or generated)."""
    top = inc.split("/")[0]
    return "/" in inc and ((top in DEPS and top != "testing") or top == GENERATED_ROOT)


def check(sources):
    """sources: {path: text}. Returns the violations, one string each."""
    bad = []
    edges = set()
    unlisted = set()
    for path, text in sorted(sources.items()):
        comp = component_of(path)
        if comp is None:
            folder = path.split("/")[0] if "/" in path else "."
            if folder not in unlisted:
                unlisted.add(folder)
                bad.append(f"{path}: its folder {folder}/ holds sources but is not in DEPS: place "
                           "it in the order (tests/layering_test.py DEPS, ARCHITECTURE.md)")
            continue
        if not PROJECT_HEADER.search(path) and not re.search(r"\.(cc|c)$", path):
            bad.append(f"{path}: the project's headers end in .h and its sources in .cc; "
                       "rename it")
        ok = allowed(comp, path)
        for n, line in enumerate(text.split("\n"), 1):
            m = re.match(r'\s*#\s*include\s+([<"])([^>"]+)[>"]', line)
            if not m:
                continue
            kind, inc = m.groups()
            if kind == "<" and is_project_include(inc):
                bad.append(f"{path}:{n}: <{inc}> is a project header: include it as \"{inc}\"")
                continue
            if kind == '"' and not PROJECT_HEADER.search(inc):
                bad.append(f"{path}:{n}: \"{inc}\": the project's headers end in .h (an "
                           "external header goes in <...>)")
                continue
            if kind == '"' and API_HEADER.match(inc) and comp not in API_USERS:
                bad.append(f"{path}:{n}: \"{inc}\" is an API message header: only "
                           f"{', '.join(API_USERS)} include visa/v1 headers, not {comp}/ (use "
                           "core types, or the client's header that returns the message)")
                continue
            if kind == '"':
                target = component_of(inc)
                if target in MATHS_ONLY.get(comp, ()):
                    bad.append(f"{path}:{n}: {comp}/ is the maths and includes no {target}/ "
                               f"(\"{inc}\"): audit I/O belongs in fetch/")
                    continue
                if os.path.splitext(inc)[0] in TEST_SUPPORT and target != comp:
                    target = "testing"  # storage's test support, for the tests of others
                if target is None:
                    if inc != "visa_git_revision.h":  # generated into the build tree
                        bad.append(f"{path}:{n}: includes \"{inc}\", which is in no component")
                    continue
                if target != comp and not is_test(path) and comp not in ("tests", "bench"):
                    edges.add((comp, target))
                if target not in ok:
                    bad.append(f"{path}:{n}: {comp}/ may not include {target}/ (\"{inc}\"): "
                               f"{comp} depends only on {', '.join(sorted(ok - {comp})) or 'nothing'}")
                continue
            for pattern, comps in EXTERNAL:
                if re.search(pattern, inc) and comp not in comps:
                    bad.append(f"{path}:{n}: <{inc}> is only for {', '.join(comps)}, not {comp}/")
            if comp == "core" and CORE_NO_IO.match(inc) and not path.endswith("_test.cc"):
                bad.append(f"{path}:{n}: core/ does no I/O, but includes <{inc}>")
        if not is_test(path) and comp not in ("tests", "testing"):
            lines = text.count("\n")
            if lines > MAX_LINES:
                bad.append(f"{path}: {lines} lines, over the {MAX_LINES} a source file may have "
                           "(split it along its seams)")
    # The allowed graph is a DAG; report any cycle among the edges actually taken anyway.
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    state = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cyc = stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt]
                bad.append("folder-level include cycle: " + " -> ".join(cyc))
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return bad + check_command_lengths(sources) + check_error_lines(sources)


FUNCTION_START = re.compile(r"[A-Za-z_][\w:<>,*& ]*?\b([A-Za-z_]\w*)\s*\(")
NOT_A_FUNCTION = re.compile(r"(namespace|struct|class|enum|union|using|typedef|template|return|"
                            r"static_assert|#|//)\b")


def function_lengths(text):
    """(name, first line, lines) of each function defined at column 0 of a .cc file: from its
    signature to its closing brace at column 0 (the project's clang-format layout)."""
    lines = text.split("\n")
    out = []
    i = 0
    while i < len(lines):
        m = FUNCTION_START.match(lines[i])
        if m and not NOT_A_FUNCTION.match(lines[i]) and "=" not in lines[i].split("(")[0]:
            j = i
            while j < len(lines) and not re.search(r"[{;]\s*(//.*)?$", lines[j]):
                j += 1
            if j < len(lines) and re.search(r"\{\s*(//.*)?$", lines[j]):
                k = j + 1
                while k < len(lines) and not lines[k].startswith("}"):
                    k += 1
                out.append((m.group(1), i + 1, k - i + 1))
                i = k + 1
                continue
        i += 1
    return out


def check_command_lengths(sources):
    """Functions of app/ over MAX_COMMAND_LINES (beyond LONG_COMMANDS' caps), and stale caps."""
    bad = []
    seen = set()
    for path, text in sorted(sources.items()):
        if not path.startswith("app/") or not path.endswith(".cc") or is_test(path):
            continue
        for name, line, n in function_lengths(text):
            key = f"{path}:{name}"
            cap = LONG_COMMANDS.get(key)
            if cap is not None:
                seen.add(key)
            if n > max(MAX_COMMAND_LINES, cap or 0):
                bad.append(f"{path}:{line}: {name} is {n} lines, over the "
                           f"{cap or MAX_COMMAND_LINES} a command function may have: move its "
                           "work into a library and keep the flags, the call and the printing")
            elif cap is not None and n <= MAX_COMMAND_LINES:
                bad.append(f"{path}:{line}: {name} is {n} lines now: remove it from "
                           "LONG_COMMANDS (tests/layering_test.py)")
    for key in sorted(set(LONG_COMMANDS) - seen):
        if key.split(":")[0] in sources:
            bad.append(f"{key}: in LONG_COMMANDS but not found: remove it from the table")
    return bad


def hand_written_lines(text):
    """Line numbers of the statements of `text` that write a command's line to stderr by hand:
    from a mention of stderr to the statement's end (the literal may be on a later line)."""
    found = []
    for m in TO_STDERR.finditer(text):
        end = text.find(";", m.end())
        if HAND_WRITTEN_LINE.search(text[m.end():end if end >= 0 else len(text)]):
            found.append(text.count("\n", 0, m.start()) + 1)
    return sorted(set(found))


def check_error_lines(sources):
    """Statements of app/ that print an error, warning or report line without cli/errors.h."""
    bad = []
    for path, text in sorted(sources.items()):
        if not path.startswith("app/") or not path.endswith(".cc") or is_test(path):
            continue
        lines = hand_written_lines(text)
        if path in HAND_WRITTEN_ALLOWED:
            if not lines:
                bad.append(f"{path}: writes no command line by hand any more: remove it from "
                           "HAND_WRITTEN_ALLOWED (tests/layering_test.py)")
            continue
        for n in lines:
            bad.append(f"{path}:{n}: a command's line written to stderr by hand: print it with "
                       "cli/errors.h (cli::Fail or cli::Error for an error, cli::Warn for a "
                       "warning, cli::Note for the command's report)")
    return bad


def tracked_sources(root):
    files = subprocess.check_output(["git", "-C", root, "ls-files", *SOURCE_GLOBS], text=True)
    out = {}
    for f in files.split():
        with open(os.path.join(root, f), encoding="utf-8", errors="replace") as fh:
            out[f] = fh.read()
    return out


def self_test(sources):
    """Planted violations must each be reported."""
    plants = {
        "core/planted.cc": '#include "storage/bank.h"\n',  # a back-edge
        "storage/planted.cc": '#include "cli/flags.h"\n',  # a library on the command line
        "server/planted.cc": '#include <sqlite3.h>\n',  # SQLite outside storage/
        "core/planted_io.cc": '#include <fstream>\n',  # I/O in core
        "nuscenes/planted.cc": '#include "app/main.h"\n',  # nothing includes app/
        "newfolder/planted.cc": '#include "core/status.h"\n',  # a folder DEPS does not list
        "server/planted_angle.cc": '#include <core/status.h>\n',  # a project header in <>
        "trainer/planted_api.cc": '#include <visa/v1/audit.pb.h>\n',  # generated, in <>
        "storage/planted_hpp.cc": '#include "storage/bank.hpp"\n',  # not a .h
        "storage/planted_inc.cc": '#include "storage/tables.inc"\n',  # not a .h
        "storage/planted.hpp": '#pragma once\n',  # a project header not named .h
        "trainer/planted_bank.cc": '#include "storage/bank.h"\n',  # I/O in the maths
        # ... in a test too, even through storage's test support
        "trainer/planted_test.cc": '#include "storage/sample_records.h"\n',
        "trainer/planted_client.h": '#include "client/audit_client.h"\n',
        "trainer/planted_api.h": '#include "visa/v1/audit.pb.h"\n',
        "trainer/planted_grpc.cc": '#include <grpcpp/grpcpp.h>\n',
        # An API message outside the wire's components (trainer/ may include proto/ otherwise).
        "trainer/planted_v1.cc": '#include "visa/v1/audit_service.pb.h"\n',
        "audit/planted_v1.h": '#include "visa/v1/audit_service.pb.h"\n',  # the engine
    }
    failures = []
    for path, text in plants.items():
        found = [v for v in check(dict(sources, **{path: text})) if v.startswith(path)]
        if not found:
            failures.append(f"self-test: the planted {path} ({text.strip()}) was not reported")
    body = "".join(f"  Step({i});\n" for i in range(MAX_COMMAND_LINES))
    long_fn = "int RunPlanted(const cli::Args& args) {\n" + body + "}\n"
    # A command function over the limit, and one of LONG_COMMANDS grown past its cap.
    for path, text in {"app/planted_command.cc": long_fn}.items():
        if not any(v.startswith(path) for v in check(dict(sources, **{path: text}))):
            failures.append(f"self-test: the {MAX_COMMAND_LINES + 2}-line {path} was not reported")
    if "app/serve_command.cc" in sources:
        grown = sources["app/serve_command.cc"].replace(
            "int RunServe(const cli::Args& args) {\n",
            "int RunServe(const cli::Args& args) {\n" + "  Step();\n" * 200, 1)
        if not any("RunServe" in v for v in check(dict(sources, **{"app/serve_command.cc": grown}))):
            failures.append("self-test: RunServe grown past its LONG_COMMANDS cap was not reported")
    # Lines of a command written to stderr by hand, on one line or over several; a detail line
    # and stdout are not.
    for path, text in {
            "app/planted_cerr.cc": 'int RunP() {\n  std::cerr << "visa planted: bad\\n";\n}\n',
            "app/planted_wrapped.cc": ('void P(int n) {\n  std::cerr\n      << "visa planted: "'
                                       ' << n << " lost\\n";\n}\n'),
            "app/planted_constant.cc": 'void P() { std::cerr << kPlantedCmd << ": bad\\n"; }\n',
            "app/planted_stdio.cc": 'void P() { std::fprintf(stderr, "visa: bad\\n"); }\n',
    }.items():
        if not any(v.startswith(path + ":") for v in check(dict(sources, **{path: text}))):
            failures.append(f"self-test: the hand-written error line of {path} was not reported")
    fine = {"app/planted_fine.cc": ('void P() {\n  std::cerr << "  " << dir << ": lost\\n";\n'
                                    '  std::cout << "visa planted: done\\n";\n}\n')}
    if any(v.startswith("app/planted_fine.cc") for v in check(dict(sources, **fine))):
        failures.append("self-test: a detail line on stderr or a line on stdout was reported")
    for allowed_path in HAND_WRITTEN_ALLOWED:
        if allowed_path in sources and hand_written_lines(sources[allowed_path]):
            emptied = dict(sources, **{allowed_path: "int RunEmpty() { return 0; }\n"})
            if not any(v.startswith(allowed_path) and "HAND_WRITTEN_ALLOWED" in v
                       for v in check(emptied)):
                failures.append(f"self-test: {allowed_path} left in HAND_WRITTEN_ALLOWED with "
                                "no hand-written line was not reported")
    short = {"app/planted_short.cc": "int RunShort() {\n  return 0;\n}\n"}
    if any(v.startswith("app/planted_short.cc") for v in check(dict(sources, **short))):
        failures.append("self-test: a 3-line command function was reported")
    cyc = check({"trainer/a.cc": '#include "report/x.h"\n', "report/b.cc": '#include "trainer/y.h"\n'})
    if not any("cycle" in v for v in cyc):
        failures.append("self-test: a trainer <-> report cycle was not reported")
    return failures


# The components that are not the product's: the test tooling, the end-to-end tests, the
# benchmarks. The picture lists what they include, outside the layers.
NOT_PRODUCT = ["testing", "tests", "bench"]
PICTURE_WIDTH = 98
PICTURE_BEGIN = "<!-- layers: begin (tests/layering_test.py --picture draws it from DEPS) -->"
PICTURE_END = "<!-- layers: end -->"


def levels(deps):
    """component -> its level: 0 with no dependency, else one above its highest dependency."""
    out = {}

    def level(c, path=()):
        if c not in out:
            if c in path:
                raise ValueError("DEPS has a cycle: " + " -> ".join(path + (c,)))
            out[c] = 1 + max((level(d, path + (c,)) for d in deps[c] if d != c), default=-1)
        return out[c]

    for c in deps:
        level(c)
    return out


def wrap(words, first, indent):
    """Words after `first`, wrapped at PICTURE_WIDTH, continuation lines indented."""
    lines, line = [], first
    for w in words:
        if len(line) + 1 + len(w) > PICTURE_WIDTH and line.strip() != first.strip():
            lines.append(line.rstrip())
            line = " " * indent
        line += w + " "
    lines.append(line.rstrip())
    return lines


def layer_picture(deps=None):
    """ARCHITECTURE.md's layer picture, from DEPS: the product's components by level (a
    component includes only components of lower levels), then what each may include."""
    deps = DEPS if deps is None else deps
    lv = levels(deps)
    product = [c for c in deps if c not in NOT_PRODUCT]
    top = max(lv[c] for c in product)
    rule = "    " + "-" * (PICTURE_WIDTH - 4)
    out = []
    for n in range(top, -1, -1):
        row = [c for c in product if lv[c] == n]
        out += wrap(row, f" {n:<2} ", 4)
        if n:
            out.append(rule)
    out.append("")
    out.append(" What each may include besides itself (its *_test.cc files also testing and sim):")
    name_w = max(len(c) for c in deps) + 2
    for c in sorted(deps, key=lambda c: (c in NOT_PRODUCT, -lv[c], list(deps).index(c))):
        out += wrap([d for d in deps[c] if d != c] or ["(nothing)"], f" {c:<{name_w}}", name_w + 1)
    return "\n".join(out) + "\n"


def check_picture(doc, deps=None):
    """Violations of ARCHITECTURE.md's picture: missing, or not what layer_picture() draws."""
    m = re.search(re.escape(PICTURE_BEGIN) + r"\n```\n(.*?)```\n" + re.escape(PICTURE_END), doc,
                  re.S)
    if not m:
        return [f"ARCHITECTURE.md: no layer picture between {PICTURE_BEGIN} and {PICTURE_END}"]
    if m.group(1) != layer_picture(deps):
        return ["ARCHITECTURE.md: the layer picture is not what DEPS draws: run "
                "tests/layering_test.py --write-picture (or paste what --picture prints)"]
    return []


def write_picture(path):
    with open(path, encoding="utf-8") as fh:
        doc = fh.read()
    block = f"{PICTURE_BEGIN}\n```\n{layer_picture()}```\n{PICTURE_END}"
    new, n = re.subn(re.escape(PICTURE_BEGIN) + r".*?" + re.escape(PICTURE_END),
                     lambda _: block, doc, flags=re.S)
    if n != 1:
        raise SystemExit(f"{path}: no {PICTURE_BEGIN} ... {PICTURE_END} block to replace")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(new)


def main():
    root = os.environ.get("VISA_SOURCE_DIR") or os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))
    doc_path = os.path.join(root, "ARCHITECTURE.md")
    if "--picture" in sys.argv:
        sys.stdout.write(layer_picture())
        return 0
    if "--write-picture" in sys.argv:
        write_picture(doc_path)
        return 0
    sources = tracked_sources(root)
    bad = check(sources)
    with open(doc_path, encoding="utf-8") as fh:
        doc = fh.read()
    bad += check_picture(doc)
    if "--self-test" in sys.argv:
        bad += self_test(sources)
        moved = dict(DEPS, report=DEPS["report"] + ["client"])  # a new edge: report over client
        if not check_picture(doc, moved):
            bad.append("self-test: a DEPS edge missing from ARCHITECTURE.md's picture was not "
                       "reported")
    for b in bad:
        print(b)
    if bad:
        print(f"{len(bad)} layering violation(s); the order and the rules are in "
              "tests/layering_test.py and ARCHITECTURE.md")
        return 1
    n = sum(1 for f in sources if component_of(f))
    print(f"layering: {n} files, {len(DEPS)} components, no violation")
    return 0


if __name__ == "__main__":
    sys.exit(main())
