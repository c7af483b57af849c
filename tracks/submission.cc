// The format's lists and WriteSubmission (the reader is submission_reader.cc).
#include "tracks/submission.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace visa::tracks {
namespace {

constexpr std::string_view kAttributeNames[kNumAttributeNames] = {
    "pedestrian.moving",   "pedestrian.sitting_lying_down",
    "pedestrian.standing", "cycle.with_rider",
    "cycle.without_rider", "vehicle.moving",
    "vehicle.parked",      "vehicle.stopped"};

void AppendNumber(std::string* out, double v) {
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  out->append(buf, ec == std::errc() ? end : buf);
}

template <size_t N>
void AppendArray(std::string* out, const char* key, const std::array<double, N>& a) {
  *out += ",\"";
  *out += key;
  *out += "\":[";
  for (size_t i = 0; i < N; ++i) {
    if (i) *out += ',';
    AppendNumber(out, a[i]);
  }
  *out += ']';
}

std::string Quoted(const std::string& s) {
  return nlohmann::json(s).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void AppendBox(std::string* out, const Submission& s, const std::string& token,
               const SubmissionBox& b) {
  const bool tracking = s.kind == SubmissionKind::kTracking;
  *out += "{\"sample_token\":\"" + token + "\"";
  AppendArray(out, "translation", b.translation);
  AppendArray(out, "size", b.size);
  AppendArray(out, "rotation", b.rotation);
  AppendArray(out, "velocity", b.velocity);
  const std::string name(ObjectClassName(b.object_class));
  if (tracking) {
    *out += ",\"tracking_id\":" + Quoted(b.track >= 0 ? s.track_ids[b.track] : "");
    *out += ",\"tracking_name\":\"" + name + "\",\"tracking_score\":";
    AppendNumber(out, b.score);
  } else {
    *out += ",\"detection_name\":\"" + name + "\",\"detection_score\":";
    AppendNumber(out, b.score);
    *out += ",\"attribute_name\":\"";
    if (b.attribute >= 0) *out += AttributeName(b.attribute);
    *out += '"';
  }
  *out += '}';
}

// One section: every sample of `s` (results) or those with a box of it (extra). With `o`, the
// text is written there sample by sample, so that a large file is never held whole.
void AppendSection(std::string* out, const Submission& s, const nuscenes::Dataset& ds, bool extra,
                   std::ostream* o) {
  const bool tracking = s.kind == SubmissionKind::kTracking;
  auto in_section = [&](const SubmissionBox& b) {
    return !tracking || IsTrackingClass(b.object_class) != extra;
  };
  *out += extra ? ",\n\"visa_extra_results\":{" : ",\n\"results\":{";
  bool first_sample = true;
  for (const SampleBoxes& sb : s.samples) {
    const bool any = std::any_of(sb.boxes.begin(), sb.boxes.end(), in_section);
    if (extra && !any) continue;
    const std::string token = ds.sample(sb.sample).token.Hex();
    *out += first_sample ? "\n\"" : ",\n\"";
    first_sample = false;
    *out += token + "\":[";
    bool first_box = true;
    for (const SubmissionBox& b : sb.boxes) {
      if (!in_section(b)) continue;
      *out += first_box ? "\n" : ",\n";
      first_box = false;
      AppendBox(out, s, token, b);
    }
    *out += any ? "\n]" : "]";
    if (o) {
      *o << *out;
      out->clear();
    }
  }
  *out += first_sample ? "}" : "\n}";
}

}  // namespace

std::string_view AttributeName(int index) { return kAttributeNames[index]; }

std::optional<int> AttributeIndexOfName(std::string_view name) {
  for (int i = 0; i < kNumAttributeNames; ++i) {
    if (kAttributeNames[i] == name) return i;
  }
  return std::nullopt;
}

bool IsTrackingClass(ObjectClass c) {
  switch (c) {
    case ObjectClass::kBicycle:
    case ObjectClass::kBus:
    case ObjectClass::kCar:
    case ObjectClass::kMotorcycle:
    case ObjectClass::kPedestrian:
    case ObjectClass::kTrailer:
    case ObjectClass::kTruck:
      return true;
    default:
      return false;
  }
}

int64_t Submission::BoxCount() const {
  int64_t n = 0;
  for (const SampleBoxes& s : samples) n += static_cast<int64_t>(s.boxes.size());
  return n;
}

namespace {

void AppendSubmission(std::string* text, const Submission& s, const nuscenes::Dataset& ds,
                      std::ostream* o) {
  std::string& out = *text;
  out += "{\"meta\":{";
  for (size_t i = 0; i < s.meta.size(); ++i) {
    if (i) out += ',';
    out += Quoted(s.meta[i].key) + ":" + s.meta[i].json;
  }
  out += '}';
  AppendSection(&out, s, ds, /*extra=*/false, o);
  if (s.kind == SubmissionKind::kTracking) AppendSection(&out, s, ds, /*extra=*/true, o);
  out += "}\n";
  if (o) *o << out;
}

}  // namespace

std::string SubmissionText(const Submission& s, const nuscenes::Dataset& ds) {
  std::string out;
  AppendSubmission(&out, s, ds, nullptr);
  return out;
}

Status WriteSubmission(const Submission& s, const nuscenes::Dataset& ds, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
    if (!o) return Status::Internal("cannot write " + tmp);
    std::string text;
    AppendSubmission(&text, s, ds, &o);
    if (!o.flush()) return Status::Internal("cannot write " + tmp + " (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Status::Internal("cannot rename " + tmp + " to " + path + ": " + ec.message());
  return Status::Ok();
}

}  // namespace visa::tracks
