// The real data files of tests/data (see tests/data/README.md for their origin and licence),
// found through VISA_TEST_DATA_DIR, which ctest sets to <source>/tests/data for every test.
//
//   std::string npz = visa::testing::TestDataPath("occ3d_sample/labels.npz");
//
// Errors: a test run outside ctest without VISA_TEST_DATA_DIR gets a path under
// "VISA_TEST_DATA_DIR-is-unset/", so the failure names what to set. Thread safety: reads the
// environment only.
#ifndef VISA_TESTS_TOOLING_TEST_DATA_H_
#define VISA_TESTS_TOOLING_TEST_DATA_H_

#include <cstdlib>
#include <string>

namespace visa::testing {

inline std::string TestDataPath(const std::string& relative) {
  const char* d = std::getenv("VISA_TEST_DATA_DIR");
  return std::string(d != nullptr && *d != '\0' ? d : "VISA_TEST_DATA_DIR-is-unset") + "/" +
         relative;
}

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_TEST_DATA_H_
