#include "trainer/loss_json.h"
#include "core/view_key.h"

#include <cmath>
#include <map>
#include <string>

#include "core/checked_number.h"
#include "core/record_json.h"
#include "core/suggest.h"
#include "trainer/audit_match.h"
#include "trainer/box_usage.h"
#include "trainer/det_random.h"
#include "trainer/grounding.h"
#include "trainer/priors.h"
#include "trainer/visa_frame.h"
#include "trainer/visa_losses.h"
#include "trainer/visa_options_json.h"

namespace visa::trainer {
namespace {

using nlohmann::json;

Status Bad(const std::string& field, const std::string& why) {
  return Status::InvalidArgument(field + ": " + why);
}

// A finite JSON number or a clear error.
bool Finite(const json& v, double* out) {
  if (!v.is_number()) return false;
  *out = v.get<double>();
  return std::isfinite(*out);
}

struct InputBox {
  FrameBox box;
  std::vector<json> voxel_ids;  // as given (numbers or strings), or empty
  std::vector<double> logits;   // n x C
  int rows = 0;
};

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// {"tax": "few_voxels", ...}: the losses that did not use the box, each with its reason.
json NotUsed(const LossReasons& why) {
  json j = json::object();
  for (int k = 0; k < 3; ++k) {
    if (why[k] != SkipReason::kUsed) j[std::string(kLossNames[k])] = SkipReasonName(why[k]);
  }
  return j;
}

}  // namespace

StatusOr<json> ComputeLossJson(const json& in) {
  if (!in.is_object()) return Bad("input", "expected a JSON object");
  StatusOr<VisaOptions> opt = VisaOptionsFromJson(in.contains("options") ? in["options"] : json());
  if (!opt.ok()) return opt.status();
  const VisaOptions& o = *opt;

  Frame frame;
  if (in.contains("scene_token")) {
    if (!in["scene_token"].is_string()) return Bad("scene_token", "expected a string");
    frame.scene_token = in["scene_token"].get<std::string>();
  }
  if (in.contains("sample_token")) {
    if (!in["sample_token"].is_string()) return Bad("sample_token", "expected a string");
    frame.sample_token = in["sample_token"].get<std::string>();
  }
  if (in.contains("frame_index")) {
    std::optional<int> n = IntOfJson(in["frame_index"]);
    if (!n) return Bad("frame_index", "expected an integer that fits in 32 bits");
    frame.frame_index = *n;
  }

  int nc = 0;
  if (in.contains("num_classes")) {
    if (!in["num_classes"].is_number_integer() || in["num_classes"].get<int64_t>() < 2 ||
        in["num_classes"].get<int64_t>() > 4096) {
      return Bad("num_classes", "expected an integer in [2, 4096]");
    }
    nc = in["num_classes"].get<int>();
  }

  if (!in.contains("boxes") || !in["boxes"].is_array()) return Bad("boxes", "expected a list");
  std::vector<InputBox> boxes;
  for (size_t b = 0; b < in["boxes"].size(); ++b) {
    const json& jb = in["boxes"][b];
    const std::string f = "boxes[" + std::to_string(b) + "]";
    if (!jb.is_object()) return Bad(f, "expected an object");
    InputBox ib;
    ib.box.box_index = static_cast<int>(b);
    if (jb.contains("box_index")) {
      std::optional<int> n = IntOfJson(jb["box_index"]);
      if (!n) return Bad(f + ".box_index", "expected an integer that fits in 32 bits");
      ib.box.box_index = *n;
    }
    if (jb.contains("instance_token")) {
      if (!jb["instance_token"].is_string()) return Bad(f + ".instance_token", "expected a string");
      ib.box.instance_token = jb["instance_token"].get<std::string>();
    }
    if (!jb.contains("class") || !jb["class"].is_string()) {
      return Bad(f + ".class", "expected one of the 10 object class names");
    }
    std::optional<ObjectClass> cls = ObjectClassFromName(jb["class"].get<std::string>());
    if (!cls) return Bad(f + ".class", UnknownClassMessage(jb["class"].get<std::string>()));
    ib.box.cls = *cls;
    if (!jb.contains("logits") || !jb["logits"].is_array()) {
      return Bad(f + ".logits", "expected a list of rows of logits");
    }
    const json& rows = jb["logits"];
    for (size_t r = 0; r < rows.size(); ++r) {
      const std::string fr = f + ".logits[" + std::to_string(r) + "]";
      if (!rows[r].is_array()) return Bad(fr, "expected a list of numbers");
      if (nc == 0) nc = static_cast<int>(rows[r].size());
      if (static_cast<int>(rows[r].size()) != nc) {
        return Bad(fr, "expected " + std::to_string(nc) + " numbers, got " +
                           std::to_string(rows[r].size()));
      }
      for (const json& v : rows[r]) {
        double x = 0;
        if (!Finite(v, &x)) return Bad(fr, "every logit must be a finite number");
        ib.logits.push_back(x);
      }
    }
    ib.rows = static_cast<int>(rows.size());
    if (jb.contains("voxels")) {
      if (!jb["voxels"].is_array() || jb["voxels"].size() != rows.size()) {
        return Bad(f + ".voxels", "expected one id per row of logits");
      }
      for (const json& v : jb["voxels"]) {
        if (!v.is_number_integer() && !v.is_string()) {
          return Bad(f + ".voxels", "ids must be integers or strings");
        }
        ib.voxel_ids.push_back(v);
      }
    }
    boxes.push_back(std::move(ib));
  }
  if (nc < 2) nc = 18;

  std::map<std::string, AuditRecord> bank;
  std::vector<AuditRecord> all_audits;
  if (in.contains("audits")) {
    if (!in["audits"].is_array()) return Bad("audits", "expected a list of audit records");
    for (size_t a = 0; a < in["audits"].size(); ++a) {
      StatusOr<AuditRecord> r = AuditRecordFromJson(in["audits"][a]);
      if (!r.ok()) return r.status().WithContext("audits[" + std::to_string(a) + "]");
      all_audits.push_back(*r);
      bank[std::string(InstanceKeyOfKey(r->key()))] = std::move(r).value();
    }
  }
  AuditLookup lookup = [&bank](const std::string& k) -> const AuditRecord* {
    auto it = bank.find(k);
    return it == bank.end() ? nullptr : &it->second;
  };
  DatasetConfusionPrior dataset = BuildDatasetConfusionPrior(all_audits, o);

  // Targets, sampling and the loss boxes: as ComputeVisaFrame does.
  const uint64_t frame_seed = FrameSeed(frame, o);
  std::vector<LossBox> loss_boxes;
  std::vector<int> loss_to_input;
  std::vector<std::vector<int>> kept_rows;
  std::vector<std::vector<double>> gathered;
  json box_reports = json::array();
  std::vector<LossReasons> why(boxes.size());
  for (size_t b = 0; b < boxes.size(); ++b) {
    const InputBox& ib = boxes[b];
    frame.boxes.push_back(ib.box);
    const std::string key = AuditKeyOf(frame, ib.box);
    const uint64_t box_seed = BoxSeed(frame_seed, key);
    std::optional<CanonicalAudit> audit;
    SkipReason match = SkipReason::kNoAudit;
    if (o.prior == Prior::kVlmAudits) {
      if (const AuditRecord* r = MatchAudit(frame, ib.box, lookup, o, &match)) audit = r->audit;
    } else {
      audit = PriorAudit(o.prior, ib.box.cls, o, &dataset, MixSeed(box_seed, kPriorStream));
    }
    json rep = {{"box_index", ib.box.box_index},
                {"audit_key", key},
                {"audited", audit.has_value()},
                {"rows_given", ib.rows}};
    box_reports.push_back(rep);
    why[b] = ReasonsForAll(match, o);
    if (!audit) continue;
    BoxTarget t = TargetFromAudit(ib.box.cls, *audit, o);
    why[b] = t.why;
    if (!t.tax && !t.attr && !t.graph) continue;
    if (ib.rows < o.min_voxels || ib.rows == 0) {
      for (SkipReason& w : why[b]) {
        if (w == SkipReason::kUsed) w = SkipReason::kFewVoxels;
      }
      continue;
    }
    int n_inst = 0, n_graph = 0;
    std::vector<int> rows =
        SampleRows(ib.rows, o, MixSeed(box_seed, kVoxelStream), &n_inst, &n_graph);
    std::vector<double> z(static_cast<size_t>(n_inst) * nc);
    for (int v = 0; v < n_inst; ++v) {
      std::copy_n(ib.logits.begin() + static_cast<size_t>(rows[v]) * nc, nc,
                  z.begin() + static_cast<size_t>(v) * nc);
    }
    LossBox lb;
    lb.target = t;
    lb.n_inst = n_inst;
    lb.n_graph = n_graph;
    lb.priority = MixSeed(box_seed, kPriorityStream);
    loss_boxes.push_back(lb);
    gathered.push_back(std::move(z));
    kept_rows.push_back(std::move(rows));
    loss_to_input.push_back(static_cast<int>(b));
  }
  for (size_t i = 0; i < loss_boxes.size(); ++i) loss_boxes[i].logits = gathered[i].data();
  StatusOr<LossOutput> res = ComputeVisaLosses(loss_boxes, nc, o, frame_seed);
  if (!res.ok()) return res.status();
  const LossOutput& L = *res;

  json gradient = json::array();
  std::map<std::string, std::pair<json, std::vector<double>>> by_voxel;  // merged by voxel id
  for (size_t i = 0; i < loss_boxes.size(); ++i) {
    const int b = loss_to_input[i];
    const BoxLossInfo& info = L.boxes[i];
    json& rep = box_reports[b];
    rep["n_inst"] = loss_boxes[i].n_inst;
    rep["n_graph"] = loss_boxes[i].n_graph;
    rep["in_tax"] = info.in_tax;
    rep["in_attr"] = info.in_attr;
    rep["in_graph"] = info.in_graph;
    rep["tax_term"] = Num(info.tax_term);
    rep["attr_term"] = Num(info.attr_term);
    rep["u_hat"] = info.u_hat;
    rep["tax_weight"] = loss_boxes[i].target.w_tax;
    MarkCapped(info, &why[b]);
    if (L.grads[i].empty()) continue;
    json rows = json::array(), grads = json::array();
    for (int v = 0; v < loss_boxes[i].n_inst; ++v) {
      const int row = kept_rows[i][v];
      std::vector<double> g(L.grads[i].begin() + static_cast<size_t>(v) * nc,
                            L.grads[i].begin() + static_cast<size_t>(v + 1) * nc);
      rows.push_back(row);
      if (!boxes[b].voxel_ids.empty()) {
        const json& id = boxes[b].voxel_ids[row];
        auto& slot = by_voxel[id.dump()];
        if (slot.second.empty()) {
          slot = {id, g};
        } else {
          for (int c = 0; c < nc; ++c) slot.second[c] += g[c];
        }
      }
      grads.push_back(std::move(g));
    }
    gradient.push_back({{"box_index", boxes[b].box.box_index}, {"rows", rows}, {"grad", grads}});
  }
  BoxUsage usage;
  for (size_t b = 0; b < boxes.size(); ++b) {
    box_reports[b]["not_used"] = NotUsed(why[b]);
    usage.AddBox(why[b], /*outside_grid=*/false);
  }
  json usage_json = {{"boxes", usage.boxes}, {"used", usage.used}, {"not_used", json::object()}};
  for (int r = 0; r < kNumSkipReasons; ++r) {
    if (usage.unused[r] > 0) {
      usage_json["not_used"][std::string(SkipReasonName(static_cast<SkipReason>(r)))] =
          usage.unused[r];
    }
  }
  json warnings = json::array();
  if (std::string w = usage.ZeroLossWarning(""); !w.empty()) warnings.push_back(w);
  json edges = json::array();
  for (const GraphEdge& e : L.edges) {
    edges.push_back({{"i", boxes[loss_to_input[e.i]].box.box_index},
                     {"j", boxes[loss_to_input[e.j]].box.box_index},
                     {"positive", e.positive},
                     {"jaccard", e.jaccard},
                     {"weight", e.weight},
                     {"rho", e.rho}});
  }
  json out = {
      {"losses", {{"tax", L.tax}, {"attr", L.attr}, {"graph", L.graph}, {"total", L.total}}},
      {"counts",
       {{"tax_boxes", L.tax_boxes},
        {"attr_boxes", L.attr_boxes},
        {"graph_nodes", L.graph_nodes},
        {"positive_edges", L.positive_edges},
        {"negative_edges", L.negative_edges},
        {"candidate_edges", L.candidate_edges},
        {"edge_weight", L.edge_weight}}},
      {"num_classes", nc},
      {"boxes", box_reports},
      {"usage", usage_json},
      {"warnings", warnings},
      {"edges", edges},
      {"gradient", gradient},
      {"options", VisaOptionsToJson(o)},
  };
  if (!by_voxel.empty()) {
    json merged = json::array();
    for (auto& [k, v] : by_voxel) merged.push_back({{"voxel", v.first}, {"grad", v.second}});
    out["voxel_gradient"] = merged;
  }
  return out;
}

}  // namespace visa::trainer
