#include "trainer/eval_json.h"

#include <cmath>

namespace visa::trainer {
namespace {

nlohmann::json NullIfNan(double v) {
  return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v);
}

}  // namespace

nlohmann::json MetricSetToJson(const MetricSet& s, const EvalSpec& spec) {
  nlohmann::json classes = nlohmann::json::object();
  for (int c : spec.miou_classes)
    classes[std::string(OccupancyClassName(c))] = NullIfNan(s.class_iou[c]);
  return {{"iou", NullIfNan(s.iou)},
          {"miou", NullIfNan(s.miou)},
          {"object_miou", NullIfNan(s.object_miou)},
          {"rare_miou", NullIfNan(s.rare_miou)},
          {"class_iou", classes},
          {"voxels", s.voxels}};
}

nlohmann::json EvalSpecToJson(const EvalSpec& spec) {
  return {{"classes", spec.miou_classes},
          {"mask", EvalMaskName(spec.mask)},
          {"ignore_gt_noise", spec.ignore_gt_noise},
          {"ignore_label0", spec.ignore_label0},
          {"zero_is_empty", spec.zero_is_empty},
          {"geometry", GeometryName(spec.geometry)},
          {"absent", AbsentClassName(spec.absent)}};
}

nlohmann::json MetricsToJson(const OccupancyMetrics& m, const std::string& method,
                             const std::string& run) {
  return {{"method", method},
          {"run", run},
          {"protocol", ProtocolName(m.spec.protocol)},
          {"spec", EvalSpecToJson(m.spec)},
          {"frames", m.frames},
          {"all", MetricSetToJson(m.all, m.spec)},
          {"near_20m", MetricSetToJson(m.near, m.spec)}};
}

nlohmann::json HorizonToJson(const HorizonMetrics& h) {
  const bool none = h.metrics.frames == 0;
  return {{"horizon", h.horizon},
          {"seconds", 0.5 * h.horizon},
          {"frames", h.metrics.frames},
          {"skipped_end_of_scene", h.skipped_end},
          {"skipped_no_label", h.skipped_no_label},
          {"skipped_no_prediction", h.skipped_no_prediction},
          {"all", none ? nlohmann::json(nullptr) : MetricSetToJson(h.metrics.all, h.metrics.spec)},
          {"near_20m",
           none ? nlohmann::json(nullptr) : MetricSetToJson(h.metrics.near, h.metrics.spec)}};
}

nlohmann::json ForecastSummaryToJson(const ForecastSummary& s) {
  return {{"horizons", {2, 4, 6}},
          {"seconds", {1.0, 2.0, 3.0}},
          {"iou", NullIfNan(s.iou)},
          {"miou", NullIfNan(s.miou)},
          {"object_miou", NullIfNan(s.object_miou)},
          {"rare_miou", NullIfNan(s.rare_miou)}};
}

nlohmann::json FrameEvalToJson(const OccupancyMetrics& m,
                               const std::vector<HorizonMetrics>& rollout, bool with_rollout,
                               const std::string& method, const std::string& run) {
  nlohmann::json j = MetricsToJson(m, method, run);
  if (with_rollout) {
    j["rollout"] = nlohmann::json::array();
    for (const HorizonMetrics& h : rollout) j["rollout"].push_back(HorizonToJson(h));
  }
  return j;
}

nlohmann::json ForecastEvalToJson(const std::vector<HorizonMetrics>& horizons,
                                  const std::optional<ForecastSummary>& summary,
                                  const std::string& method, const std::string& run) {
  const OccupancyMetrics& first = horizons.front().metrics;
  nlohmann::json j = MetricsToJson(first, method, run);
  j["frames"] = first.frames;
  j["all"] = nullptr;
  j["near_20m"] = nullptr;
  j["forecast"] = nlohmann::json::array();
  for (const HorizonMetrics& h : horizons) j["forecast"].push_back(HorizonToJson(h));
  if (summary) j["forecast_summary"] = ForecastSummaryToJson(*summary);
  return j;
}

}  // namespace visa::trainer
