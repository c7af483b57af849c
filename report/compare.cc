// CompareBanks: the two banks merged in key order. Bank A is streamed with ForEachAudit; bank B
// is read beside it a page at a time (Bank::List, same filter), so both advance together and
// nothing but one page of B and one chunk per shard of A is held. Per audit key both read every
// view (ListFilter::all_views); by instance both read one chosen audit per instance, in
// instance-key order, matched on that key.
#include "report/compare.h"

#include <optional>
#include <utility>

#include "core/view_key.h"
#include "storage/bank_stats.h"

namespace visa::report {
namespace {

constexpr int kPageSize = 256;

// Bank B in key order, one List page at a time.
class PageCursor {
 public:
  PageCursor(const storage::Bank& bank, const storage::ListFilter& filter)
      : bank_(bank), filter_(filter) {}

  // The record at the cursor; nullptr at the end.
  StatusOr<const AuditRecord*> Peek() {
    while (pos_ == page_.size() && !done_) {
      StatusOr<storage::ListPage> p = bank_.List(filter_, token_, kPageSize);
      if (!p.ok()) return p.status().WithContext("bank " + bank_.dir());
      page_ = std::move(p->records);
      pos_ = 0;
      token_ = std::move(p->next_page_token);
      done_ = token_.empty();
    }
    return pos_ < page_.size() ? &page_[pos_] : nullptr;
  }
  void Next() { ++pos_; }

 private:
  const storage::Bank& bank_;
  const storage::ListFilter filter_;
  std::vector<AuditRecord> page_;
  size_t pos_ = 0;
  std::string token_;
  bool done_ = false;
};

void AddTag(std::vector<TeacherTag>& tags, int64_t* other, const std::string& model,
            const std::string& prompt_version, int64_t n) {
  for (TeacherTag& t : tags) {
    if (t.model == model && t.prompt_version == prompt_version) {
      t.count += n;
      return;
    }
  }
  if (static_cast<int>(tags.size()) < kMaxTeacherTags) {
    tags.push_back({model, prompt_version, n});
  } else if (other) {
    *other += n;
  }
}

void AddExample(std::vector<std::string>& examples, const std::string& key) {
  if (static_cast<int>(examples.size()) < kMaxExampleKeys) examples.push_back(key);
}

bool Classified(const AuditRecord& r) {
  return (r.status == AuditStatus::kValid || r.status == AuditStatus::kRepaired) &&
         r.audit.cls.has_value();
}

bool Usable(const AuditRecord& r) {
  return r.status == AuditStatus::kValid || r.status == AuditStatus::kRepaired;
}

// The key the two banks are matched on: the audit key, or with by_instance the instance's key.
std::string MatchKey(const AuditRecord& r, bool by_instance) {
  return std::string(by_instance ? InstanceKeyOfKey(r.key()) : std::string_view(r.key()));
}

bool SameCrop(const AuditRecord& a, const AuditRecord& b) {
  const std::string& ha = a.crop.image_hash;
  const std::string& hb = b.crop.image_hash;
  return ha.empty() || hb.empty() || ha == hb;
}

// Accumulates one key that is in both banks.
class PairAccumulator {
 public:
  PairAccumulator(TeacherComparison* c, int max_listed) : c_(*c), max_listed_(max_listed) {}

  void Add(const AuditRecord& a, const AuditRecord& b) {
    ++c_.keys_in_both;
    if (a.key() != b.key()) {  // by instance: each bank chose another view (another image)
      ++c_.different_view;
      AddExample(c_.different_view_examples, std::string(InstanceKeyOfKey(a.key())));
    } else if (!SameCrop(a, b)) {
      ++c_.different_crop;
      AddExample(c_.different_crop_examples, a.key());
      return;
    }
    ++c_.same_crop;
    storage::AccumulateAudit(a, &c_.a.vs_annotation);
    storage::AccumulateAudit(b, &c_.b.vs_annotation);
    const bool ca = Classified(a), cb = Classified(b);
    c_.a.classified += ca;
    c_.b.classified += cb;
    if (ca && cb) {
      AddClasses(a, b);
    } else if (ca) {
      ++c_.only_a_classified;
    } else if (cb) {
      ++c_.only_b_classified;
    } else {
      ++c_.neither;
    }
    if (Usable(a) && Usable(b) && a.audit.attributes && b.audit.attributes) {
      AddAttributes(*a.audit.attributes, *b.audit.attributes);
    }
  }

 private:
  void AddClasses(const AuditRecord& a, const AuditRecord& b) {
    ++c_.both_classified;
    const bool agree = *a.audit.cls == *b.audit.cls;
    for (PairCell* cell :
         {&c_.overall, a.crop.annotation_class
                           ? &c_.by_annotation_class[Index(*a.crop.annotation_class)]
                           : &c_.no_annotation_class}) {
      ++cell->compared;
      cell->agree += agree;
    }
    ++c_.class_matrix[Index(*a.audit.cls)][Index(*b.audit.cls)];
    if (agree) return;
    ++c_.disagreements;
    if (static_cast<int>(c_.listed.size()) >= max_listed_) return;
    c_.listed.push_back({a, b});
    c_.listed.back().a.raw_response.clear();  // not shown; kept out to bound memory
    c_.listed.back().b.raw_response.clear();
  }

