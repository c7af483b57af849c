// A child process for the bank's crash and multi-process tests (tests/bank_crash_test.cc).
//
//   bank_child write --bank DIR --prefix P --batches N --batch-size K
//       commits batches of K audits with keys "P-<batch>-<i>"; after each commit returns it
//       writes "committed <batch>" to stdout (unbuffered), so a parent that SIGKILLs it knows
//       which batches must be in the bank.
//   bank_child read --bank DIR --seconds S
//       opens the bank read-only and reads for S seconds (counts, listing, point and batch
//       lookups, stats), checking that what it sees is consistent; exits 1 naming the problem.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "cli/flags.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/bank_child_keys.h"

namespace {

using visa::AuditRecord;
using visa::storage::Bank;
using visa::storage::BankOptions;

int Fail(const std::string& what) {
  std::fprintf(stderr, "bank_child: %s\n", what.c_str());
  return 1;
}

int Write(const std::string& dir, const std::string& prefix, int64_t batches, int64_t size) {
  auto bank = Bank::Open(dir, BankOptions{});
  if (!bank.ok()) return Fail(bank.status().ToString());
  for (int64_t b = 0; b < batches; ++b) {
    std::vector<AuditRecord> batch;
    for (int64_t i = 0; i < size; ++i) batch.push_back(visa::testing::ChildAudit(prefix, b, i));
    if (auto s = (*bank)->CommitAudits(batch); !s.ok()) return Fail(s.ToString());
    std::string line = "committed " + std::to_string(b) + "\n";
    if (write(STDOUT_FILENO, line.data(), line.size()) < 0) return Fail("cannot write stdout");
  }
  return 0;
}

int Read(const std::string& dir, double seconds) {
  BankOptions o;
  o.read_only = true;
  auto opened = Bank::Open(dir, o);
  if (!opened.ok()) return Fail(opened.status().ToString());
  Bank& bank = **opened;
  std::mt19937 rng(getpid());
  int64_t last_count = 0, rounds = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    auto n = bank.CountAudits();
    if (!n.ok()) return Fail("count: " + n.status().ToString());
    if (*n < last_count) return Fail("audit count went back from " + std::to_string(last_count));
    last_count = *n;
    auto page = bank.List({}, "", 50);
    if (!page.ok()) return Fail("list: " + page.status().ToString());
    std::vector<std::string> keys;
    for (const AuditRecord& r : page->records) {
      if (!visa::testing::IsChildAudit(r)) return Fail("inconsistent record " + r.key());
      keys.push_back(r.key());
    }
    if (!keys.empty()) {
      const std::string& k = keys[rng() % keys.size()];
      auto one = bank.GetAudit(k);
      if (!one.ok() || one->key() != k) return Fail("get " + k + ": " + one.status().ToString());
      keys.push_back("not-a-key");
      auto many = bank.BatchGet(keys);
      if (!many.ok()) return Fail("batch get: " + many.status().ToString());
      if (many->missing != std::vector<std::string>{"not-a-key"}) {
        return Fail("batch get lost keys that the listing returned");
      }
    }
    if (rounds++ % 20 == 0) {
      auto st = bank.Stats();
      if (!st.ok()) return Fail("stats: " + st.status().ToString());
      if (st->audited_instances < last_count) return Fail("stats behind the count");
    }
  }
  std::printf("reads %lld, last count %lld\n", static_cast<long long>(rounds),
              static_cast<long long>(last_count));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Fail("usage: bank_child write|read --bank DIR ...");
  std::string mode = argv[1];
  std::string dir, prefix = "p";
  int64_t batches = 1000000, size = 100;
  double seconds = 2;
  visa::cli::FlagSet flags("bank_child", "test child", "bank_child write --bank b --prefix p");
  flags.String("bank", &dir, "bank", true);
  flags.String("prefix", &prefix, "key prefix");
  flags.Int("batches", &batches, "batches to write");
  flags.Int("batch-size", &size, "records per batch");
  flags.Double("seconds", &seconds, "how long to read");
  if (int rc = flags.ParseOrExit({argv + 2, argv + argc}); rc >= 0) return rc;
  if (mode == "write") return Write(dir, prefix, batches, size);
  if (mode == "read") return Read(dir, seconds);
  return Fail("unknown mode " + mode);
}
