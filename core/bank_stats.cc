#include "core/bank_stats.h"

namespace visa {

bool UsableForLosses(const AuditRecord& r) {
  if (r.status != AuditStatus::kValid && r.status != AuditStatus::kRepaired) return false;
  return r.audit.confidence && *r.audit.confidence >= kUsableTauQ && r.audit.reliability &&
         *r.audit.reliability >= kUsableTauR;
}

int ReliabilityBin(double r) {
  if (r < 0.2) return 0;
  if (r < 0.4) return 1;
  if (r < 0.6) return 2;
  if (r < 0.8) return 3;
  return 4;  // [0.8, 1.0], 1.0 included
}

std::string ReliabilityBinName(int bin) {
  static const char* kNames[kNumReliabilityBins] = {"[0.0, 0.2)", "[0.2, 0.4)", "[0.4, 0.6)",
                                                    "[0.6, 0.8)", "[0.8, 1.0]"};
  return kNames[bin];
}

double BankStats::visibility_share(Visibility v) const {
  int64_t n = 0;
  for (const AgreementCell& c : by_visibility) n += c.audits;
  return n ? double(by_visibility[static_cast<int>(v)].audits) / n : 0;
}

}  // namespace visa
