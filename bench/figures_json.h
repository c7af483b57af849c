// The figures of one benchmark run as JSON, the schema bench/run reads from every bench:
//   {"bench": "trainer_bench",
//    "figures": [{"name": "...", "value": 1.5, "unit": "ms", "target": 3, "target_op": "<=",
//                 "met": true}, ...],
//    "params": {"boxes": 60, ...}}
// A figure without a target (reported only) has target, target_op and met null.
//
//   bench::Figures f("trainer_bench");
//   f.Add("frame CPU time p50", 1.2, "ms", 3.0, "<=");
//   f.Param("boxes", 60);
//   if (!json_path.empty() && !f.Write(json_path)) return 1;
//
// Errors: Write returns false (and prints why on stderr) when the file cannot be written.
// Thread safety: a plain value; one thread.
#ifndef VISA_BENCH_FIGURES_JSON_H_
#define VISA_BENCH_FIGURES_JSON_H_

#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace visa::bench {

class Figures {
 public:
  explicit Figures(std::string bench) { doc_ = {{"bench", std::move(bench)}, {"figures", {}}}; }

  // A figure beside its target; op is ">=" or "<=".
  void Add(const std::string& name, double value, const std::string& unit,
           std::optional<double> target = std::nullopt, const std::string& op = "") {
    nlohmann::json f = {{"name", name}, {"value", Finite(value)}, {"unit", unit}};
    if (target && (op == ">=" || op == "<=")) {
      f["target"] = *target;
      f["target_op"] = op;
      f["met"] = op == ">=" ? value >= *target : value <= *target;
    } else {
      f["target"] = nullptr;
      f["target_op"] = nullptr;
      f["met"] = nullptr;
    }
    doc_["figures"].push_back(std::move(f));
  }
  // A setting of the run (sizes, counts), kept beside the figures.
  template <typename T>
  void Param(const std::string& key, const T& value) {
    doc_["params"][key] = value;
  }

  bool Write(const std::string& path) const {
    std::ofstream out(path);
    out << doc_.dump(1) << "\n";
    if (!out) std::fprintf(stderr, "cannot write %s\n", path.c_str());
    return static_cast<bool>(out);
  }

 private:
  static nlohmann::json Finite(double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  }
  nlohmann::json doc_;
};

}  // namespace visa::bench

#endif  // VISA_BENCH_FIGURES_JSON_H_
