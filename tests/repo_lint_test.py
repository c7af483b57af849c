#!/usr/bin/env python3
"""The repository stands on its own: no tracked file (source, CMake, script, doc, data) may
point at something a reader of the repository does not have: a sibling directory of shared
material, its environment variable, its design page, a reference document it does not hold, a
document path (a folder, a slash, a name ending .md or .tex) that is not in the repository, or
an issue tracker entry (by number, or by name). Each offending line is printed as file:line:
text, with what to write instead. A URL is not a document path: a reader can follow it.

Run from ctest (label unit) with VISA_SOURCE_DIR, or as `tests/repo_lint_test.py [ROOT]`. The
files are those `git ls-files` lists; without git (an exported tarball) every file under ROOT
except .git and build trees.
"""

import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))

# Built from pieces so that this file does not match itself.
_SHARED = r"\.\./" + "shared"
RULES = [
    (re.compile(_SHARED + r"\b"), "a path outside the repository: copy what is needed into it"),
    (re.compile("VISA_" + "SHARED_DIR"), "an outside data directory: use VISA_TEST_DATA_DIR"),
    (re.compile(r"\bshared/(data|reference|design)\b"),
     "material outside the repository: state the fact or cite docs/"),
    (re.compile(r"\bdesign" + r"\.md\b"), "a design page outside the repository: cite docs/"),
    (re.compile(r"\bissues?\s*#?\d+", re.IGNORECASE),
     "an issue number a reader cannot look up: state the fact"),
    (re.compile(r"\(#\d+\)"), "an issue number a reader cannot look up: state the fact"),
    (re.compile(r"\breference\s+docs?\b", re.IGNORECASE),
     "a document outside the repository: state the fact or cite a file in it"),
    (re.compile(r"\bthe\s+issue\b", re.IGNORECASE),
     "an issue a reader cannot look up: state the fact"),
]
# A document named by a path with a folder part (docs/pytorch.md, ../README.md). A
# path inside a longer token is not one: a URL (https://host/a/b.md), a path built in code
# ("${ROOT}/docs/x.md", dir + "/x.md").
DOC_PATH = re.compile(r"(?<![\w/.-])((?:\.\.?/)*[\w.-]+(?:/[\w.-]+)*/[\w.-]+\.(?:md|tex))\b")
MISSING_DOC = "a document that is not in the repository: cite a file in it, or state the fact"


def tracked_files(root):
    """Paths relative to root: git's tracked files, else a walk without .git and build trees."""
    try:
        out = subprocess.run(["git", "-C", root, "ls-files", "-z"], capture_output=True,
                             check=True)
        files = [f for f in out.stdout.decode("utf-8", "replace").split("\0") if f]
        if files:
            return files
    except (OSError, subprocess.CalledProcessError):
        pass
    files = []
    for d, dirs, names in os.walk(root):
        dirs[:] = [x for x in dirs if x != ".git" and not x.startswith("build")]
        files += [os.path.relpath(os.path.join(d, n), root) for n in names]
    return sorted(files)


def missing_documents(line, rel, files):
    """The document paths of `line` (in file `rel`) that are not among `files`, which are
    relative to the root; a path counts from the root or from rel's folder."""
    out = []
    for m in DOC_PATH.finditer(line):
        p = m.group(1)
        if not any(os.path.normpath(os.path.join(base, p)) in files
                   for base in ("", os.path.dirname(rel))):
            out.append(p)
    return out


def offences(root):
    """(file, line number, text, why) for every offending line."""
    found = []
    listed = tracked_files(root)
    files = set(os.path.normpath(f) for f in listed)
    for rel in listed:
        path = os.path.join(root, rel)
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError:
            continue  # deleted but not yet committed, or a dangling link
        if b"\0" in data:
            continue  # binary (JPEG, npz)
        text = data.decode("utf-8", "replace")
        for n, line in enumerate(text.splitlines(), 1):
            why = next((why for rule, why in RULES if rule.search(line)), None)
            if why is None and missing_documents(line, rel, files):
                why = MISSING_DOC
            if why is not None:
                found.append((rel, n, line.strip(), why))
    return found


