// The figures of an audit bank as plain data: the paper's Table 3 (audit diagnostics), Table 7
// (per-class audit quality), Table 8 (reliability bins) and the parse-valid rate of its cost
// table. storage/ computes them over every stored audit (storage/bank_stats.h: AccumulateAudit,
// FormatStats); proto_convert/ maps them to visa.v1.GetStatsResponse and back; report/ prints them.
//
//   BankStats s = bank->Stats().value();
//   double agree = s.overall.top1_rate();
//
// Definitions (the audited class is the VLM's nuScenes_class; the annotation class is the
// dataset's, kept for diagnostics only):
//   audited instances       one audit per instance, its chosen one (storage/reaudit.h),
//                           whatever its status; every figure below counts that record
//   evaluated audits        audits whose annotation class is one of the 10 object classes
//   top-1 agreement         evaluated, and the audited class equals the annotation class (an
//                           invalid audited class counts as disagreement)
//   in-confusion agreement  top-1 agreement, or the annotation class is among the confusions
//   visibility / reliability groups count evaluated audits with that field valid; means are
//                           over the audits of the group whose field is valid
//   parse-valid             status valid or repaired, over every stored audit
//
// Thread safety: plain values; the functions are pure.
#ifndef VISA_CORE_BANK_STATS_H_
#define VISA_CORE_BANK_STATS_H_

#include <array>
#include <cstdint>
#include <string>

#include "core/records.h"
#include "core/taxonomy.h"

namespace visa {

// Agreement and mean scores of one group of evaluated audits.
struct AgreementCell {
  int64_t audits = 0;
  int64_t top1_agree = 0;
  int64_t in_confusion_agree = 0;
  double confidence_sum = 0;
  int64_t confidence_count = 0;
  double reliability_sum = 0;
  int64_t reliability_count = 0;

  // Shares in [0, 1] and means; 0 for an empty group.
  double top1_rate() const { return audits ? double(top1_agree) / audits : 0; }
  double in_confusion_rate() const { return audits ? double(in_confusion_agree) / audits : 0; }
  double mean_confidence() const {
    return confidence_count ? confidence_sum / confidence_count : 0;
  }
  double mean_reliability() const {
    return reliability_count ? reliability_sum / reliability_count : 0;
  }
  friend bool operator==(const AgreementCell&, const AgreementCell&) = default;
};

// The losses' default filters (trainer/visa_options.h tau_q, tau_r): an audit is usable when
// its status is valid or repaired, its confidence >= kUsableTauQ and reliability >= kUsableTauR.
inline constexpr double kUsableTauQ = 0.20;
inline constexpr double kUsableTauR = 0.20;
bool UsableForLosses(const AuditRecord& r);

// Re-audits from the next-best view (storage/reaudit.h). "Before" is each instance's view-0
// audit, "after" its chosen audit; an instance never re-audited counts the same in both.
struct ReauditStats {
  int64_t held = 0;              // views k >= 1 never released (the queue's held count)
  int64_t reaudited = 0;         // instances with an audited view k >= 1
  int64_t extra_audits = 0;      // audits of views k >= 1: one VLM answer each
  int64_t chosen_not_view0 = 0;  // instances whose chosen audit is a view k >= 1
  int64_t became_usable = 0;     // re-audited, view 0 not usable, the chosen audit usable
  int64_t usable_before = 0;     // instances whose view-0 audit is usable
  int64_t usable_after = 0;      // instances whose chosen audit is usable
  AgreementCell before, after;   // closed-set agreement over the evaluated instances
  AgreementCell usable_before_cell, usable_after_cell;  // the same over the usable audits only
  friend bool operator==(const ReauditStats&, const ReauditStats&) = default;
};

inline constexpr int kNumReliabilityBins = 5;
// The bins of Table 8: [0,0.2), [0.2,0.4), [0.4,0.6), [0.6,0.8), [0.8,1.0].
int ReliabilityBin(double reliability);
std::string ReliabilityBinName(int bin);  // "[0.0, 0.2)", ..., "[0.8, 1.0]"

struct BankStats {
  // Queue.
  int64_t pending = 0, leased = 0, done = 0, failed = 0;
  // Table 3.
  int64_t scenes_total = 0;    // distinct scenes of every crop the bank knows
  int64_t scenes_audited = 0;  // distinct scenes with at least one stored audit
  int64_t audited_instances = 0;
  int64_t evaluated_audits = 0;
  AgreementCell overall;                         // over the evaluated audits: closed-set agreement
  std::array<AgreementCell, 3> by_visibility{};  // clear, partial, poor (Visibility order)
  int64_t rare_class_audits = 0;                 // evaluated with a rare annotation class
  // Table 7 (every class, not only the rare ones), by annotation class.
  std::array<AgreementCell, kNumObjectClasses> by_class{};
  // Table 8.
  std::array<AgreementCell, kNumReliabilityBins> by_reliability{};
  // Parse validity, over all stored audits.
  std::array<int64_t, 4> by_status{};  // AuditStatus order: valid, repaired, invalid, failed
  int64_t runs = 0;
  ReauditStats reaudits;

  double rare_class_fraction() const {
    return evaluated_audits ? double(rare_class_audits) / evaluated_audits : 0;
  }
  double visibility_share(Visibility v) const;  // of the evaluated audits with visibility
  int64_t parse_valid() const { return by_status[0] + by_status[1]; }
  double parse_valid_rate() const {
    return audited_instances ? double(parse_valid()) / audited_instances : 0;
  }
  friend bool operator==(const BankStats&, const BankStats&) = default;
};

}  // namespace visa

#endif  // VISA_CORE_BANK_STATS_H_
