// ReadSubmission: nlohmann's SAX parser over a LineCountingBuf, and a handler that knows the
// format's shape, so it keeps only the boxes and refuses anything else as soon as it is seen.
#include <algorithm>
#include <cmath>
#include <istream>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "core/suggest.h"
#include "tracks/line_counting_buf.h"
#include "tracks/submission.h"

namespace visa::tracks {
namespace {

constexpr int kMaxSkipDepth = 32;  // nesting of a value under a key the format does not have

enum class Ctx : uint8_t { kTop, kMeta, kResults, kBoxes, kBox, kVector, kSkip };
enum class Section : uint8_t { kResults, kExtra };

// The fields of a box, as bits of SeenFields.
enum Field : uint16_t {
  kSampleToken = 1 << 0,
  kTranslation = 1 << 1,
  kSize = 1 << 2,
  kRotation = 1 << 3,
  kVelocity = 1 << 4,
  kName = 1 << 5,
  kScore = 1 << 6,
  kAttribute = 1 << 7,
  kTrackingId = 1 << 8,
};

std::string Shown(std::string_view text) {
  std::string s(text.substr(0, 48));
  if (text.size() > 48) s += "...";
  return "'" + s + "'";
}

std::vector<std::string> ClassNames(bool tracking_only) {
  std::vector<std::string> names;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (!tracking_only || IsTrackingClass(ObjectClassAt(i))) {
      names.emplace_back(ObjectClassName(ObjectClassAt(i)));
    }
  }
  return names;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

class Handler {
 public:
  using json = nlohmann::json;

  Handler(const std::string& path, SubmissionKind kind, const nuscenes::Dataset& ds,
          LineCountingBuf* buf)
      : path_(path), kind_(kind), ds_(ds), buf_(buf) {
    out_.kind = kind;
  }

  // SAX interface.
  bool null() { return Scalar(ScalarType::kNull, 0, nullptr, "null"); }
  bool boolean(bool v) { return Scalar(ScalarType::kBool, 0, nullptr, v ? "true" : "false"); }
  bool number_integer(json::number_integer_t v) {
    return Scalar(ScalarType::kNumber, static_cast<double>(v), nullptr, std::to_string(v));
  }
  bool number_unsigned(json::number_unsigned_t v) {
    return Scalar(ScalarType::kNumber, static_cast<double>(v), nullptr, std::to_string(v));
  }
  bool number_float(json::number_float_t v, const std::string& text) {
    return Scalar(ScalarType::kNumber, v, nullptr, text);
  }
  bool string(std::string& v) { return Scalar(ScalarType::kString, 0, &v, ""); }
  bool binary(json::binary_t&) { return Fail("binary values are not JSON"); }
  bool start_object(size_t) { return Start(/*object=*/true); }
  bool start_array(size_t) { return Start(/*object=*/false); }
  bool end_object() { return End(); }
  bool end_array() { return End(); }
  bool key(std::string& k);
  bool parse_error(size_t, const std::string&, const nlohmann::detail::exception& ex) {
    if (error_.ok()) {
      if (buf_->gap_exceeded()) {
        error_ = Status::InvalidArgument(Where() + "a JSON token or gap longer than " +
                                         std::to_string(kMaxTokenBytes) +
                                         " bytes; a submission has no such value");
      } else {
        // "[json.exception.parse_error.101] parse error at line 3, column 5: ..." without its
        // bracket; a message without a line ("number overflow parsing '1e999'") gets ours.
        std::string what = ex.what();
        if (what.rfind("[json.exception.", 0) == 0 && what.find("] ") != std::string::npos) {
          what = what.substr(what.find("] ") + 2);
        }
        error_ = Status::InvalidArgument(
            (what.find(" at line ") == std::string::npos ? Where() : path_ + ": ") +
            "not valid JSON: " + what);
      }
    }
    return false;
  }

  StatusOr<Submission> Finish();

 private:
  enum class ScalarType : uint8_t { kNull, kBool, kNumber, kString };

  std::string Where() { return path_ + ":" + std::to_string(buf_->Line()) + ": "; }
  bool Fail(const std::string& what) {
    if (error_.ok()) error_ = Status::InvalidArgument(Where() + what);
    return false;
  }
  bool FailAt(int64_t line, const std::string& what) {
    if (error_.ok()) {
      error_ = Status::InvalidArgument(path_ + ":" + std::to_string(line) + ": " + what);
    }
    return false;
  }
  std::string SectionName() const {
    return section_ == Section::kResults ? "results" : "visa_extra_results";
  }
  std::string BoxPlace() const {
    return SectionName() + "[" + Shown(sample_text_) + "][" + std::to_string(box_in_sample_) + "]";
  }
  std::string FieldPlace() const { return BoxPlace() + "." + field_; }

