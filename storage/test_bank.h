// Opening a bank in a test: Bank::Open with a non-fatal gtest failure (naming the directory and
// the error) instead of a status, so that a test reads `auto bank = OpenTestBank(dir, 3);
// ASSERT_NE(bank, nullptr);`.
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

#include "storage/bank.h"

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

}  // namespace visa::storage

#endif  // VISA_STORAGE_TEST_BANK_H_
