#include "trainer/visa_options_json.h"

#include <cmath>
#include <functional>
#include <map>
#include <string>

#include "core/checked_number.h"
#include "core/suggest.h"

namespace visa::trainer {
namespace {

using nlohmann::json;

Status Bad(const std::string& key, const std::string& why) {
  return Status::InvalidArgument("options." + key + ": " + why);
}

using Setter = std::function<Status(const std::string& key, const json& v, VisaOptions* o)>;

Setter Bool(bool VisaOptions::*f) {
  return [f](const std::string& k, const json& v, VisaOptions* o) {
    if (!v.is_boolean()) return Bad(k, "expected true or false");
    o->*f = v.get<bool>();
    return Status::Ok();
  };
}

Setter Number(double VisaOptions::*f, double lo, double hi) {
  return [f, lo, hi](const std::string& k, const json& v, VisaOptions* o) {
    if (!v.is_number()) return Bad(k, "expected a number");
    double x = v.get<double>();
    if (!(x >= lo && x <= hi)) {  // numbers as JSON writes them: -1.0, not -1.000000
      return Bad(k,
                 json(x).dump() + " is outside [" + json(lo).dump() + ", " + json(hi).dump() + "]");
    }
    o->*f = x;
    return Status::Ok();
  };
}

Setter Int(int VisaOptions::*f, int lo, int hi) {
  return [f, lo, hi](const std::string& k, const json& v, VisaOptions* o) {
    if (!v.is_number_integer()) return Bad(k, "expected an integer");
    std::optional<int64_t> big = Int64OfJson(v);  // an unsigned above INT64_MAX would wrap
    if (!big) return Bad(k, OutsideRangeText(v.dump(), lo, hi));
    int64_t x = *big;
    if (x < lo || x > hi) return Bad(k, OutsideRangeText(std::to_string(x), lo, hi));
    o->*f = static_cast<int>(x);
    return Status::Ok();
  };
}

const std::map<std::string, Setter>& Setters() {
  static const auto* kSetters = new std::map<std::string, Setter>{
      {"use_tax", Bool(&VisaOptions::use_tax)},
      {"use_attr", Bool(&VisaOptions::use_attr)},
      {"use_graph", Bool(&VisaOptions::use_graph)},
      {"lambda_tax", Number(&VisaOptions::lambda_tax, 0, 1e6)},
      {"lambda_attr", Number(&VisaOptions::lambda_attr, 0, 1e6)},
      {"lambda_graph", Number(&VisaOptions::lambda_graph, 0, 1e6)},
      {"alpha", Number(&VisaOptions::alpha, 0, 1)},
      {"q_weight_floor", Number(&VisaOptions::q_weight_floor, 0, 1)},
      {"tau_q", Number(&VisaOptions::tau_q, 0, 1)},
      {"tau_r", Number(&VisaOptions::tau_r, 0, 1)},
      {"reliability_filtering", Bool(&VisaOptions::reliability_filtering)},
      {"reliability_weighting", Bool(&VisaOptions::reliability_weighting)},
      {"jaccard_pos", Number(&VisaOptions::jaccard_pos, 0, 1)},
      {"jaccard_neg", Number(&VisaOptions::jaccard_neg, 0, 1)},
      {"margin", Number(&VisaOptions::margin, -1, 1)},
      {"max_graph_pairs", Int(&VisaOptions::max_graph_pairs, 0, 1 << 20)},
      {"box_scale", Number(&VisaOptions::box_scale, 0.01, 100)},
      {"min_voxels", Int(&VisaOptions::min_voxels, 1, 1 << 24)},
      {"max_instance_boxes", Int(&VisaOptions::max_instance_boxes, 0, 1 << 20)},
      {"max_graph_boxes", Int(&VisaOptions::max_graph_boxes, 0, 1 << 20)},
      {"max_instance_voxels", Int(&VisaOptions::max_instance_voxels, 1, 1 << 24)},
      {"max_graph_voxels", Int(&VisaOptions::max_graph_voxels, 1, 1 << 24)},
      {"track_broadcast", Bool(&VisaOptions::track_broadcast)},
      {"jitter_boxes", Bool(&VisaOptions::jitter_boxes)},
      {"jitter_translation_m", Number(&VisaOptions::jitter_translation_m, 0, 100)},
      {"jitter_yaw_rad", Number(&VisaOptions::jitter_yaw_rad, 0, 10)},
      {"jitter_scale", Number(&VisaOptions::jitter_scale, 0, 10)},
      {"neighbour_mass", Number(&VisaOptions::neighbour_mass, 0, 1)},
      {"label_filter",
       [](const std::string& k, const json& v, VisaOptions* o) {
         auto f = v.is_string() ? LabelFilterFromName(v.get<std::string>()) : std::nullopt;
         if (!f) return Bad(k, "expected \"same_class\", \"occupied\" or \"none\"");
         o->label_filter = *f;
         return Status::Ok();
       }},
      {"prior",
       [](const std::string& k, const json& v, VisaOptions* o) {
         auto p = v.is_string() ? PriorFromName(v.get<std::string>()) : std::nullopt;
         if (!p) {
           return Bad(k,
                      "expected \"vlm_audits\", \"hand_crafted_neighbours\", "
                      "\"gt_class_attributes\", \"dataset_confusion\" or \"random_confusion\"");
         }
         o->prior = *p;
         return Status::Ok();
       }},
      {"attribute_projection",
       [](const std::string& k, const json& v, VisaOptions* o) {
         auto p = v.is_string() ? AttributeProjectionFromName(v.get<std::string>()) : std::nullopt;
         if (!p) return Bad(k, "expected \"normalized\" or \"raw\"");
         o->attribute_projection = *p;
         return Status::Ok();
       }},
      {"seed",
       [](const std::string& k, const json& v, VisaOptions* o) {
         // Any 64-bit seed; a negative one is refused (a cast would give another seed).
         if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<int64_t>() < 0)) {
           return Bad(k, "expected a non-negative integer");
         }
         o->seed =
             v.is_number_unsigned() ? v.get<uint64_t>() : static_cast<uint64_t>(v.get<int64_t>());
         return Status::Ok();
       }},
      {"object_channels",
       [](const std::string& k, const json& v, VisaOptions* o) {
         if (!v.is_array() || v.size() != kNumObjectClasses) {
           return Bad(k, "expected 10 channel indices (barrier ... truck)");
         }
         for (int c = 0; c < kNumObjectClasses; ++c) {
           std::optional<int64_t> ch = Int64OfJson(v[c]);
           if (!ch || *ch < 0 || *ch > 4096) {
             return Bad(k, "entry " + std::to_string(c) + " is not a channel index (0..4096)");
           }
           o->object_channels[c] = static_cast<int>(*ch);
         }
         return Status::Ok();
       }},
      {"attribute_matrix",
       [](const std::string& k, const json& v, VisaOptions* o) {
         if (!v.is_object()) return Bad(k, "expected {class: [attribute keys]} for all 10 classes");
         AttributeMatrix m;
         for (int c = 0; c < kNumObjectClasses; ++c) {
           std::string name(ObjectClassName(ObjectClassAt(c)));
           auto it = v.find(name);
           if (it == v.end() || !it->is_array()) return Bad(k + "." + name, "missing list");
           for (const json& a : *it) {
             auto attr = a.is_string() ? AttributeFromKey(a.get<std::string>()) : std::nullopt;
             if (!attr) return Bad(k + "." + name, "unknown attribute " + a.dump());
             m.Set(ObjectClassAt(c), *attr, true);
           }
         }
         if (v.size() != kNumObjectClasses) return Bad(k, "unknown class name in the matrix");
         o->matrix = m;
         return Status::Ok();
       }},
  };
  return *kSetters;
}

}  // namespace

