// `visa compare`: two audit banks of the same crops made by different teachers (VLM model and
// prompt version), compared key by key (every view's audit, matched on its audit key) or, with
// CompareOptions::by_instance, instance by instance (each instance's chosen audit, what trainers
// read, matched on the instance key: core/view_key.h). Both banks are read in key order at the same
// time, a page at a time, so memory does not grow with the banks (only the listed disagreements, at
// most CompareOptions::max_listed pairs, and a few example keys are kept).
//
//   CompareOptions o;  o.max_listed = 100;
//   StatusOr<TeacherComparison> c = CompareBanks(*bank_a, *bank_b, o);
//   if (!c.ok()) ...;                        // e.g. no key in both banks
//   std::cout << FormatComparison(*c);       // for people
//   std::cout << ComparisonToJson(*c).dump(2);  // for scripts (fields: docs/compare.md)
//
// Definitions (a "key" is an audit key with a stored audit, whatever its status; by instance,
// an instance key with a chosen audit):
//   same crop     a key in both banks whose crops have the same image hash (or either hash is
//                 unknown). A key in both with different hashes is counted in different_crop
//                 and left out of every figure below: the teachers did not see the same image.
//                 By instance, an instance whose chosen audits are of different views is
//                 counted in different_view and compared (the instance is what trainers read).
//   classified    a teacher's audit of status valid or repaired with a class. Invalid and
//                 failed audits (and an audit without a class) are never agreement: they are
//                 counted in the usable table, per teacher, and left out of the pair figures.
//   class agreement  over same-crop keys both teachers classified: the share where the two
//                 classes are equal; overall and by the annotation class of the crop.
//   teacher vs annotation  each teacher's BankStats (core/bank_stats.h, the figures of
//                 `visa stats`, computed by storage::AccumulateAudit) over the same-crop keys:
//                 closed-set agreement, per annotation class (Table 7) and per reliability bin
//                 (Table 8, ReliabilityBin); an invalid audit counts there as disagreement, as
//                 in `visa stats`.
//   attributes    over same-crop keys where both audits are valid or repaired and both have
//                 attributes: the Jaccard index of the two sets of true attributes (1 when both
//                 are empty), the share of the 10 attributes that are equal, how many keys have
//                 all 10 equal, and per attribute how many keys have it equal.
//   disagreement  a same-crop key both teachers classified, with different classes.
//
// Errors: FAILED_PRECONDITION when no key is in both banks (naming how many each holds and
// what to compare instead) or when every key in both is a different crop; a bank read error
// is returned as it is. Thread safety: reads the banks through their thread-safe API; the
// result is a plain value and the formatters are pure.
#ifndef VISA_REPORT_COMPARE_H_
#define VISA_REPORT_COMPARE_H_

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/bank_stats.h"
#include "core/records.h"
#include "core/status.h"
#include "core/taxonomy.h"
#include "storage/bank.h"

namespace visa::report {

// A teacher as recorded: a model and a prompt version, with how many runs or audits carry it.
struct TeacherTag {
  std::string model, prompt_version;
  int64_t count = 0;
  friend bool operator==(const TeacherTag&, const TeacherTag&) = default;
};

// At most this many distinct teachers are kept per bank (more are summed in other_audits).
inline constexpr int kMaxTeacherTags = 16;
// At most this many example keys are kept per key list (only in A, only in B, different crop).
inline constexpr int kMaxExampleKeys = 10;

// One bank's side of the comparison.
struct CompareSide {
  std::string dir;
  std::string bank_id;
  int64_t audits = 0;                  // every stored audit (by instance: chosen audits)
  std::vector<TeacherTag> runs;        // from the run log (Bank::Runs), count = runs
  std::vector<TeacherTag> audit_tags;  // from the audits themselves, count = audits
  int64_t other_audits = 0;            // audits of teachers beyond kMaxTeacherTags
  BankStats vs_annotation;             // over the same-crop keys (see the definitions)
  int64_t classified = 0;              // same-crop keys this teacher classified
};

// Agreement of the two teachers' classes over one group of keys both classified.
struct PairCell {
  int64_t compared = 0;
  int64_t agree = 0;
  double rate() const { return compared ? static_cast<double>(agree) / compared : 0; }
  friend bool operator==(const PairCell&, const PairCell&) = default;
};

// A same-crop key where the teachers' classes differ: both audits, without their raw answers
// (`visa get KEY --bank DIR` prints those).
struct Disagreement {
  AuditRecord a, b;
};

struct TeacherComparison {
  CompareSide a, b;
  bool by_instance = false;  // keys below are instance keys (CompareOptions::by_instance)
  // Keys.
  int64_t keys_in_both = 0, only_in_a = 0, only_in_b = 0;
  int64_t different_crop = 0;  // in both, other image hash: left out of everything below
  int64_t different_view = 0;  // by instance: chosen audits of different views (compared)
  std::vector<std::string> only_in_a_examples, only_in_b_examples, different_crop_examples;
  std::vector<std::string> different_view_examples;
  // Usable audits over the same-crop keys (keys_in_both - different_crop of them).
  int64_t same_crop = 0;
  int64_t both_classified = 0, only_a_classified = 0, only_b_classified = 0, neither = 0;
  // Class agreement over both_classified keys.
  PairCell overall;
  std::array<PairCell, kNumObjectClasses> by_annotation_class{};
  PairCell no_annotation_class;  // keys whose crop has no annotation class
  // class_matrix[i][j]: keys teacher A called class i and teacher B class j (ObjectClass order).
  std::array<std::array<int64_t, kNumObjectClasses>, kNumObjectClasses> class_matrix{};
  // Attributes.
  int64_t attributes_compared = 0;
  double jaccard_sum = 0;      // mean = jaccard_sum / attributes_compared
  double equal_share_sum = 0;  // mean share of equal attributes, likewise
  int64_t attributes_all_equal = 0;
  std::array<int64_t, kNumAttributes> attribute_equal{};  // Attribute order
  // Disagreements: how many, and the first max_listed of them in key order.
  int64_t disagreements = 0;
  std::vector<Disagreement> listed;

  double mean_jaccard() const {
    return attributes_compared ? jaccard_sum / attributes_compared : 0;
  }
  double mean_equal_share() const {
    return attributes_compared ? equal_share_sum / attributes_compared : 0;
  }
};

struct CompareOptions {
  int max_listed = 480;      // disagreements kept (>= 0); each costs about 2 KB
  bool by_instance = false;  // each instance's chosen audit, matched on the instance key
};

// Compares bank `a` with bank `b` (each opened read-only or not; only read). The sides' dir
// and bank_id are taken from the banks.
StatusOr<TeacherComparison> CompareBanks(const storage::Bank& a, const storage::Bank& b,
                                         const CompareOptions& options);

// The Jaccard index of two attribute vectors' true sets (1 when both are empty).
double AttributeJaccard(const std::array<bool, kNumAttributes>& x,
                        const std::array<bool, kNumAttributes>& y);

std::string FormatComparison(const TeacherComparison& c);
nlohmann::json ComparisonToJson(const TeacherComparison& c);

}  // namespace visa::report

#endif  // VISA_REPORT_COMPARE_H_
