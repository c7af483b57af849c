// FormatComparison and ComparisonToJson (report/compare.h). The JSON fields are listed in
// docs/compare.md; keep the two in step.
#include <cstdarg>
#include <cstdio>

#include "core/view_key.h"
#include "report/compare.h"
#include "report/gallery_html.h"
#include "report/stats_report.h"

namespace visa::report {
namespace {

using nlohmann::json;

std::string Pct(double share) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f%%", 100 * share);
  return b;
}

std::string OptNum(const std::optional<double>& v) { return v ? gallery_html::Fixed(*v, 2) : "-"; }

std::string ClassName(const std::optional<ObjectClass>& c, const char* none) {
  return c ? std::string(ObjectClassName(*c)) : std::string(none);
}

// "87.3% (1004 / 1150)", or "-" for an empty group (never a 0.0% that reads as disagreement).
std::string PairText(const PairCell& p) {
  if (p.compared == 0) return "-";
  return Pct(p.rate()) + " (" + std::to_string(p.agree) + " / " + std::to_string(p.compared) + ")";
}

std::string AgreeText(const AgreementCell& c) {
  return c.audits > 0 ? Pct(c.top1_rate()) : std::string("-");
}

std::string Line(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Line(const char* fmt, ...) {
  char b[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(b, sizeof b, fmt, ap);
  va_end(ap);
  return b;
}

std::string Tags(const std::vector<TeacherTag>& tags, const char* unit) {
  if (tags.empty()) return "none recorded";
  std::string o;
  for (const TeacherTag& t : tags) {
    if (!o.empty()) o += "; ";
    o += (t.model.empty() ? "(no model)" : t.model) + ", prompt " +
         (t.prompt_version.empty() ? "(none)" : t.prompt_version) + " (" + std::to_string(t.count) +
         " " + unit + (t.count == 1 ? "" : "s") + ")";
  }
  return o;
}

std::string Examples(const std::vector<std::string>& keys, int64_t total) {
  if (keys.empty()) return "";
  std::string o = "  e.g.";
  for (const std::string& k : keys) o += " " + k;
  if (total > static_cast<int64_t>(keys.size())) o += " ...";
  return o;
}

std::string SideText(const char* name, const CompareSide& s) {
  std::string o =
      Line("  %s  %s  (%lld audits)\n", name, s.dir.c_str(), static_cast<long long>(s.audits));
  o += "     runs:   " + Tags(s.runs, "run") + "\n";
  o += "     audits: " + Tags(s.audit_tags, "audit");
  if (s.other_audits > 0) o += "; others (" + std::to_string(s.other_audits) + " audits)";
  return o + "\n";
}

// Whether the two banks' audits carry the same (model, prompt version) pairs.
bool SameTeachers(const CompareSide& a, const CompareSide& b) {
  if (a.audit_tags.size() != b.audit_tags.size() || a.audit_tags.empty()) return false;
  for (const TeacherTag& t : a.audit_tags) {
    bool found = false;
    for (const TeacherTag& u : b.audit_tags) {
      found = found || (t.model == u.model && t.prompt_version == u.prompt_version);
    }
    if (!found) return false;
  }
  return true;
}

json TagsJson(const std::vector<TeacherTag>& tags, const char* unit) {
  json a = json::array();
  for (const TeacherTag& t : tags) {
    a.push_back({{"model", t.model}, {"prompt_version", t.prompt_version}, {unit, t.count}});
  }
  return a;
}

json PairJson(const PairCell& p) {
  return json{{"compared", p.compared},
              {"agree", p.agree},
              {"rate", p.compared > 0 ? json(p.rate()) : json(nullptr)}};
}

// A side's teacher-vs-annotation figures: the fields of `visa stats --json` that an audit
// stream gives (the queue, scenes and generation cost are the bank's, not the comparison's).
json VsAnnotationJson(const BankStats& s) {
  StatsReport r;
  r.stats = s;
  json j = StatsReportToJson(r);
  j.erase("queue");
  j.erase("generation_cost");
  j["diagnostics"].erase("scenes_total");
  j["diagnostics"].erase("scenes_audited");
  return j;
}

json SideJson(const CompareSide& s) {
  return json{{"dir", s.dir},
              {"bank_id", s.bank_id},
              {"audits", s.audits},
              {"runs", TagsJson(s.runs, "runs")},
              {"audit_teachers", TagsJson(s.audit_tags, "audits")},
              {"other_teacher_audits", s.other_audits},
              {"classified", s.classified},
              {"vs_annotation", VsAnnotationJson(s.vs_annotation)}};
}

json VerdictJson(const AuditRecord& r) {
  auto opt = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  return json{{"class", r.audit.cls ? json(ObjectClassName(*r.audit.cls)) : json(nullptr)},
              {"confidence", opt(r.audit.confidence)},
              {"reliability", opt(r.audit.reliability)},
              {"status", AuditStatusName(r.status)},
              {"reason", r.audit.reason ? json(*r.audit.reason) : json(nullptr)},
              {"model", r.model},
              {"audit_key", r.key()}};
}

// A listed disagreement's key: the audit key, or by instance the instance key.
std::string ListedKey(const TeacherComparison& c, const Disagreement& d) {
  return c.by_instance ? std::string(InstanceKeyOfKey(d.a.key())) : d.a.key();
}

}  // namespace

std::string FormatComparison(const TeacherComparison& c) {
  std::string o = "Teachers\n" + SideText("A", c.a) + SideText("B", c.b);
  if (SameTeachers(c.a, c.b)) {
    o += "  note: both banks record the same teachers (model and prompt version): is this the "
         "comparison meant?\n";
  }
  o += c.by_instance ? "\nInstances (each instance's chosen audit, matched on the instance key)\n"
                     : "\nKeys (audit keys with a stored audit)\n";
  o += Line("  in both                %8lld  (same crop %lld, different crop %lld)\n",
            static_cast<long long>(c.keys_in_both), static_cast<long long>(c.same_crop),
            static_cast<long long>(c.different_crop));
  o += Line("  only in A              %8lld", static_cast<long long>(c.only_in_a)) +
       Examples(c.only_in_a_examples, c.only_in_a) + "\n";
  o += Line("  only in B              %8lld", static_cast<long long>(c.only_in_b)) +
       Examples(c.only_in_b_examples, c.only_in_b) + "\n";
  if (c.different_view > 0) {
    o += Line("  different view         %8lld  (each bank chose another view: compared)\n",
              static_cast<long long>(c.different_view));
    o += "  " + Examples(c.different_view_examples, c.different_view) + "\n";
  }
  if (c.different_crop > 0) {
    o += Line("  different crop         %8lld  (another image in each bank: left out below)\n",
              static_cast<long long>(c.different_crop));
    o += "  " + Examples(c.different_crop_examples, c.different_crop) + "\n";
  }
  o += "\nClassified (same-crop keys; valid or repaired with a class; invalid and failed audits "
       "never agree)\n";
  o += Line("  both                   %8lld\n", static_cast<long long>(c.both_classified));
  o += Line("  only A                 %8lld\n", static_cast<long long>(c.only_a_classified));
  o += Line("  only B                 %8lld\n", static_cast<long long>(c.only_b_classified));
  o += Line("  neither                %8lld\n", static_cast<long long>(c.neither));

  o += "\nTeacher A vs teacher B: class agreement (keys both classified)\n";
  o += "  overall                " + PairText(c.overall) + "\n";
  o += "  by annotation class:\n";
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass cls = ObjectClassAt(i);
    o += Line("    %-22s %s\n",
              (std::string(ObjectClassName(cls)) + (IsRare(cls) ? " *" : "")).c_str(),
              PairText(c.by_annotation_class[i]).c_str());
  }
  if (c.no_annotation_class.compared > 0) {
    o += "    (no annotation class)  " + PairText(c.no_annotation_class) + "\n";
  }

  const BankStats& sa = c.a.vs_annotation;
  const BankStats& sb = c.b.vs_annotation;
  o += "\nTeacher vs annotation: closed-set agreement (same-crop keys; invalid = disagreement, "
       "as in visa stats)\n";
  o += "  group                    A audits   A top-1   B audits   B top-1\n";
  auto row = [&o](const std::string& name, const AgreementCell& x, const AgreementCell& y) {
    o += Line("  %-22s %10lld %9s %10lld %9s\n", name.c_str(), static_cast<long long>(x.audits),
              AgreeText(x).c_str(), static_cast<long long>(y.audits), AgreeText(y).c_str());
  };
  row("overall", sa.overall, sb.overall);
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass cls = ObjectClassAt(i);
    row(std::string(ObjectClassName(cls)) + (IsRare(cls) ? " *" : ""), sa.by_class[i],
        sb.by_class[i]);
  }
  o += "\nReliability calibration: agreement with the annotation per reliability bin (paper "
       "Table 8)\n";
  o += "  reliability              A audits   A top-1   B audits   B top-1\n";
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    row(ReliabilityBinName(i), sa.by_reliability[i], sb.by_reliability[i]);
  }
  o +=
      Line("  status valid/repaired/invalid/failed: A %lld/%lld/%lld/%lld, B %lld/%lld/%lld/%lld\n",
           static_cast<long long>(sa.by_status[0]), static_cast<long long>(sa.by_status[1]),
           static_cast<long long>(sa.by_status[2]), static_cast<long long>(sa.by_status[3]),
           static_cast<long long>(sb.by_status[0]), static_cast<long long>(sb.by_status[1]),
           static_cast<long long>(sb.by_status[2]), static_cast<long long>(sb.by_status[3]));

  o += "\nAttributes (same-crop keys where both audits are usable and have attributes)\n";
  if (c.attributes_compared == 0) {
    o += "  none compared\n";
  } else {
    o += Line("  compared %lld, mean Jaccard %s, mean share equal %s, all 10 equal %s\n",
              static_cast<long long>(c.attributes_compared),
              gallery_html::Fixed(c.mean_jaccard(), 3).c_str(),
              gallery_html::Fixed(c.mean_equal_share(), 3).c_str(),
              Pct(static_cast<double>(c.attributes_all_equal) / c.attributes_compared).c_str());
    o += "  equal per attribute:\n";
    for (int i = 0; i < kNumAttributes; ++i) {
      o += Line("    %-24s %7s\n", std::string(AttributeKey(AttributeAt(i))).c_str(),
                Pct(static_cast<double>(c.attribute_equal[i]) / c.attributes_compared).c_str());
    }
  }

  o += Line("\nDisagreements (same-crop keys both classified, classes differ): %lld",
            static_cast<long long>(c.disagreements));
  if (c.disagreements > static_cast<int64_t>(c.listed.size())) {
    o += ", the first " + std::to_string(c.listed.size()) + " listed";
  }
  o += "\n";
  if (!c.listed.empty()) {
    o += Line("  %-32s %-21s %-28s %s\n", "key", "annotation", "A class (reliability)",
              "B class (reliability)");
  }
  for (const Disagreement& d : c.listed) {
    const std::string ka =
        ClassName(d.a.audit.cls, "-") + " (" + OptNum(d.a.audit.reliability) + ")";
    const std::string kb =
        ClassName(d.b.audit.cls, "-") + " (" + OptNum(d.b.audit.reliability) + ")";
    o += Line("  %-32s %-21s %-28s %s\n", ListedKey(c, d).c_str(),
              ClassName(d.a.crop.annotation_class, "?").c_str(), ka.c_str(), kb.c_str());
  }
  return o;
}