StatusOr<VisaOptions> VisaOptionsFromJson(const json& j, const VisaOptions& defaults) {
  VisaOptions o = defaults;
  if (j.is_null()) return o;
  if (!j.is_object()) return Status::InvalidArgument("options: expected an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    auto s = Setters().find(it.key());
    if (s == Setters().end()) {
      std::vector<std::string> names;
      for (const auto& [name, setter] : Setters()) names.push_back(name);
      return Bad(it.key(), "unknown option" + DidYouMean(it.key(), names));
    }
    VISA_RETURN_IF_ERROR(s->second(it.key(), it.value(), &o));
  }
  return o;
}

json VisaOptionsToJson(const VisaOptions& o) {
  json m = json::object();
  for (int c = 0; c < kNumObjectClasses; ++c) {
    json row = json::array();
    for (int a = 0; a < kNumAttributes; ++a) {
      if (o.matrix.Has(ObjectClassAt(c), AttributeAt(a)))
        row.push_back(AttributeKey(AttributeAt(a)));
    }
    m[std::string(ObjectClassName(ObjectClassAt(c)))] = row;
  }
  return json{
      {"use_tax", o.use_tax},
      {"use_attr", o.use_attr},
      {"use_graph", o.use_graph},
      {"lambda_tax", o.lambda_tax},
      {"lambda_attr", o.lambda_attr},
      {"lambda_graph", o.lambda_graph},
      {"alpha", o.alpha},
      {"q_weight_floor", o.q_weight_floor},
      {"tau_q", o.tau_q},
      {"tau_r", o.tau_r},
      {"reliability_filtering", o.reliability_filtering},
      {"reliability_weighting", o.reliability_weighting},
      {"jaccard_pos", o.jaccard_pos},
      {"jaccard_neg", o.jaccard_neg},
      {"margin", o.margin},
      {"max_graph_pairs", o.max_graph_pairs},
      {"box_scale", o.box_scale},
      {"min_voxels", o.min_voxels},
      {"max_instance_boxes", o.max_instance_boxes},
      {"max_graph_boxes", o.max_graph_boxes},
      {"max_instance_voxels", o.max_instance_voxels},
      {"max_graph_voxels", o.max_graph_voxels},
      {"label_filter", LabelFilterName(o.label_filter)},
      {"track_broadcast", o.track_broadcast},
      {"jitter_boxes", o.jitter_boxes},
      {"jitter_translation_m", o.jitter_translation_m},
      {"jitter_yaw_rad", o.jitter_yaw_rad},
      {"jitter_scale", o.jitter_scale},
      {"prior", PriorName(o.prior)},
      {"neighbour_mass", o.neighbour_mass},
      {"attribute_projection", AttributeProjectionName(o.attribute_projection)},
      {"seed", o.seed},
      {"object_channels", o.object_channels},
      {"attribute_matrix", m},
  };
}

}  // namespace visa::trainer
