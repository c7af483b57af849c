// Test tooling for the Python audit-source tests: stores the audit records of a JSONL export
// in a new bank through the storage API (what an import would do), or writes a manifest of
// painted crops (sim/painted_manifest.h) for `visa audit` against the simulator.
//   visa_python_make_bank DIR SHARDS < audits.jsonl
//   visa_python_make_bank --painted-manifest DIR CROPS      (prints the manifest's path)
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "core/record_json.h"
#include "storage/bank.h"
#include "sim/painted_manifest.h"

int main(int argc, char** argv) {
  if (argc == 4 && std::string(argv[1]) == "--painted-manifest") {
    std::cout << visa::sim::WritePaintedManifest(argv[2], std::atoi(argv[3])) << "\n";
    return 0;
  }
  if (argc != 3) {
    std::cerr << "usage: visa_python_make_bank DIR SHARDS < audits.jsonl\n"
                 "       visa_python_make_bank --painted-manifest DIR CROPS\n";
    return 2;
  }
  visa::storage::BankOptions o;
  o.create_shards = static_cast<uint32_t>(std::atoi(argv[2]));
  auto bank = visa::storage::Bank::Open(argv[1], o);
  if (!bank.ok()) {
    std::cerr << bank.status().message() << "\n";
    return 1;
  }
  std::vector<visa::AuditRecord> records;
  std::string line;
  while (std::getline(std::cin, line)) {
    auto r = visa::AuditRecordFromJsonLine(line);
    if (!r.ok()) {
      std::cerr << r.status().message() << "\n";
      return 1;
    }
    records.push_back(*std::move(r));
  }
  auto put = (*bank)->PutAudits(records, visa::storage::ConflictPolicy::kReplace);
  if (!put.ok()) {
    std::cerr << put.status().message() << "\n";
    return 1;
  }
  std::cout << put->inserted << "\n";
  return 0;
}
