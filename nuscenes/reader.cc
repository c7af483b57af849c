#include "nuscenes/reader.h"

#include <simdjson.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <unordered_set>

#include "core/checked_number.h"
#include "core/relative_path.h"
#include "nuscenes/json_array_stream.h"

namespace visa::nuscenes {

using simdjson::ondemand::value;

namespace {

Status JsonError(std::string_view what, simdjson::error_code e) {
  return Status::InvalidArgument(std::string(what) + ": " + simdjson::error_message(e));
}

Status GetString(value& v, std::string_view key, std::string_view* out) {
  if (auto e = v.get_string().get(*out); e) return JsonError(key, e);
  return Status::Ok();
}

Status GetToken(value& v, std::string_view key, Token* out) {
  std::string_view s;
  VISA_RETURN_IF_ERROR(GetString(v, key, &s));
  StatusOr<Token> t = ParseToken(s);
  if (!t.ok()) return t.status().WithContext(key);
  *out = *t;
  return Status::Ok();
}

// An integer field. Some writers store integers as 12.0, so an integral double is taken too;
// a double that int64 cannot hold (1.5e47) or that has a fraction is refused, naming the field.
Status GetInt(value& v, std::string_view key, int64_t* out) {
  if (auto e = v.get_int64().get(*out); e) {
    double d;
    if (v.get_double().get(d)) return JsonError(key, e);
    std::optional<int64_t> x = Int64OfDouble(d);
    if (!x) {
      return Status::InvalidArgument(std::string(key) + ": " + std::to_string(d) +
                                     " is not an integer that fits in 64 bits");
    }
    *out = *x;
  }
  return Status::Ok();
}

// A count or a size: an integer that fits in an int.
Status GetInt32(value& v, std::string_view key, int* out) {
  int64_t x;
  VISA_RETURN_IF_ERROR(GetInt(v, key, &x));
  std::optional<int> n = NarrowInt<int>(x);
  if (!n) {
    return Status::InvalidArgument(std::string(key) + ": " +
                                   OutsideRangeText(std::to_string(x), INT32_MIN, INT32_MAX));
  }
  *out = *n;
  return Status::Ok();
}

// A JSON array of numbers into out[0..n); `n` numbers exactly unless allow_empty and [].
Status GetNumbers(value& v, std::string_view key, double* out, size_t n, bool* empty = nullptr) {
  simdjson::ondemand::array a;
  if (auto e = v.get_array().get(a); e) return JsonError(key, e);
  size_t i = 0;
  for (auto item : a) {
    double d;
    if (auto e = item.get_double().get(d); e) return JsonError(key, e);
    if (i < n) out[i] = d;
    ++i;
  }
  if (empty != nullptr && i == 0) {
    *empty = true;
    return Status::Ok();
  }
  if (i != n) {
    return Status::InvalidArgument(std::string(key) + ": expected " + std::to_string(n) +
                                   " numbers, got " + std::to_string(i));
  }
  return Status::Ok();
}

Status GetQuaternion(value& v, std::string_view key, Eigen::Quaterniond* q) {
  double w[4];
  VISA_RETURN_IF_ERROR(GetNumbers(v, key, w, 4));
  *q = Eigen::Quaterniond(w[0], w[1], w[2], w[3]);  // stored w, x, y, z
  double n = q->norm();
  if (!(n > 0.5 && n < 1.5)) {
    return Status::InvalidArgument(std::string(key) + ": not a unit quaternion");
  }
  q->normalize();
  return Status::Ok();
}

Status GetVector3(value& v, std::string_view key, Eigen::Vector3d* out) {
  double w[3];
  VISA_RETURN_IF_ERROR(GetNumbers(v, key, w, 3));
  *out = Eigen::Vector3d(w[0], w[1], w[2]);
  return Status::Ok();
}

// Intrinsic: [[fx,0,cx],[0,fy,cy],[0,0,1]], or [] for non-cameras.
Status GetIntrinsic(value& v, Eigen::Matrix3d* k) {
  simdjson::ondemand::array rows;
  if (auto e = v.get_array().get(rows); e) return JsonError("camera_intrinsic", e);
  int r = 0;
  for (auto row : rows) {
    if (r >= 3) return Status::InvalidArgument("camera_intrinsic: more than 3 rows");
    value rv;
    if (auto e = row.get(rv); e) return JsonError("camera_intrinsic", e);
    double w[3];
    VISA_RETURN_IF_ERROR(GetNumbers(rv, "camera_intrinsic", w, 3));
    for (int c = 0; c < 3; ++c) (*k)(r, c) = w[c];
    ++r;
  }
  if (r != 0 && r != 3) return Status::InvalidArgument("camera_intrinsic: expected 3 rows");
  return Status::Ok();
}

using FieldFn = std::function<Status(std::string_view key, value& v)>;

// Streams a table, calling on_field for every field of each element and on_end after it.
Status ParseTable(const std::string& path, const FieldFn& on_field,
                  const std::function<Status()>& on_end) {
  simdjson::ondemand::parser parser;
  return StreamJsonArray(path, [&](std::string_view el) -> Status {
    simdjson::ondemand::document doc;
    if (auto e = parser.iterate(el.data(), el.size(), el.size() + kJsonElementPadding).get(doc);
        e) {
      return JsonError("element", e);
    }
    simdjson::ondemand::object obj;
    if (auto e = doc.get_object().get(obj); e) return JsonError("element", e);
    for (auto f : obj) {
      simdjson::ondemand::field field;
      if (auto e = std::move(f).get(field); e) return JsonError("element", e);
      std::string_view key;
      if (auto e = field.unescaped_key().get(key); e) return JsonError("key", e);
      VISA_RETURN_IF_ERROR(on_field(key, field.value()));
    }
    return on_end();
  });
}

}  // namespace

// Fills a Dataset table by table, in dependency order, keeping only what is needed.
class DatasetBuilder {
 public:
  DatasetBuilder(const LoadOptions& o) : o_(o), ds_(std::make_unique<Dataset>()) {
    ds_->dataroot_ = o.dataroot;
    ds_->version_ = o.version;
  }

