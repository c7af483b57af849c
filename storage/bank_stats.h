// How an audit bank computes its figures (core/bank_stats.h: BankStats, the definitions) and
// prints them.
//
//   StatusOr<BankStats> s = bank->Stats();
//   std::cout << FormatStats(*s);
//
// Thread safety: pure functions.
#ifndef VISA_STORAGE_BANK_STATS_H_
#define VISA_STORAGE_BANK_STATS_H_

#include <string>

#include "core/bank_stats.h"
#include "core/records.h"

namespace visa::storage {

// Adds one stored audit to the figures (the bank calls it for every audit; tests use it on
// hand-made records). Does not touch scenes or queue counts.
void AccumulateAudit(const AuditRecord& r, BankStats* stats);

// Adds one instance to the re-audit figures: `after` its chosen audit, `before` its view-0
// audit (null when view 0 has none), `reaudited` whether a view k >= 1 was audited, `chosen_rank`
// the chosen audit's view rank. (The bank counts reaudited instances and extra audits itself.)
void AccumulateReaudit(const AuditRecord& after, const AuditRecord* before, bool reaudited,
                       int chosen_rank, ReauditStats* s);

// The tables as text, one per block, for `visa stats` and logs.
std::string FormatStats(const BankStats& s);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_STATS_H_