  void AddAttributes(const std::array<bool, kNumAttributes>& x,
                     const std::array<bool, kNumAttributes>& y) {
    ++c_.attributes_compared;
    c_.jaccard_sum += AttributeJaccard(x, y);
    int equal = 0;
    for (int i = 0; i < kNumAttributes; ++i) {
      if (x[i] == y[i]) {
        ++equal;
        ++c_.attribute_equal[i];
      }
    }
    c_.equal_share_sum += static_cast<double>(equal) / kNumAttributes;
    c_.attributes_all_equal += equal == kNumAttributes;
  }

  TeacherComparison& c_;
  const int max_listed_;
};

Status ReadRuns(const storage::Bank& bank, CompareSide* side) {
  StatusOr<std::vector<storage::RunInfo>> runs = bank.Runs();
  if (!runs.ok()) return runs.status().WithContext("bank " + bank.dir());
  for (const storage::RunInfo& r : *runs) {
    AddTag(side->runs, nullptr, r.model, r.prompt_version, 1);
  }
  return Status::Ok();
}

Status NoCommonKeys(const TeacherComparison& c) {
  std::string why = std::string(c.by_instance ? "no instance" : "no audit key") +
                    " is in both banks (A " + c.a.dir + ": " + std::to_string(c.a.audits) +
                    " audits, B " + c.b.dir + ": " + std::to_string(c.b.audits) + " audits)";
  if (c.a.audits == 0 || c.b.audits == 0) {
    why += ": bank " + std::string(c.a.audits == 0 ? "A" : "B") +
           " holds no audit yet; audit the crops into it first (`visa audit --manifest ... "
           "--bank DIR`)";
  } else {
    why +=
        ": they audited different crops; compare banks made from the same manifest (e.g. "
        "two `visa audit` runs with different --vlm-model over one manifest)";
  }
  return Status::FailedPrecondition(why);
}

}  // namespace

double AttributeJaccard(const std::array<bool, kNumAttributes>& x,
                        const std::array<bool, kNumAttributes>& y) {
  int both = 0, either = 0;
  for (int i = 0; i < kNumAttributes; ++i) {
    both += x[i] && y[i];
    either += x[i] || y[i];
  }
  return either == 0 ? 1.0 : static_cast<double>(both) / either;
}

StatusOr<TeacherComparison> CompareBanks(const storage::Bank& a, const storage::Bank& b,
                                         const CompareOptions& options) {
  if (options.max_listed < 0) return Status::InvalidArgument("max_listed: must be >= 0");
  TeacherComparison c;
  c.a.dir = a.dir();
  c.a.bank_id = a.bank_id();
  c.b.dir = b.dir();
  c.b.bank_id = b.bank_id();
  VISA_RETURN_IF_ERROR(ReadRuns(a, &c.a));
  VISA_RETURN_IF_ERROR(ReadRuns(b, &c.b));

  c.by_instance = options.by_instance;
  storage::ListFilter filter;
  filter.all_views = !options.by_instance;
  const auto key_of = [&options](const AuditRecord& r) { return MatchKey(r, options.by_instance); };
  PairAccumulator pairs(&c, options.max_listed);
  PageCursor cursor_b(b, filter);
  auto count_b = [&c](const AuditRecord& r) {
    ++c.b.audits;
    AddTag(c.b.audit_tags, &c.b.other_audits, r.model, r.prompt_version, 1);
  };
  Status b_error;  // a read of B that failed inside A's scan
  Status s = a.ForEachAudit(filter, [&](const AuditRecord& ra) -> Status {
    ++c.a.audits;
    AddTag(c.a.audit_tags, &c.a.other_audits, ra.model, ra.prompt_version, 1);
    const std::string ka = key_of(ra);
    for (;;) {
      StatusOr<const AuditRecord*> rb = cursor_b.Peek();
      if (!rb.ok()) {
        b_error = rb.status();
        return b_error;
      }
      const std::string kb = *rb == nullptr ? std::string() : key_of(**rb);
      if (*rb == nullptr || kb > ka) {
        ++c.only_in_a;
        AddExample(c.only_in_a_examples, ka);
        return Status::Ok();
      }
      count_b(**rb);
      if (kb == ka) {
        pairs.Add(ra, **rb);
        cursor_b.Next();
        return Status::Ok();
      }
      ++c.only_in_b;
      AddExample(c.only_in_b_examples, kb);
      cursor_b.Next();
    }
  });
  if (!b_error.ok()) return b_error;
  if (!s.ok()) return s.WithContext("bank " + a.dir());
  for (;;) {
    StatusOr<const AuditRecord*> rb = cursor_b.Peek();
    if (!rb.ok()) return rb.status();
    if (*rb == nullptr) break;
    count_b(**rb);
    ++c.only_in_b;
    AddExample(c.only_in_b_examples, key_of(**rb));
    cursor_b.Next();
  }
  if (c.keys_in_both == 0) return NoCommonKeys(c);
  if (c.same_crop == 0) {
    return Status::FailedPrecondition(
        "every one of the " + std::to_string(c.keys_in_both) +
        " keys in both banks has another image in each (e.g. " + c.different_crop_examples[0] +
        "): the banks were made from different extractions; compare banks of the same crops");
  }
  return c;
}

}  // namespace visa::report
