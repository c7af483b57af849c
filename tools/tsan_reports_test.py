"""Tests of tools/tsan_reports.py on real ThreadSanitizer reports of this project's server tests
(tools/testdata/, paths rewritten to /SRC): which one fails CI, which are only counted."""

import importlib.util
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("tsan_reports", os.path.join(HERE, "tsan_reports.py"))
tsan_reports = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tsan_reports)


def fixture(name):
    with open(os.path.join(HERE, "testdata", name)) as f:
        return f.read()


def only_report(text):
    found = list(tsan_reports.reports(text))
    assert len(found) == 1, len(found)
    return found[0]


class ClassifyTest(unittest.TestCase):
    def test_reactor_state_between_two_callbacks_is_the_projects(self):
        # SubmitReactor's vector written in its constructor on one thread and destroyed in
        # OnDone on another, with nothing TSan can see between: what grpc_handoff.h is for.
        verdict, where = tsan_reports.classify(only_report(fixture("tsan_project.txt")), "/SRC")
        self.assertEqual(verdict, "project")
        self.assertIn("server/audit_service.cc", where)

    def test_an_access_by_grpc_inline_code_is_a_hand_over(self):
        verdict, _ = tsan_reports.classify(only_report(fixture("tsan_grpc_hand_over.txt")), "/SRC")
        self.assertEqual(verdict, "grpc hand-over")

    def test_library_internals_are_not_the_projects(self):
        verdict, _ = tsan_reports.classify(only_report(fixture("tsan_library.txt")), "/SRC")
        self.assertEqual(verdict, "library")

    def test_a_race_between_two_project_threads_is_the_projects(self):
        report = """WARNING: ThreadSanitizer: data race (pid=1)
  Write of size 8 at 0x7b04 by thread T3:
    #0 std::vector<int>::push_back(int const&) /usr/include/c++/12/bits/stl_vector.h:1294:9 (visa+0x1)
    #1 visa::server::AuditWorker::Run() /SRC/server/audit_worker.cc:88:7 (visa+0x2)

  Previous read of size 8 at 0x7b04 by thread T9:
    #0 visa::v1::Progress::set_done(long) /SRC/build-tsan/proto/gen/visa/v1/audit_service.pb.h:9:1 (visa+0x3)
    #1 visa::server::AuditServiceImpl::FillProgress(visa::v1::Progress*) const /SRC/server/audit_service.cc:340:3 (visa+0x4)
    #2 grpc::internal::CallbackUnaryHandler<A, B>::RunHandler() /usr/include/grpcpp/impl/codegen/server_callback_handlers.h:1:1 (visa+0x5)

SUMMARY: ThreadSanitizer: data race
==================
"""
        verdict, where = tsan_reports.classify(only_report(report), "/SRC")
        self.assertEqual(verdict, "project")
        self.assertIn("AuditWorker::Run", where)

    def test_a_lock_order_inversion_in_project_code_is_the_projects(self):
        report = """WARNING: ThreadSanitizer: lock-order-inversion (potential deadlock) (pid=1)
  Cycle in lock order graph: M1 (0x1) => M2 (0x2) => M1

  Mutex M2 acquired here while holding mutex M1 in thread T1:
    #0 pthread_mutex_lock <null> (visa+0x1)
    #1 visa::storage::Bank::Commit() /SRC/storage/bank.cc:10:3 (visa+0x2)

SUMMARY: ThreadSanitizer: lock-order-inversion
==================
"""
        self.assertEqual(tsan_reports.classify(only_report(report), "/SRC")[0], "project")


class RelativePathTest(unittest.TestCase):
    ROOT = os.path.realpath(os.path.join(HERE, ".."))

    def test_a_path_relative_to_the_build_folder_is_the_projects(self):
        # What a compiler cache with base_dir set writes into debug info: ../tools/x, not /abs/x.
        self.assertTrue(tsan_reports.is_ours("../tools/tsan_reports.py", self.ROOT))
        self.assertTrue(tsan_reports.is_ours("./tools/tsan_reports.py", self.ROOT))

    def test_a_relative_path_to_no_project_file_is_a_librarys(self):
        # A Debian library's own relative source path (./src/sqlite3.c) is not ours.
        self.assertFalse(tsan_reports.is_ours("./src/sqlite3.c", self.ROOT))
        self.assertFalse(tsan_reports.is_ours("../..", self.ROOT))

    def test_the_race_fixture_with_relative_paths_is_still_the_projects(self):
        report = """WARNING: ThreadSanitizer: data race (pid=1)
  Write of size 4 at 0x7b04 by thread T1:
    #0 Bump() ../tools/tsan_reports.py:1:1 (probe+0x1)

  Previous write of size 4 at 0x7b04 by thread T2:
    #0 Bump() ../tools/tsan_reports.py:1:1 (probe+0x1)

SUMMARY: ThreadSanitizer: data race
==================
"""
        self.assertEqual(tsan_reports.classify(only_report(report), self.ROOT)[0], "project")


class CommandTest(unittest.TestCase):
    def run_on(self, names):
        with tempfile.TemporaryDirectory() as d:
            for i, name in enumerate(names):
                with open(os.path.join(d, f"r.{i}"), "w") as f:
                    f.write(fixture(name))
            return subprocess.run([sys.executable, os.path.join(HERE, "tsan_reports.py"), d,
                                   "--source-root", "/SRC"], capture_output=True, text=True)

    def test_exits_1_and_prints_the_projects_report_whole(self):
        out = self.run_on(["tsan_library.txt", "tsan_project.txt", "tsan_grpc_hand_over.txt"])
        self.assertEqual(out.returncode, 1, out.stdout + out.stderr)
        self.assertIn("SubmitReactor::~SubmitReactor", out.stdout)
        self.assertIn("3 reports, 1 in project code", out.stdout)

    def test_exits_0_when_only_libraries_and_hand_overs_report(self):
        out = self.run_on(["tsan_library.txt", "tsan_grpc_hand_over.txt"])
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("grpc hand-over", out.stdout)

    def test_an_empty_directory_is_clean(self):
        self.assertEqual(self.run_on([]).returncode, 0)


@unittest.skipUnless(os.environ.get("VISA_TSAN_PROBE"), "needs the tsan tree's tsan_gate_probe")
class LiveTest(unittest.TestCase):
    """The gate on real logs of a TSan-built program of this project (ctest tsan_gate_live_test
    in the tsan tree): its own log directory, whatever TSAN_OPTIONS the caller has."""

    def gate(self, mode):
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ,
                       TSAN_OPTIONS=f"halt_on_error=0 exitcode=0 log_path={d}/r")
            probe = subprocess.run([os.environ["VISA_TSAN_PROBE"], mode], env=env,
                                   capture_output=True, text=True)
            self.assertEqual(probe.returncode, 0, probe.stderr)
            root = os.environ.get("VISA_SOURCE_DIR", os.path.dirname(HERE))
            return subprocess.run([sys.executable, os.path.join(HERE, "tsan_reports.py"), d,
                                   "--source-root", root], capture_output=True, text=True)

    def test_a_real_race_in_project_code_fails_the_gate(self):
        out = self.gate("race")
        self.assertEqual(out.returncode, 1, out.stdout)
        self.assertIn("data race: project", out.stdout)
        self.assertIn("tests/tsan_gate_probe.cc", out.stdout)

    def test_the_same_counter_under_a_lock_passes(self):
        out = self.gate("locked")
        self.assertEqual(out.returncode, 0, out.stdout)
        self.assertIn("0 in project code", out.stdout)


if __name__ == "__main__":
    unittest.main()
