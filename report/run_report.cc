#include "report/run_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <map>
#include <set>

#include "core/checked_number.h"
#include "core/taxonomy.h"

namespace visa::report {
namespace {

using nlohmann::json;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

Status Bad(const std::string& file, const std::string& what) {
  return Status::InvalidArgument(file + ": " + what +
                                 " (expected the output of `visa eval --json`)");
}

// A percentage in [0, 100] or null; anything else is an error naming the field.
StatusOr<double> Percent(const json& obj, const char* key, const std::string& file,
                         const std::string& where) {
  std::string field = where + "." + key;
  if (field[0] == '.') field.erase(0, 1);
  auto it = obj.find(key);
  if (it == obj.end()) return Bad(file, field + " is missing");
  if (it->is_null()) return kNan;
  if (!it->is_number()) return Bad(file, field + " is not a number");
  const double v = it->get<double>();
  if (!(v >= 0 && v <= 100)) {  // NaN too
    return Bad(file, field + ": " + it->dump() + " is outside [0, 100] (a percentage)");
  }
  return v;
}

// all + near_20m of one evaluation into RunMetrics over `classes`.
StatusOr<RunMetrics> MetricsFrom(const json& all, const json& near,
                                 const std::vector<std::string>& classes, const std::string& file,
                                 const std::string& where) {
  RunMetrics m;
  if (all.is_null()) {  // a horizon with 0 frames
    for (double& v : m.headline) v = kNan;
    m.class_iou.assign(classes.size(), kNan);
    return m;
  }
  if (!all.is_object() || !near.is_object()) {
    return Bad(file, where + ": 'all' and 'near_20m' must be objects");
  }
  const char* keys[4] = {"iou", "miou", "object_miou", "rare_miou"};
  for (int i = 0; i < 4; ++i) {
    StatusOr<double> v = Percent(all, keys[i], file, where + ".all");
    if (!v.ok()) return v.status();
    m.headline[i] = *v;
  }
  StatusOr<double> near_obj = Percent(near, "object_miou", file, where + ".near_20m");
  if (!near_obj.ok()) return near_obj.status();
  m.headline[4] = *near_obj;
  auto ci = all.find("class_iou");
  if (ci == all.end() || !ci->is_object()) return Bad(file, where + ".all.class_iou is missing");
  for (const std::string& c : classes) {
    StatusOr<double> v = Percent(*ci, c.c_str(), file, where + ".all.class_iou");
    if (!v.ok()) return v.status();
    m.class_iou.push_back(*v);
  }
  return m;
}

Stat StatOf(const std::vector<double>& values) {
  Stat s;
  double sum = 0;
  for (double v : values) {
    if (std::isnan(v)) continue;
    sum += v;
    ++s.n;
  }
  if (s.n == 0) return {kNan, kNan, 0};
  s.mean = sum / s.n;
  if (s.n < 2) {
    s.std = kNan;
    return s;
  }
  double ss = 0;
  for (double v : values)
    if (!std::isnan(v)) ss += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(ss / (s.n - 1));
  return s;
}

std::string Num(double v, const char* fmt = "%.2f") {
  if (std::isnan(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string Signed(double v) { return std::isnan(v) ? "-" : Num(v, "%+.2f"); }

std::string LatexEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
      case '%':
      case '$':
      case '#':
      case '_':
      case '{':
      case '}':
        out += '\\';
        out += c;
        break;
      case '~':
        out += "\\textasciitilde{}";
        break;
      case '^':
        out += "\\textasciicircum{}";
        break;
      case '\\':
        out += "\\textbackslash{}";
        break;
      case '|':  // text mode has no '|' glyph of its own
        out += "\\textbar{}";
        break;
      case '\n':  // a blank line would end the table's paragraph
      case '\r':
        out += ' ';
        break;
      default:
        out += c;
    }
  }
  return out;
}

// A Markdown table cell (or a line of prose): '|' would end the cell and a line break the row,
// so '|' and the backslash that could escape it are escaped, and a line break is a space.
std::string MarkdownText(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|' || c == '\\') out += '\\';
    out += c == '\n' || c == '\r' ? ' ' : c;
  }
  return out;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

// "mean ± std" in the format's spelling; the std left out with one run.
std::string MeanStd(const Stat& s, ReportFormat f) {
  if (s.n == 0) return "-";
  std::string out = Num(s.mean);
  if (!std::isnan(s.std)) out += (f == ReportFormat::kLatex ? " $\\pm$ " : " ± ") + Num(s.std);
  return out;
}

// A table as header + rows of cells, rendered in each format.
struct Table {
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

std::string Render(const Table& t, ReportFormat f) {
  std::string out;
  if (f == ReportFormat::kMarkdown) {
    out += "### " + t.title + "\n\n|";
    for (const std::string& h : t.header) out += " " + h + " |";
    out += "\n|";
    for (size_t i = 0; i < t.header.size(); ++i) out += i == 0 ? " --- |" : " ---: |";
    out += "\n";
    for (const auto& row : t.rows) {
      out += "|";
      for (const std::string& c : row) out += " " + c + " |";
      out += "\n";
    }
    return out + "\n";
  }
  // LaTeX.
  out += "% " + t.title + "\n\\begin{tabular}{l" + std::string(t.header.size() - 1, 'r') +
         "}\n\\hline\n";
  for (size_t i = 0; i < t.header.size(); ++i) out += (i ? " & " : "") + t.header[i];
  out += " \\\\\n\\hline\n";
  for (const auto& row : t.rows) {
    for (size_t i = 0; i < row.size(); ++i) out += (i ? " & " : "") + row[i];
    out += " \\\\\n";
  }
  return out + "\\hline\n\\end{tabular}\n\n";
}

// The horizons every run has, of its rollout or its forecast.
std::vector<int> CommonHorizons(const std::vector<RunFigures>& runs,
                                std::vector<int> RunFigures::*horizons) {
  std::set<int> common(((&runs.front())->*horizons).begin(), ((&runs.front())->*horizons).end());
  for (const RunFigures& r : runs) {
    std::set<int> h((r.*horizons).begin(), (r.*horizons).end()), keep;
    std::set_intersection(common.begin(), common.end(), h.begin(), h.end(),
                          std::inserter(keep, keep.begin()));
    common = keep;
  }
  return {common.begin(), common.end()};
}

// [horizon][headline] over a method's runs.
std::vector<std::vector<Stat>> HorizonStats(const std::vector<const RunFigures*>& rs,
                                            const std::vector<int>& horizons,
                                            std::vector<int> RunFigures::*of,
                                            std::vector<RunMetrics> RunFigures::*metrics) {
  std::vector<std::vector<Stat>> out;
  for (int h : horizons) {
    std::vector<Stat> per(kNumHeadline);
    for (int k = 0; k < kNumHeadline; ++k) {
      std::vector<double> v;
      for (const RunFigures* r : rs) {
        const std::vector<int>& hs = r->*of;
        size_t at = std::find(hs.begin(), hs.end(), h) - hs.begin();
        v.push_back((r->*metrics)[at].headline[k]);
      }
      per[k] = StatOf(v);
    }
    out.push_back(per);
  }
  return out;
}

// The evaluation spec in words, for the tables' caption and the errors: "classes car, bus;
// mask camera; absent skip; ignore_gt_noise false" (classes first, named; the rest by key).
std::string SpecWords(const nlohmann::json& spec) {
  auto value = [](const std::string& key, const nlohmann::json& v) -> std::string {
    if (v.is_string()) return v.get<std::string>();
    if (v.is_array()) {
      std::string out;
      for (const nlohmann::json& e : v) {
        std::string item = e.dump();
        if (key == "classes" && e.is_number_integer() && e.get<int64_t>() >= 0 &&
            e.get<int64_t>() < 18) {
          item = std::string(OccupancyClassName(static_cast<int>(e.get<int64_t>())));
        } else if (e.is_string()) {
          item = e.get<std::string>();
        }
        out += (out.empty() ? "" : ", ") + item;
      }
      return out;
    }
    return v.dump();
  };
  std::string out;
  if (spec.contains("classes")) out = "classes " + value("classes", spec["classes"]);
  for (const auto& [key, v] : spec.items()) {
    if (key == "classes") continue;
    out += (out.empty() ? "" : "; ") + key + " " + value(key, v);
  }
  return out;
}

}  // namespace

StatusOr<RunFigures> RunFromJson(const json& j, const std::string& file) {
  if (!j.is_object()) return Bad(file, "not a JSON object");
  RunFigures r;
  r.file = file;
  for (const char* key : {"method", "protocol"}) {
    auto it = j.find(key);
    if (it == j.end() || !it->is_string())
      return Bad(file, std::string("'") + key + "' is missing");
  }
  r.method = j["method"].get<std::string>();
  r.protocol = j["protocol"].get<std::string>();
  if (auto it = j.find("run"); it != j.end() && it->is_string()) r.run = it->get<std::string>();
  auto spec = j.find("spec");
  if (spec == j.end() || !spec->is_object()) return Bad(file, "'spec' is missing");
  r.spec = *spec;
  if (r.protocol == "surroundocc" && !r.spec.contains("geometry")) {
    return Status::InvalidArgument(
        file +
        ": written by an older visa eval, whose protocol 'surroundocc' was GaussianFormer's "
        "metric; that protocol is now 'gaussianformer' ('surroundocc' is SurroundOcc's own "
        "evaluation, 0 = empty): re-run visa eval --protocol gaussianformer");
  }
  auto all = j.find("all");
  r.has_all = !(all != j.end() && all->is_null() && j.contains("forecast"));
  if (r.has_all && (all == j.end() || !all->is_object() || !all->contains("class_iou") ||
                    !(*all)["class_iou"].is_object())) {
    return Bad(file, "'all.class_iou' is missing");
  }
  if (r.has_all) {
    for (const auto& [name, v] : (*all)["class_iou"].items()) r.classes.push_back(name);
  }
  // nlohmann orders object keys alphabetically; the spec lists the classes in label order.
  if (auto cls = r.spec.find("classes"); cls != r.spec.end() && cls->is_array()) {
    std::vector<std::string> ordered;
    for (const json& c : *cls) {
      std::optional<int64_t> label = Int64OfJson(c);  // get<int> would wrap 2^32 + 3 to 3
      if (!label || *label < 0 || *label > 16) {
        return Bad(file, "spec.classes holds a value that is not a class 0..16");
      }
      ordered.emplace_back(OccupancyClassName(static_cast<int>(*label)));
    }
    std::set<std::string> a(ordered.begin(), ordered.end()), b(r.classes.begin(), r.classes.end());
    if (r.has_all && a != b)
      return Bad(file, "spec.classes and all.class_iou name different classes");
    r.classes = ordered;
  }
  if (r.has_all) {
    json near = j.value("near_20m", json::object());
    StatusOr<RunMetrics> m = MetricsFrom(*all, near, r.classes, file, "");
    if (!m.ok()) return m.status();
    r.all = std::move(m).value();
  }
  for (const char* key : {"rollout", "forecast"}) {
    auto ro = j.find(key);
    if (ro == j.end()) continue;
    const bool fc = std::string(key) == "forecast";
    if (!ro->is_array()) return Bad(file, std::string("'") + key + "' is not an array");
    for (const json& h : *ro) {
      std::optional<int64_t> horizon =
          h.is_object() && h.contains("horizon") ? Int64OfJson(h["horizon"]) : std::nullopt;
      if (!horizon || *horizon < 1 || *horizon > 1000) {
        return Bad(file,
                   std::string("a ") + key + " entry has no 'horizon' in key frames (1..1000)");
      }
      const int k = static_cast<int>(*horizon);
      StatusOr<RunMetrics> hm =
          MetricsFrom(h.value("all", json()), h.value("near_20m", json()), r.classes, file,
                      std::string(key) + "[+" + std::to_string(k) + "]");
      if (!hm.ok()) return hm.status();
      (fc ? r.forecast_horizons : r.horizons).push_back(k);
      (fc ? r.forecast : r.rollout).push_back(std::move(hm).value());
    }
  }
  if (auto su = j.find("forecast_summary"); su != j.end() && su->is_object()) {
    const char* keys[4] = {"iou", "miou", "object_miou", "rare_miou"};
    for (int i = 0; i < 4; ++i) {
      StatusOr<double> v = Percent(*su, keys[i], file, "forecast_summary");
      if (!v.ok()) return v.status();
      r.summary[i] = *v;
    }
    r.has_summary = true;
  }
  return r;
}

StatusOr<Report> BuildReport(const std::vector<RunFigures>& runs, const std::string& baseline) {
  if (runs.empty()) return Status::InvalidArgument("no runs given");
  Report rep;
  rep.protocol = runs.front().protocol;
  rep.classes = runs.front().classes;
  rep.spec_text = runs.front().spec.dump();
  rep.spec_words = SpecWords(runs.front().spec);
  std::set<std::pair<std::string, std::string>> seen;
  std::vector<std::string> order;
  std::map<std::string, std::vector<const RunFigures*>> by_method;
  rep.has_all = runs.front().has_all;
  for (const RunFigures& r : runs) {
    if (r.has_all != rep.has_all) {
      return Status::InvalidArgument(
          r.file + ": " +
          (r.has_all ? "a per-frame run" : "a forecast run (visa eval --forecast)") + ", but " +
          runs.front().file + " is " + (rep.has_all ? "a per-frame run" : "a forecast run") +
          "; forecast runs go in a report of their own");
    }
    if (r.protocol != rep.protocol || r.spec.dump() != rep.spec_text) {
      return Status::InvalidArgument(
          r.file + ": evaluated under protocol " + r.protocol + " (" + SpecWords(r.spec) +
          "), but " + runs.front().file + " under " + rep.protocol + " (" + rep.spec_words + ")" +
          "; runs in one table must share the protocol, classes, mask and absent rule");
    }
    if (!r.run.empty() && !seen.insert({r.method, r.run}).second) {
      return Status::InvalidArgument(r.file + ": method '" + r.method + "' run '" + r.run +
                                     "' is given twice; each run counts once");
    }
    if (!by_method.count(r.method)) order.push_back(r.method);
    by_method[r.method].push_back(&r);
  }
  rep.baseline = baseline.empty() ? order.front() : baseline;
  if (!by_method.count(rep.baseline)) {
    std::string names;
    for (const std::string& m : order) names += (names.empty() ? "" : ", ") + ("'" + m + "'");
    return Status::InvalidArgument("--baseline '" + baseline + "' names no method; the runs have " +
                                   names);
  }
  rep.horizons = CommonHorizons(runs, &RunFigures::horizons);
  rep.forecast_horizons = CommonHorizons(runs, &RunFigures::forecast_horizons);
  for (const std::string& method : order) {
    MethodRow row;
    row.method = method;
    const auto& rs = by_method[method];
    for (const RunFigures* r : rs) row.runs.push_back(r->run.empty() ? r->file : r->run);
    for (int k = 0; k < kNumHeadline; ++k) {
      std::vector<double> v;
      for (const RunFigures* r : rs) v.push_back(r->has_all ? r->all.headline[k] : kNan);
      row.headline[k] = StatOf(v);
    }
    for (size_t c = 0; c < rep.classes.size() && rep.has_all; ++c) {
      std::vector<double> v;
      for (const RunFigures* r : rs) v.push_back(r->all.class_iou[c]);
      row.class_iou.push_back(StatOf(v));
    }
    row.rollout = HorizonStats(rs, rep.horizons, &RunFigures::horizons, &RunFigures::rollout);
    row.forecast = HorizonStats(rs, rep.forecast_horizons, &RunFigures::forecast_horizons,
                                &RunFigures::forecast);
    for (int k = 0; k < 4; ++k) {
      std::vector<double> v;
      for (const RunFigures* r : rs) v.push_back(r->has_summary ? r->summary[k] : kNan);
      row.summary[k] = StatOf(v);
    }
    rep.rows.push_back(std::move(row));
  }
  const MethodRow& base = *std::find_if(rep.rows.begin(), rep.rows.end(), [&](const MethodRow& r) {
    return r.method == rep.baseline;
  });
  for (MethodRow& row : rep.rows) {
    for (int k = 0; k < kNumHeadline; ++k) {
      row.delta[k] =
          row.method == rep.baseline ? kNan : row.headline[k].mean - base.headline[k].mean;
    }
  }
  return rep;
}

std::optional<ReportFormat> ReportFormatFromName(const std::string& name) {
  if (name == "md" || name == "markdown") return ReportFormat::kMarkdown;
  if (name == "latex" || name == "tex") return ReportFormat::kLatex;
  if (name == "csv") return ReportFormat::kCsv;
  return std::nullopt;
}

std::string FormatReport(const Report& r, ReportFormat f) {
  if (f == ReportFormat::kCsv) {
    std::string out = "table,method,metric,runs,mean,std,delta\n";
    auto line = [&](const std::string& table, const std::string& method, const std::string& metric,
                    const Stat& s, double delta) {
      out += CsvField(table) + "," + CsvField(method) + "," + CsvField(metric) + "," +
             std::to_string(s.n) + "," + (s.n ? Num(s.mean, "%.4f") : "") + "," +
             (std::isnan(s.std) ? "" : Num(s.std, "%.4f")) + "," +
             (std::isnan(delta) ? "" : Num(delta, "%.4f")) + "\n";
    };
    for (const MethodRow& row : r.rows) {
      for (int k = 0; k < kNumHeadline && r.has_all; ++k) {
        line("main", row.method, kHeadlineNames[k], row.headline[k], row.delta[k]);
      }
      for (size_t c = 0; c < r.classes.size() && r.has_all; ++c) {
        line("per_class", row.method, r.classes[c], row.class_iou[c], kNan);
      }
      for (size_t h = 0; h < r.horizons.size(); ++h) {
        for (int k = 0; k < 4; ++k) {
          line("rollout+" + std::to_string(r.horizons[h]), row.method, kHeadlineNames[k],
               row.rollout[h][k], kNan);
        }
      }
      for (size_t h = 0; h < r.forecast_horizons.size(); ++h) {
        for (int k = 0; k < 4; ++k) {
          line("forecast+" + std::to_string(r.forecast_horizons[h]), row.method, kHeadlineNames[k],
               row.forecast[h][k], kNan);
        }
      }
      for (int k = 0; k < 4 && row.summary[0].n > 0; ++k) {
        line("forecast_mean_1_3s", row.method, kHeadlineNames[k], row.summary[k], kNan);
      }
    }
    return out;
  }
  const bool tex = f == ReportFormat::kLatex;
  auto name = [&](const std::string& m) { return tex ? LatexEscape(m) : MarkdownText(m); };
  std::string out;
  if (!tex) {
    out += "Protocol " + r.protocol + " (" + r.spec_words + ")" +
           "; mean ± sample std over runs; Δ = " + "difference of the means from " +
           MarkdownText(r.baseline) + ".\n\n";
  } else {
    out += "% visa report: protocol " + r.protocol + " (" + LatexEscape(r.spec_words) + ")" +
           "; mean $\\pm$ sample std "
           "over runs; differences from " +
           LatexEscape(r.baseline) + "\n";
  }
  Table main{"Main results", {"Method", "Runs"}, {}};
  for (int k = 0; k < kNumHeadline; ++k) main.header.push_back(kHeadlineNames[k]);
  for (int k = 0; k < kNumHeadline; ++k) {
    main.header.push_back((tex ? "$\\Delta$ " : "Δ ") + std::string(kHeadlineNames[k]));
  }
  for (const MethodRow& row : r.rows) {
    std::vector<std::string> cells = {name(row.method), std::to_string(row.runs.size())};
    for (int k = 0; k < kNumHeadline; ++k) cells.push_back(MeanStd(row.headline[k], f));
    for (int k = 0; k < kNumHeadline; ++k) cells.push_back(Signed(row.delta[k]));
    main.rows.push_back(cells);
  }
  Table per_class{"Per-class IoU (mean over runs)", {"Method"}, {}};
  for (const std::string& c : r.classes) per_class.header.push_back(name(c));
  for (const MethodRow& row : r.rows) {
    std::vector<std::string> cells = {name(row.method)};
    for (const Stat& s : row.class_iou) cells.push_back(Num(s.mean));
    per_class.rows.push_back(cells);
  }
  if (r.has_all) out += Render(main, f) + Render(per_class, f);
  auto horizon_table = [&](const std::string& title, const std::vector<int>& horizons,
                           std::vector<std::vector<Stat>> MethodRow::*stats, bool summary) {
    Table t{title, {"Horizon", "Method"}, {}};
    for (int k = 0; k < 4; ++k) t.header.push_back(kHeadlineNames[k]);
    for (size_t h = 0; h < horizons.size(); ++h) {
      for (const MethodRow& row : r.rows) {
        std::vector<std::string> cells = {Num(0.5 * horizons[h], "%.1f") + " s", name(row.method)};
        for (int k = 0; k < 4; ++k) cells.push_back(MeanStd((row.*stats)[h][k], f));
        t.rows.push_back(cells);
      }
    }
    for (const MethodRow& row : r.rows) {
      if (!summary || row.summary[0].n == 0) continue;
      std::vector<std::string> cells = {"mean 1-3 s", name(row.method)};
      for (int k = 0; k < 4; ++k) cells.push_back(MeanStd(row.summary[k], f));
      t.rows.push_back(cells);
    }
    out += Render(t, f);
  };
  if (!r.horizons.empty()) {
    horizon_table("Ego-motion-compensated static-world rollout", r.horizons, &MethodRow::rollout,
                  false);
  }
  if (!r.forecast_horizons.empty()) {
    horizon_table("OccWorld-style forecast (mean 1-3 s: OccWorld's summary)", r.forecast_horizons,
                  &MethodRow::forecast, true);
  }
  return out;
}

}  // namespace visa::report