  StatusOr<std::unique_ptr<Dataset>> Build() {
    dir_ = (std::filesystem::path(o_.dataroot) / o_.version).string();
    if (!std::filesystem::is_directory(dir_)) {
      return Status::NotFound("no table directory " + dir_ + " (check --dataroot and --version)");
    }
    VISA_RETURN_IF_ERROR(ReadCategories());
    VISA_RETURN_IF_ERROR(ReadSensors());
    VISA_RETURN_IF_ERROR(ReadCalibrated());
    VISA_RETURN_IF_ERROR(ReadScenes());
    VISA_RETURN_IF_ERROR(ReadSamples());
    VISA_RETURN_IF_ERROR(ReadSampleData());
    VISA_RETURN_IF_ERROR(ReadEgoPoses());
    VISA_RETURN_IF_ERROR(ReadInstances());
    VISA_RETURN_IF_ERROR(ReadAnnotations());
    VISA_RETURN_IF_ERROR(Link());
    return std::move(ds_);
  }

 private:
  std::string Path(const char* table) const { return dir_ + "/" + table + ".json"; }

  Status ReadCategories() {
    Category c;
    return ParseTable(
        Path("category"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &c.token);
          if (k == "name") {
            std::string_view s;
            VISA_RETURN_IF_ERROR(GetString(v, k, &s));
            c.name = s;
          }
          return Status::Ok();
        },
        [&]() -> Status {
          c.object_class = ClassOfCategory(c.name);
          category_index_[c.token] = static_cast<int>(ds_->categories_.size());
          ds_->categories_.push_back(std::move(c));
          c = Category();
          return Status::Ok();
        });
  }

  Status ReadSensors() {
    Sensor s;
    return ParseTable(
        Path("sensor"),
        [&](std::string_view k, value& v) -> Status {
          std::string_view t;
          if (k == "token") return GetToken(v, k, &s.token);
          if (k == "channel") {
            VISA_RETURN_IF_ERROR(GetString(v, k, &t));
            s.channel = t;
          } else if (k == "modality") {
            VISA_RETURN_IF_ERROR(GetString(v, k, &t));
            s.modality = t;
          }
          return Status::Ok();
        },
        [&]() -> Status {
          sensor_index_[s.token] = static_cast<int>(ds_->sensors_.size());
          ds_->sensors_.push_back(std::move(s));
          s = Sensor();
          return Status::Ok();
        });
  }