json ComparisonToJson(const TeacherComparison& c) {
  json by_class = json::object();
  for (int i = 0; i < kNumObjectClasses; ++i) {
    by_class[std::string(ObjectClassName(ObjectClassAt(i)))] = PairJson(c.by_annotation_class[i]);
  }
  json classes = json::array();
  json matrix = json::array();
  for (int i = 0; i < kNumObjectClasses; ++i) {
    classes.push_back(ObjectClassName(ObjectClassAt(i)));
    matrix.push_back(c.class_matrix[i]);
  }
  json equal_by = json::object();
  for (int i = 0; i < kNumAttributes; ++i) {
    equal_by[std::string(AttributeKey(AttributeAt(i)))] = c.attribute_equal[i];
  }
  const bool any_attr = c.attributes_compared > 0;
  json listed = json::array();
  for (const Disagreement& d : c.listed) {
    listed.push_back({{"key", ListedKey(c, d)},
                      {"annotation_class", d.a.crop.annotation_class
                                               ? json(ObjectClassName(*d.a.crop.annotation_class))
                                               : json(nullptr)},
                      {"a", VerdictJson(d.a)},
                      {"b", VerdictJson(d.b)}});
  }
  return json{
      {"by_instance", c.by_instance},
      {"a", SideJson(c.a)},
      {"b", SideJson(c.b)},
      {"keys",
       {{"in_both", c.keys_in_both},
        {"same_crop", c.same_crop},
        {"different_crop", c.different_crop},
        {"only_in_a", c.only_in_a},
        {"only_in_b", c.only_in_b},
        {"only_in_a_examples", c.only_in_a_examples},
        {"only_in_b_examples", c.only_in_b_examples},
        {"different_crop_examples", c.different_crop_examples},
        {"different_view", c.different_view},
        {"different_view_examples", c.different_view_examples}}},
      {"classified",
       {{"both", c.both_classified},
        {"only_a", c.only_a_classified},
        {"only_b", c.only_b_classified},
        {"neither", c.neither}}},
      {"class_agreement",
       {{"overall", PairJson(c.overall)},
        {"by_annotation_class", by_class},
        {"no_annotation_class", PairJson(c.no_annotation_class)}}},
      {"class_matrix", {{"classes", classes}, {"a_rows_b_columns", matrix}}},
      {"attributes",
       {{"compared", c.attributes_compared},
        {"mean_jaccard", any_attr ? json(c.mean_jaccard()) : json(nullptr)},
        {"mean_equal_share", any_attr ? json(c.mean_equal_share()) : json(nullptr)},
        {"all_equal", c.attributes_all_equal},
        {"equal_by_attribute", equal_by}}},
      {"disagreements",
       {{"total", c.disagreements},
        {"listed", listed},
        {"truncated", c.disagreements > static_cast<int64_t>(c.listed.size())}}},
  };
}

}  // namespace visa::report
