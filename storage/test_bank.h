// Opening a bank in a test: Bank::Open with a non-fatal gtest failure (naming the directory and
// the error) instead of a status, so that a test reads `auto bank = OpenTestBank(dir, 3);
// ASSERT_NE(bank, nullptr);`; MakeSampleBank for a closed bank of sample audits; and
// ExpectSameCell for the figures of two stats.
//
//   std::unique_ptr<Bank> bank = OpenTestBank(MakeTempDir("bank"), /*create_shards=*/3);
//   BankOptions o;  o.read_only = true;
//   std::unique_ptr<Bank> ro = OpenTestBank(dir, o);
//
// Test support only (header-only, with gtest; beside visa::storage_testing). Thread safety: as
// Bank::Open.
#ifndef VISA_STORAGE_TEST_BANK_H_
#define VISA_STORAGE_TEST_BANK_H_

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <string>

#include <vector>

#include "core/bank_stats.h"
#include "storage/bank.h"
#include "storage/sample_records.h"

namespace visa::storage {

// The bank at `dir` opened with `o`; null (and a test failure) when it does not open.
inline std::unique_ptr<Bank> OpenTestBank(const std::string& dir, const BankOptions& o = {}) {
  StatusOr<std::unique_ptr<Bank>> b = Bank::Open(dir, o);
  EXPECT_TRUE(b.ok()) << "Bank::Open(" << dir << "): " << b.status().ToString();
  return b.ok() ? std::move(b).value() : nullptr;
}

// The bank at `dir`, created with `create_shards` shards when it does not exist.
inline std::unique_ptr<Bank> OpenTestBank(const std::string& dir, uint32_t create_shards) {
  BankOptions o;
  o.create_shards = create_shards;
  return OpenTestBank(dir, o);
}

// Creates a bank of `shards` shards at `dir` holding SampleAudit(seed, 0 .. audits - 1) and
// closes it, so that no writer is left (its files may be damaged or copied). Returns `dir`.
inline std::string MakeSampleBank(const std::string& dir, uint32_t shards, uint64_t seed,
                                  int audits) {
  std::unique_ptr<Bank> bank = OpenTestBank(dir, shards);
  std::vector<AuditRecord> recs;
  for (int i = 0; i < audits; ++i) recs.push_back(SampleAudit(seed, i));
  if (bank != nullptr) {
    EXPECT_TRUE(bank->CommitAudits(recs).ok());
  }
  return dir;
}

// Expects two BankStats cells equal: counts exactly, sums of doubles within 1e-9 (they may
// differ in the last bit with the order the records are added in, e.g. shard by shard).
inline void ExpectSameCell(const AgreementCell& a, const AgreementCell& b) {
  EXPECT_EQ(a.audits, b.audits);
  EXPECT_EQ(a.top1_agree, b.top1_agree);
  EXPECT_EQ(a.in_confusion_agree, b.in_confusion_agree);
  EXPECT_EQ(a.confidence_count, b.confidence_count);
  EXPECT_EQ(a.reliability_count, b.reliability_count);
  EXPECT_NEAR(a.confidence_sum, b.confidence_sum, 1e-9);
  EXPECT_NEAR(a.reliability_sum, b.reliability_sum, 1e-9);
}

}  // namespace visa::storage

#endif  // VISA_STORAGE_TEST_BANK_H_