def report(found):
    return "".join(f"{f}:{n}: {t[:160]}\n    -> {why}\n" for f, n, t, why in found)


class RepoLintTest(unittest.TestCase):
    def test_repository_has_no_outside_references(self):
        root = os.environ.get("VISA_SOURCE_DIR", os.path.dirname(HERE))
        found = offences(root)
        self.assertEqual(found, [], "\n" + report(found))

    def test_a_planted_reference_of_each_kind_is_found(self):
        planted = ["see ../" + "shared/" + "reference/" + "x.md",
                   "getenv(\"VISA_" + "SHARED_DIR\")", "as design" + ".md says",
                   "fixed in Issue " + "12", "see issue #" + "4", "(#" + "12)",
                   "from shared/" + "data/x", "as the Reference " + "Doc says",
                   "the wire format (reference/" + "vlm_endpoint.md)",
                   "a figure of The " + "Issue", "the " + "issue's targets",
                   "docs/" + "gone.md, section 2", "\\input{paper/" + "main.tex}",
                   "see ../" + "src/" + "gone.md"]
        fine = ["issues/17812 in a URL and shared_ptr are fine; see docs/" + "x.md",
                "and [the guide](" + "x.md), ../" + "README.md, ../src/" + "a.cc",
                "https://github.com/grpc/grpc/blob/master/doc/" + "health-checking.md",
                "path(\"${ROOT}/docs/" + "gone.md\") and dir + \"/" + "out.tex\"",
                "tables.tex and latest.md are file names a command writes"]
        with tempfile.TemporaryDirectory() as root:
            os.makedirs(os.path.join(root, "src"))
            os.makedirs(os.path.join(root, "docs"))
            with open(os.path.join(root, "src", "a.cc"), "w") as f:
                f.write("// clean line\n" + "\n".join("// " + p for p in planted) + "\n")
            with open(os.path.join(root, "docs", "x.md"), "w") as f:
                f.write("\n".join(fine[1:]) + "\n")  # x.md and ../README.md from docs/
            with open(os.path.join(root, "README.md"), "w") as f:
                f.write(fine[0] + "\n")
            os.makedirs(os.path.join(root, "build"))
            with open(os.path.join(root, "build", "gen.cc"), "w") as f:
                f.write("// " + planted[0] + "\n")  # build trees are not the repository
            found = offences(root)  # no git here: the directory walk
        self.assertEqual([(f, n) for f, n, _, _ in found],
                         [("src/a.cc", n) for n in range(2, 2 + len(planted))], report(found))
        self.assertIn("src/a.cc:2: // see ../" + "shared", report(found))

    def test_git_mode_lists_only_tracked_files(self):
        with tempfile.TemporaryDirectory() as root:
            env = dict(os.environ, GIT_CONFIG_GLOBAL="/dev/null", GIT_CONFIG_SYSTEM="/dev/null")
            try:
                subprocess.run(["git", "init", "-q", root], check=True, env=env)
            except (OSError, subprocess.CalledProcessError):
                self.skipTest("git is not installed")
            with open(os.path.join(root, "tracked.md"), "w") as f:
                f.write("see issue " + "3\n")
            with open(os.path.join(root, "untracked.md"), "w") as f:
                f.write("see issue " + "4\n")
            subprocess.run(["git", "-C", root, "add", "tracked.md"], check=True, env=env)
            found = offences(root)
        self.assertEqual([(f, n) for f, n, _, _ in found], [("tracked.md", 1)], report(found))


if __name__ == "__main__":
    if len(sys.argv) > 1 and not sys.argv[1].startswith("-"):
        result = offences(sys.argv[1])
        sys.stdout.write(report(result))
        sys.exit(1 if result else 0)
    unittest.main()