  bool Scalar(ScalarType type, double number, std::string* text, const std::string& json_text);
  bool Start(bool object);
  bool End();
  bool StartSample(const std::string& token_text);
  bool BoxField(ScalarType type, double number, std::string* text);
  bool FinishBox();

  const std::string& path_;
  const SubmissionKind kind_;
  const nuscenes::Dataset& ds_;
  LineCountingBuf* buf_;
  Status error_;
  Submission out_;

  std::vector<Ctx> stack_;
  int skip_depth_ = 0;
  std::string top_key_;  // the key whose value comes next, at the top level
  bool seen_meta_ = false, seen_results_ = false, seen_extra_ = false;
  Section section_ = Section::kResults;
  std::unordered_map<int, int> position_of_sample_;  // dataset sample -> out_.samples index
  std::vector<uint8_t> in_section_;                  // per out_.samples: bit 1 results, 2 extra
  std::unordered_map<std::string, int32_t> track_index_;

  std::string sample_text_;
  int position_ = -1;  // out_.samples index of the sample being read
  int box_in_sample_ = -1;
  int64_t box_line_ = 0;
  SubmissionBox box_;
  uint16_t seen_ = 0;
  std::string field_;
  double* vector_ = nullptr;
  int vector_size_ = 0, vector_count_ = 0;
  uint16_t vector_field_ = 0;
};

bool Handler::key(std::string& k) {
  buf_->Mark();
  switch (stack_.back()) {
    case Ctx::kTop:
      top_key_ = k;
      return true;
    case Ctx::kMeta:
      if (out_.meta.size() >= kMaxMetaEntries) {
        return Fail("meta: more than " + std::to_string(kMaxMetaEntries) + " entries");
      }
      for (const MetaEntry& e : out_.meta) {
        if (e.key == k) return Fail("meta: key " + Shown(k) + " twice");
      }
      out_.meta.push_back({k, ""});
      return true;
    case Ctx::kResults:
      return StartSample(k);
    case Ctx::kBox:
      field_ = k;
      return true;
    case Ctx::kSkip:
      return true;
    default:
      return Fail("unexpected key " + Shown(k));
  }
}

bool Handler::StartSample(const std::string& token_text) {
  sample_text_ = token_text;
  StatusOr<nuscenes::Token> token = nuscenes::ParseToken(token_text);
  if (!token.ok() || token->empty()) {
    return Fail(SectionName() + ": key " + Shown(token_text) +
                " is not a sample token (32 hexadecimal digits)");
  }
  const int sample = ds_.FindSample(*token);
  if (sample < 0) {
    return Fail(SectionName() + ": sample token " + Shown(token_text) +
                " is not in the sample table of " + ds_.dataroot() + "/" + ds_.version() +
                " (a file of another version or split? --version and --split name the tables)");
  }
  auto [it, inserted] = position_of_sample_.emplace(sample, static_cast<int>(out_.samples.size()));
  if (inserted) {
    out_.samples.push_back({sample, {}});
    in_section_.push_back(0);
  }
  position_ = it->second;
  const uint8_t bit = section_ == Section::kResults ? 1 : 2;
  if (in_section_[position_] & bit) {
    return Fail(SectionName() + ": sample " + Shown(token_text) + " twice");
  }
  in_section_[position_] |= bit;
  box_in_sample_ = -1;
  return true;
}

bool Handler::Start(bool object) {
  buf_->Mark();
  if (stack_.empty()) {
    if (!object)
      return Fail("the file is a JSON array; a submission is an object with meta and results");
    stack_.push_back(Ctx::kTop);
    return true;
  }
  switch (stack_.back()) {
    case Ctx::kTop: {
      const bool known_section = top_key_ == "results" || (top_key_ == "visa_extra_results" &&
                                                           kind_ == SubmissionKind::kTracking);
      if (top_key_ == "meta") {
        if (!object) return Fail("meta must be an object");
        if (seen_meta_) return Fail("meta twice");
        seen_meta_ = true;
        stack_.push_back(Ctx::kMeta);
      } else if (known_section) {
        if (!object) return Fail(top_key_ + " must be an object of sample token -> boxes");
        bool& seen = top_key_ == "results" ? seen_results_ : seen_extra_;
        if (seen) return Fail(top_key_ + " twice");
        seen = true;
        section_ = top_key_ == "results" ? Section::kResults : Section::kExtra;
        stack_.push_back(Ctx::kResults);
      } else {
        stack_.push_back(Ctx::kSkip);
        skip_depth_ = 1;
      }
      return true;
    }
    case Ctx::kMeta:
      return Fail("meta." + out_.meta.back().key +
                  " must be a scalar (true, false, null, a number or a string)");
    case Ctx::kResults:
      if (object)
        return Fail(SectionName() + "[" + Shown(sample_text_) + "] must be an array of boxes");
      stack_.push_back(Ctx::kBoxes);
      return true;
    case Ctx::kBoxes:
      if (!object) return Fail(BoxPlace() + " must be a box object, not an array");
      if (++box_in_sample_ >= kMaxBoxesPerSample) {
        return Fail(SectionName() + "[" + Shown(sample_text_) + "]: more than " +
                    std::to_string(kMaxBoxesPerSample) +
                    " boxes (the devkit's max_boxes_per_sample)");
      }
      box_ = SubmissionBox();
      seen_ = 0;
      box_line_ = buf_->Line();
      stack_.push_back(Ctx::kBox);
      return true;
    case Ctx::kBox: {
      struct Vec {
        const char* name;
        uint16_t bit;
        int size;
        double* data;
      };
      const Vec vecs[] = {{"translation", kTranslation, 3, box_.translation.data()},
                          {"size", kSize, 3, box_.size.data()},
                          {"rotation", kRotation, 4, box_.rotation.data()},
                          {"velocity", kVelocity, 2, box_.velocity.data()}};
      for (const Vec& v : vecs) {
        if (field_ != v.name) continue;
        if (object) {
          return Fail(FieldPlace() + " must be an array of " + std::to_string(v.size) + " numbers");
        }
        if (seen_ & v.bit) return Fail(FieldPlace() + " twice");
        seen_ |= v.bit;
        vector_ = v.data;
        vector_size_ = v.size;
        vector_count_ = 0;
        vector_field_ = v.bit;
        stack_.push_back(Ctx::kVector);
        return true;
      }
      static const char* const kScalarFields[] = {
          "sample_token", "detection_name", "detection_score", "attribute_name",
          "tracking_id",  "tracking_name",  "tracking_score"};
      for (const char* f : kScalarFields) {
        if (field_ == f)
          return Fail(FieldPlace() + " must be a string or a number, not " +
                      (object ? "an object" : "an array"));
      }
      stack_.push_back(Ctx::kSkip);  // a field the format does not use (ego_translation, ...)
      skip_depth_ = 1;
      return true;
    }
    case Ctx::kVector:
      return Fail(FieldPlace() + " must hold numbers only");
    case Ctx::kSkip:
      if (++skip_depth_ > kMaxSkipDepth) {
        return Fail("a value nested deeper than " + std::to_string(kMaxSkipDepth) + " levels");
      }
      return true;
  }
  return Fail("unexpected value");
}

bool Handler::End() {
  buf_->Mark();
  switch (stack_.back()) {
    case Ctx::kSkip:
      if (--skip_depth_ == 0) stack_.pop_back();
      return true;
    case Ctx::kVector:
      if (vector_count_ != vector_size_) {
        return Fail(FieldPlace() + " has " + std::to_string(vector_count_) +
                    " elements; it needs " + std::to_string(vector_size_));
      }
      stack_.pop_back();
      return true;
    case Ctx::kBox:
      stack_.pop_back();
      return FinishBox();
    default:
      stack_.pop_back();
      return true;
  }
}

bool Handler::Scalar(ScalarType type, double number, std::string* text,
                     const std::string& json_text) {
  buf_->Mark();
  if (stack_.empty()) return Fail("the file is a JSON scalar; a submission is an object");
  switch (stack_.back()) {
    case Ctx::kTop:
      if (top_key_ == "meta" || top_key_ == "results" ||
          (top_key_ == "visa_extra_results" && kind_ == SubmissionKind::kTracking)) {
        return Fail(top_key_ + " must be an object");
      }
      return true;  // a top-level key the devkit does not read either
    case Ctx::kMeta: {
      std::string value = json_text;
      if (type == ScalarType::kString) {
        if (text->size() > kMaxMetaStringBytes) {
          return Fail("meta." + out_.meta.back().key + ": a string over " +
                      std::to_string(kMaxMetaStringBytes) + " bytes");
        }
        value =
            nlohmann::json(*text).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
      } else if (type == ScalarType::kNumber && !std::isfinite(number)) {
        return Fail("meta." + out_.meta.back().key + ": not a finite number");
      }
      out_.meta.back().json = value;
      return true;
    }
    case Ctx::kResults:
      return Fail(SectionName() + "[" + Shown(sample_text_) + "] must be an array of boxes");
    case Ctx::kBoxes:
      return Fail(BoxPlace() + " must be a box object");
    case Ctx::kBox:
      return BoxField(type, number, text);
    case Ctx::kVector:
      if (type != ScalarType::kNumber) return Fail(FieldPlace() + " must hold numbers only");
      if (vector_count_ >= vector_size_) {
        return Fail(FieldPlace() + " has more than " + std::to_string(vector_size_) + " elements");
      }
      if (!std::isfinite(number)) return Fail(FieldPlace() + ": not a finite number");
      vector_[vector_count_++] = number;
      return true;
    case Ctx::kSkip:
      return true;
  }
  return true;
}

bool Handler::BoxField(ScalarType type, double number, std::string* text) {
  const bool tracking = kind_ == SubmissionKind::kTracking;
  const std::string name_field = tracking ? "tracking_name" : "detection_name";
  const std::string score_field = tracking ? "tracking_score" : "detection_score";
  auto once = [&](uint16_t bit) {
    if (seen_ & bit) return Fail(FieldPlace() + " twice");
    seen_ |= bit;
    return true;
  };
  auto need_string = [&]() {
    return type == ScalarType::kString ? true : Fail(FieldPlace() + " must be a string");
  };
  if (field_ == "sample_token") {
    if (!once(kSampleToken) || !need_string()) return false;
    if (*text != sample_text_) {
      return Fail(FieldPlace() + " is " + Shown(*text) + ", not the key it is listed under");
    }
    return true;
  }
  if (field_ == name_field) {
    if (!once(kName) || !need_string()) return false;
    std::optional<ObjectClass> c = ObjectClassFromName(*text);
    if (!c) {
      const std::vector<std::string> names = ClassNames(tracking);
      return Fail(FieldPlace() + ": " + Shown(*text) + " is not a class of the format" +
                  DidYouMean(*text, names) + "; the classes are " + JoinNames(names));
    }
    const bool tracked = IsTrackingClass(*c);
    if (tracking && section_ == Section::kResults && !tracked) {
      return Fail(FieldPlace() + ": " + Shown(*text) +
                  " is outside the tracking benchmark's seven classes, which the devkit's "
                  "TrackingBox refuses; boxes of it belong under visa_extra_results");
    }
    if (tracking && section_ == Section::kExtra && tracked) {
      return Fail(FieldPlace() + ": " + Shown(*text) +
                  " is a class of the tracking benchmark; its boxes belong under results");
    }
    box_.object_class = *c;
    return true;
  }
  if (field_ == score_field) {
    if (!once(kScore)) return false;
    if (type != ScalarType::kNumber) return Fail(FieldPlace() + " must be a number");
    if (!(number >= 0 && number <= 1)) {
      return Fail(FieldPlace() + " is " + std::to_string(number) + ", outside [0, 1]");
    }
    box_.score = number;
    return true;
  }
  if (field_ == "attribute_name" && !tracking) {
    if (!once(kAttribute) || !need_string()) return false;
    if (text->empty()) return true;
    std::optional<int> a = AttributeIndexOfName(*text);
    if (!a) {
      std::vector<std::string> names;
      for (int i = 0; i < kNumAttributeNames; ++i) names.emplace_back(AttributeName(i));
      return Fail(FieldPlace() + ": " + Shown(*text) + " is not an attribute of the format" +
                  DidYouMean(*text, names) + "; the attributes are " + JoinNames(names) +
                  ", or \"\" for none");
    }
    box_.attribute = static_cast<int8_t>(*a);
    return true;
  }
  if (field_ == "tracking_id" && tracking) {
    if (!once(kTrackingId) || !need_string()) return false;
    if (text->empty() || text->size() > kMaxTrackIdBytes) {
      return Fail(FieldPlace() + " must be 1.." + std::to_string(kMaxTrackIdBytes) + " bytes");
    }
    auto [it, inserted] = track_index_.emplace(*text, static_cast<int32_t>(out_.track_ids.size()));
    if (inserted) out_.track_ids.push_back(*text);
    box_.track = it->second;
    return true;
  }
  for (const char* f : {"translation", "size", "rotation", "velocity"}) {
    if (field_ == f) return Fail(FieldPlace() + " must be an array of numbers");
  }
  return true;  // a field the format does not use (num_pts, ego_dist, ...), as the devkit
}

bool Handler::FinishBox() {
  const bool tracking = kind_ == SubmissionKind::kTracking;
  struct Need {
    uint16_t bit;
    const char* name;
  };
  const Need needs[] = {
      {kSampleToken, "sample_token"},
      {kTranslation, "translation"},
      {kSize, "size"},
      {kRotation, "rotation"},
      {kVelocity, "velocity"},
      {kName, tracking ? "tracking_name" : "detection_name"},
      {kScore, tracking ? "tracking_score" : "detection_score"},
      {tracking ? kTrackingId : kAttribute, tracking ? "tracking_id" : "attribute_name"}};
  for (const Need& n : needs) {
    if (!(seen_ & n.bit)) {
      return FailAt(box_line_,
                    BoxPlace() + ": no field " + n.name +
                        (n.bit == kAttribute ? " (the devkit needs it; \"\" for none)" : ""));
    }
  }
  for (double s : box_.size) {
    if (!(s > 0)) return FailAt(box_line_, BoxPlace() + ".size: every extent must be > 0");
  }
  const std::array<double, 4>& q = box_.rotation;
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(std::fabs(norm - 1) <= kUnitQuaternionTolerance)) {
    return FailAt(box_line_, BoxPlace() + ".rotation: not a unit quaternion (norm " +
                                 std::to_string(norm) + "; [w, x, y, z] with norm 1)");
  }
  out_.samples[position_].boxes.push_back(box_);
  return true;
}

StatusOr<Submission> Handler::Finish() {
  if (!error_.ok()) return error_;
  if (!seen_results_) {
    return Status::InvalidArgument(path_ +
                                   ": no field 'results' (a submission is {\"meta\": {...}, "
                                   "\"results\": {sample token: [boxes]}})");
  }
  if (!seen_meta_) {
    return Status::InvalidArgument(path_ +
                                   ": no field 'meta' (the devkit reads it; e.g. "
                                   "{\"use_camera\": true, \"use_lidar\": false, ...})");
  }
  if (kind_ == SubmissionKind::kTracking) {
    std::vector<int32_t> ids;
    for (const SampleBoxes& s : out_.samples) {
      ids.clear();
      for (const SubmissionBox& b : s.boxes) ids.push_back(b.track);
      std::sort(ids.begin(), ids.end());
      auto dup = std::adjacent_find(ids.begin(), ids.end());
      if (dup != ids.end()) {
        return Status::InvalidArgument(path_ + ": sample " + ds_.sample(s.sample).token.Hex() +
                                       ": tracking_id " + Shown(out_.track_ids[*dup]) +
                                       " on two boxes (one box per track and sample)");
      }
    }
  }
  return std::move(out_);
}

}  // namespace

StatusOr<Submission> ReadSubmission(const std::string& path, SubmissionKind kind,
                                    const nuscenes::Dataset& dataset, JobControl* job) {
  LineCountingBuf buf;
  if (Status s = buf.Open(path, kMaxTokenBytes, job); !s.ok()) return s;
  std::istream in(&buf);
  Handler handler(path, kind, dataset, &buf);
  const bool ok = nlohmann::json::sax_parse(in, &handler, nlohmann::json::input_format_t::json,
                                            /*strict=*/true);
  if (buf.read_failed()) return Status::Unavailable("cannot read " + path);
  if (ok && buf.gap_exceeded()) {  // the object ended, then over 1 MiB without a token
    return Status::InvalidArgument(path + ": more than " + std::to_string(kMaxTokenBytes) +
                                   " bytes after the submission's object; a submission is one "
                                   "JSON object");
  }
  StatusOr<Submission> out = handler.Finish();
  if (!ok && out.ok()) return Status::InvalidArgument(path + ": not valid JSON");
  return out;
}

}  // namespace visa::tracks