  Status ReadCalibrated() {
    CalibratedSensor c;
    Token sensor;
    return ParseTable(
        Path("calibrated_sensor"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &c.token);
          if (k == "sensor_token") return GetToken(v, k, &sensor);
          if (k == "translation") return GetVector3(v, k, &c.sensor_to_ego.translation);
          if (k == "rotation") return GetQuaternion(v, k, &c.sensor_to_ego.rotation);
          if (k == "camera_intrinsic") return GetIntrinsic(v, &c.intrinsic);
          return Status::Ok();
        },
        [&]() -> Status {
          auto it = sensor_index_.find(sensor);
          if (it == sensor_index_.end()) {
            return Status::InvalidArgument("sensor_token " + sensor.Hex() + " is not in sensor");
          }
          c.sensor = it->second;
          calibrated_index_[c.token] = static_cast<int>(ds_->calibrated_.size());
          ds_->calibrated_.push_back(c);
          c = CalibratedSensor();
          sensor = Token();
          return Status::Ok();
        });
  }

  Status ReadScenes() {
    Scene s;
    std::unordered_set<std::string> wanted;
    if (o_.scene_names) wanted.insert(o_.scene_names->begin(), o_.scene_names->end());
    Status st = ParseTable(
        Path("scene"),
        [&](std::string_view k, value& v) -> Status {
          std::string_view t;
          if (k == "token") return GetToken(v, k, &s.token);
          if (k == "log_token") return GetToken(v, k, &s.log_token);
          if (k == "nbr_samples") return GetInt32(v, k, &s.nbr_samples);
          if (k == "name") {
            VISA_RETURN_IF_ERROR(GetString(v, k, &t));
            // A scene name is a directory name of the label trees (gts/<scene>/...).
            VISA_RETURN_IF_ERROR(CheckPathComponent(t, "name"));
            s.name = t;
          }
          return Status::Ok();
        },
        [&]() -> Status {
          if (!o_.scene_names || wanted.erase(s.name) > 0) {
            ds_->scene_index_[s.token] = static_cast<int>(ds_->scenes_.size());
            ds_->scenes_.push_back(std::move(s));
          }
          s = Scene();
          return Status::Ok();
        });
    VISA_RETURN_IF_ERROR(st);
    if (!wanted.empty() && !o_.skip_missing_scenes) {
      std::vector<std::string> missing(wanted.begin(), wanted.end());
      std::sort(missing.begin(), missing.end());
      std::string list;
      for (size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
      return Status::InvalidArgument(std::to_string(missing.size()) + " scene name(s) not in " +
                                     Path("scene") + ": " + list +
                                     (missing.size() > 5 ? ", ..." : ""));
    }
    return Status::Ok();
  }

  Status ReadSamples() {
    Sample s;
    Token scene;
    return ParseTable(
        Path("sample"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &s.token);
          if (k == "scene_token") return GetToken(v, k, &scene);
          if (k == "timestamp") return GetInt(v, k, &s.timestamp);
          return Status::Ok();
        },
        [&]() -> Status {
          auto it = ds_->scene_index_.find(scene);
          if (it != ds_->scene_index_.end()) {
            s.scene = it->second;
            ds_->sample_index_[s.token] = static_cast<int>(ds_->samples_.size());
            ds_->samples_.push_back(std::move(s));
          } else if (!o_.scene_names) {
            return Status::InvalidArgument("scene_token " + scene.Hex() + " is not in scene");
          }
          s = Sample();
          scene = Token();
          return Status::Ok();
        });
  }

  Status ReadSampleData() {
    SampleData d;
    Token sample, ego, calib;
    std::string_view filename;
    bool key_frame = false;
    return ParseTable(
        Path("sample_data"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &d.token);
          if (k == "sample_token") return GetToken(v, k, &sample);
          if (k == "ego_pose_token") return GetToken(v, k, &ego);
          if (k == "calibrated_sensor_token") return GetToken(v, k, &calib);
          if (k == "filename") return GetString(v, k, &filename);
          if (k == "width") return GetInt32(v, k, &d.width);
          if (k == "height") return GetInt32(v, k, &d.height);
          if (k == "timestamp") return GetInt(v, k, &d.timestamp);
          if (k == "is_key_frame") {
            if (auto e = v.get_bool().get(key_frame); e) return JsonError(k, e);
          }
          return Status::Ok();
        },
        [&]() -> Status {
          Status st = KeepSampleData(d, sample, ego, calib, filename, key_frame);
          // Nothing carries over to the next element: a field it lacks is absent, not the last
          // one's (and `filename` points into the parser's buffer, reused by the next element).
          d = SampleData();
          sample = ego = calib = Token();
          filename = {};
          key_frame = false;
          return st;
        });
  }

  Status KeepSampleData(SampleData& d, const Token& sample, const Token& ego, const Token& calib,
                        std::string_view filename, bool key_frame) {
    if (!key_frame) return Status::Ok();
    // Opened as <dataroot>/<filename> by extraction: it must stay under the dataroot.
    VISA_RETURN_IF_ERROR(CheckRelativePath(filename, "filename"));
    auto cs = calibrated_index_.find(calib);
    if (cs == calibrated_index_.end()) {
      return Status::InvalidArgument("calibrated_sensor_token " + calib.Hex() +
                                     " is not in calibrated_sensor");
    }
    const Sensor& sensor = ds_->sensors_[ds_->calibrated_[cs->second].sensor];
    std::optional<Channel> ch = ChannelFromName(sensor.channel);
    if (!ch) return Status::Ok();  // radar
    auto si = ds_->sample_index_.find(sample);
    if (si == ds_->sample_index_.end()) {
      if (o_.scene_names) return Status::Ok();
      return Status::InvalidArgument("sample_token " + sample.Hex() + " is not in sample");
    }
    d.sample = si->second;
    d.calibrated_sensor = cs->second;
    d.channel = *ch;
    d.filename = filename;
    int index = static_cast<int>(ds_->sample_data_.size());
    Sample& s = ds_->samples_[d.sample];
    int& slot = *ch == Channel::kLidarTop ? s.lidar : s.cameras[static_cast<int>(*ch)];
    if (slot >= 0) {
      return Status::InvalidArgument("sample " + s.token.Hex() + " has two key frames of " +
                                     sensor.channel);
    }
    slot = index;
    ego_wanted_.emplace(ego, index);
    ds_->sample_data_.push_back(std::move(d));
    return Status::Ok();
  }

  Status ReadEgoPoses() {
    EgoPose p;
    Status st = ParseTable(
        Path("ego_pose"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &p.token);
          if (k == "translation") return GetVector3(v, k, &p.ego_to_global.translation);
          if (k == "rotation") return GetQuaternion(v, k, &p.ego_to_global.rotation);
          if (k == "timestamp") return GetInt(v, k, &p.timestamp);
          return Status::Ok();
        },
        [&]() -> Status {
          auto [b, e] = ego_wanted_.equal_range(p.token);
          if (b != e) {
            int index = static_cast<int>(ds_->ego_poses_.size());
            for (auto it = b; it != e; ++it) ds_->sample_data_[it->second].ego_pose = index;
            ds_->ego_poses_.push_back(p);
          }
          p = EgoPose();
          return Status::Ok();
        });
    VISA_RETURN_IF_ERROR(st);
    for (const SampleData& d : ds_->sample_data_) {
      if (d.ego_pose < 0) {
        return Status::InvalidArgument("sample_data " + d.token.Hex() +
                                       ": its ego_pose_token is not in ego_pose");
      }
    }
    ego_wanted_.clear();
    return Status::Ok();
  }

  Status ReadInstances() {
    Instance in;
    Token category;
    return ParseTable(
        Path("instance"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &in.token);
          if (k == "category_token") return GetToken(v, k, &category);
          if (k == "nbr_annotations") return GetInt32(v, k, &in.nbr_annotations);
          return Status::Ok();
        },
        [&]() -> Status {
          auto it = category_index_.find(category);
          if (it == category_index_.end()) {
            return Status::InvalidArgument("category_token " + category.Hex() +
                                           " is not in category");
          }
          in.category = it->second;
          ds_->instance_index_[in.token] = static_cast<int>(ds_->instances_.size());
          ds_->instances_.push_back(std::move(in));
          in = Instance();
          category = Token();
          return Status::Ok();
        });
  }

  Status ReadAnnotations() {
    Annotation a;
    Token sample, instance;
    std::string_view visibility;
    prev_next_.clear();
    Token prev, next;
    return ParseTable(
        Path("sample_annotation"),
        [&](std::string_view k, value& v) -> Status {
          if (k == "token") return GetToken(v, k, &a.token);
          if (k == "sample_token") return GetToken(v, k, &sample);
          if (k == "instance_token") return GetToken(v, k, &instance);
          if (k == "prev") return GetToken(v, k, &prev);
          if (k == "next") return GetToken(v, k, &next);
          if (k == "translation") return GetVector3(v, k, &a.translation);
          if (k == "size") return GetVector3(v, k, &a.size);
          if (k == "rotation") return GetQuaternion(v, k, &a.rotation);
          if (k == "num_lidar_pts") return GetInt32(v, k, &a.num_lidar_pts);
          if (k == "num_radar_pts") return GetInt32(v, k, &a.num_radar_pts);
          if (k == "visibility_token") {
            if (v.is_null()) return Status::Ok();
            VISA_RETURN_IF_ERROR(GetString(v, k, &visibility));
            if (visibility.size() > 1 ||
                (visibility.size() == 1 && (visibility[0] < '1' || visibility[0] > '4'))) {
              return Status::InvalidArgument("visibility_token '" + std::string(visibility) +
                                             "' is not \"1\"..\"4\" or \"\"");
            }
            a.visibility = visibility.empty() ? 0 : static_cast<uint8_t>(visibility[0] - '0');
          }
          return Status::Ok();
        },
        [&]() -> Status {
          auto si = ds_->sample_index_.find(sample);
          if (si == ds_->sample_index_.end()) {
            if (!o_.scene_names) {
              return Status::InvalidArgument("sample_token " + sample.Hex() + " is not in sample");
            }
          } else {
            auto ii = ds_->instance_index_.find(instance);
            if (!instance.empty() && ii == ds_->instance_index_.end()) {
              return Status::InvalidArgument("instance_token " + instance.Hex() +
                                             " is not in instance");
            }
            a.sample = si->second;
            a.instance = instance.empty() ? -1 : ii->second;
            Sample& s = ds_->samples_[a.sample];
            a.box_index = static_cast<int>(s.annotations.size());
            int index = static_cast<int>(ds_->annotations_.size());
            s.annotations.push_back(index);
            ds_->annotation_index_[a.token] = index;
            ds_->annotations_.push_back(a);
            prev_next_.push_back({prev, next});
          }
          a = Annotation();
          sample = instance = prev = next = Token();
          visibility = {};
          return Status::Ok();
        });
  }

  Status Link() {
    for (size_t i = 0; i < ds_->annotations_.size(); ++i) {
      Annotation& a = ds_->annotations_[i];
      // Links out of the kept scenes (or dangling) become -1.
      a.prev = ds_->FindAnnotation(prev_next_[i].first);
      a.next = ds_->FindAnnotation(prev_next_[i].second);
      if (a.instance >= 0) ds_->instances_[a.instance].annotations.push_back(static_cast<int>(i));
    }
    prev_next_.clear();
    prev_next_.shrink_to_fit();
    for (Scene& sc : ds_->scenes_) sc.samples.clear();
    for (size_t i = 0; i < ds_->samples_.size(); ++i) {
      ds_->scenes_[ds_->samples_[i].scene].samples.push_back(static_cast<int>(i));
    }
    for (Scene& sc : ds_->scenes_) {
      std::stable_sort(sc.samples.begin(), sc.samples.end(), [&](int x, int y) {
        return ds_->samples_[x].timestamp < ds_->samples_[y].timestamp;
      });
      for (size_t f = 0; f < sc.samples.size(); ++f) {
        ds_->samples_[sc.samples[f]].frame_index = static_cast<int>(f);
      }
    }
    for (Instance& in : ds_->instances_) {
      std::stable_sort(in.annotations.begin(), in.annotations.end(), [&](int x, int y) {
        return ds_->samples_[ds_->annotations_[x].sample].timestamp <
               ds_->samples_[ds_->annotations_[y].sample].timestamp;
      });
    }
    return Status::Ok();
  }

  const LoadOptions& o_;
  std::unique_ptr<Dataset> ds_;
  std::string dir_;
  std::unordered_map<Token, int, TokenHash> category_index_, sensor_index_, calibrated_index_;
  std::unordered_multimap<Token, int, TokenHash> ego_wanted_;  // ego pose -> sample_data
  std::vector<std::pair<Token, Token>> prev_next_;             // per kept annotation
};

StatusOr<std::unique_ptr<Dataset>> LoadDataset(const LoadOptions& options) {
  DatasetBuilder b(options);
  return b.Build();
}

}  // namespace visa::nuscenes
