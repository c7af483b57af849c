#include "sim/nuscenes_tables.h"

#include <cstdio>
#include <filesystem>
#include <memory>

#include "core/record_json.h"
#include "core/shard.h"

namespace visa::sim {
namespace {

using nuscenes::Pose;

CameraSpec Camera(const char* channel, double fx, double fy, double cx, double cy,
                  std::array<double, 4> q, std::array<double, 3> t) {
  CameraSpec c;
  c.channel = channel;
  c.intrinsic << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  c.sensor_to_ego.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
  c.sensor_to_ego.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  return c;
}

// A file written row by row: "[\n" row ",\n" row ... "\n]\n".
class TableFile {
 public:
  explicit TableFile(const std::string& path) : path_(path), f_(std::fopen(path.c_str(), "w")) {
    if (f_) std::fputs("[\n", f_);
  }
  ~TableFile() {
    if (f_) std::fclose(f_);
  }
  FILE* Row() {
    if (rows_++ > 0) std::fputs(",\n", f_);
    return f_;
  }
  Status Close() {
    if (!f_) return Status::Internal("cannot write " + path_);
    std::fputs("\n]\n", f_);
    bool ok = std::ferror(f_) == 0;
    ok = std::fclose(f_) == 0 && ok;
    f_ = nullptr;
    return ok ? Status::Ok() : Status::Internal("cannot write " + path_);
  }

 private:
  std::string path_;
  FILE* f_;
  size_t rows_ = 0;
};

void PrintVec(FILE* f, const char* key, const Eigen::Vector3d& v) {
  std::fprintf(f, "\"%s\": [%.17g, %.17g, %.17g]", key, v.x(), v.y(), v.z());
}
void PrintQuat(FILE* f, const char* key, const Eigen::Quaterniond& q) {
  std::fprintf(f, "\"%s\": [%.17g, %.17g, %.17g, %.17g]", key, q.w(), q.x(), q.y(), q.z());
}

constexpr const char* kLidar = "LIDAR_TOP";

}  // namespace

std::vector<CameraSpec> RealCameraRig() {
  return {
      Camera("CAM_FRONT_LEFT", 1272.5979470598488, 1272.5979470598488, 826.6154927353808,
             479.75165386361925,
             {0.6757265034669446, -0.6736266522251881, 0.21214015046209478, -0.21122827103904068},
             {1.52387798135, 0.494631336551, 1.50932822144}),
      Camera("CAM_FRONT", 1266.417203046554, 1266.417203046554, 816.2670197447984,
             491.50706579294757,
             {0.4998015430569128, -0.5030316162024876, 0.4997798114386805, -0.49737083824542755},
             {1.70079118954, 0.0159456324149, 1.51095763913}),
      Camera("CAM_FRONT_RIGHT", 1260.8474446004698, 1260.8474446004698, 807.968244525554,
             495.3344268742088,
             {0.2060347966337182, -0.2026940577919598, 0.6824507824531167, -0.6713610884174485},
             {1.5508477543, -0.493404796419, 1.49574800619}),
      Camera("CAM_BACK_LEFT", 1256.7414812095406, 1256.7414812095406, 792.1125740759628,
             492.7757465151356,
             {0.6924185592174665, -0.7031619420114925, -0.11648342771943819, 0.11203317912370753},
             {1.03569100218, 0.484795032713, 1.59097014818}),
      Camera("CAM_BACK", 809.2209905677063, 809.2209905677063, 829.2196003259838,
             481.77842384512485,
             {0.5037872666382278, -0.49740249788611096, -0.4941850223835201, 0.5045496097725578},
             {0.0283260309358, 0.00345136761476, 1.57910346144}),
      Camera("CAM_BACK_RIGHT", 1259.5137405846733, 1259.5137405846733, 807.2529053838625,
             501.19579884916527,
             {0.12280980120078765, -0.132400842670559, -0.7004305821388234, 0.690496031265798},
             {1.0148780988, -0.480568219723, 1.56239545128}),
  };
}

Pose RealLidarPose() {
  Pose p;  // a typical nuScenes LIDAR_TOP calibration (x forward of the rear axle, 1.84 m up)
  p.rotation = Eigen::Quaterniond(0.7077955119163518, -0.006492242056004365, 0.010646214713995808,
                                  -0.7063073142877817)
                   .normalized();
  p.translation = Eigen::Vector3d(0.943713, 0.0, 1.84023);
  return p;
}

TablesBuilder::TablesBuilder(uint64_t seed) : state_(seed * 0x9e3779b97f4a7c15ULL + 1) {
  log_token_ = NewToken();
}

std::string TablesBuilder::NewToken() {
  auto next = [this]() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(next()),
                static_cast<unsigned long long>(next()));
  return buf;
}

void TablesBuilder::SetRig(const std::vector<CameraSpec>& cameras, const Pose& lidar_to_ego) {
  cameras_ = cameras;
  lidar_ = lidar_to_ego;
  sensor_tokens_.clear();
  calib_tokens_.clear();
  for (size_t i = 0; i <= cameras_.size(); ++i) {
    sensor_tokens_.push_back(NewToken());
    calib_tokens_.push_back(NewToken());
  }
}

std::string TablesBuilder::AddScene(const std::string& name) {
  scenes_.emplace_back(NewToken(), name);
  return scenes_.back().first;
}

std::string TablesBuilder::AddSample(const std::string& scene, int64_t timestamp_us,
                                     const Pose& ego_to_global) {
  SampleRow s;
  s.token = NewToken();
  s.scene = scene;
  s.timestamp = timestamp_us;
  s.ego = ego_to_global;
  for (size_t c = 0; c <= cameras_.size(); ++c) {
    const bool lidar = c == cameras_.size();
    const std::string channel = lidar ? kLidar : cameras_[c].channel;
    s.data_tokens.push_back(NewToken());
    s.ego_tokens.push_back(NewToken());
    s.filenames.push_back("samples/" + channel + "/n015-2018-07-18-11-07-57+0800__" + channel +
                          "__" + std::to_string(timestamp_us) + (lidar ? ".pcd.bin" : ".jpg"));
  }
  sample_index_[s.token] = samples_.size();
  samples_.push_back(std::move(s));
  return samples_.back().token;
}

std::string TablesBuilder::AddInstance(const std::string& category_name) {
  instances_.emplace_back(NewToken(), category_name);
  return instances_.back().first;
}

std::string TablesBuilder::AddAnnotation(const std::string& sample, const std::string& instance,
                                         const nuscenes::Box3D& global_box, int lidar_pts,
                                         const std::string& visibility_token) {
  anns_.push_back({NewToken(), sample, instance, visibility_token, global_box, lidar_pts});
  return anns_.back().token;
}

const std::string& TablesBuilder::Filename(const std::string& sample, int channel_index) const {
  return samples_[sample_index_.at(sample)].filenames[channel_index];
}

void TablesBuilder::SetFilename(const std::string& sample, int channel_index,
                                const std::string& filename) {
  samples_[sample_index_.at(sample)].filenames[channel_index] = filename;
}

int64_t TablesBuilder::SampleTimestamp(const std::string& sample) const {
  return samples_[sample_index_.at(sample)].timestamp;
}

Status TablesBuilder::Write(const std::string& dataroot, const std::string& version) const {
  const std::string dir = dataroot + "/" + version;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::Internal("cannot create " + dir + ": " + ec.message());
  auto path = [&](const char* t) { return dir + "/" + t + ".json"; };

  // Categories: every name used, in first-use order.
  std::vector<std::string> cat_names;
  std::unordered_map<std::string, std::string> cat_token;
  for (const auto& [tok, name] : instances_) {
    if (cat_token.emplace(name, "").second) {
      cat_names.push_back(name);
      // Derived from the name: stable whatever else the dataset holds.
      cat_token[name] = Hex64(Fnv1a64("category:" + name)) + Hex64(Fnv1a64(name));
    }
  }
  {
    TableFile f(path("category"));
    for (size_t i = 0; i < cat_names.size(); ++i) {
      std::fprintf(f.Row(),
                   "{\"token\": \"%s\", \"name\": \"%s\", \"description\": \"\", \"index\": %zu}",
                   cat_token[cat_names[i]].c_str(), cat_names[i].c_str(), i);
    }
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile f(path("visibility"));
    const char* levels[] = {"v0-40", "v40-60", "v60-80", "v80-100"};
    for (int i = 0; i < 4; ++i) {
      std::fprintf(f.Row(), "{\"token\": \"%d\", \"level\": \"%s\", \"description\": \"\"}", i + 1,
                   levels[i]);
    }
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile f(path("attribute"));
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile f(path("log"));
    std::fprintf(
        f.Row(),
        "{\"token\": \"%s\", \"logfile\": \"n015-2018-07-18-11-07-57+0800\", \"vehicle\": "
        "\"n015\", \"date_captured\": \"2018-07-18\", \"location\": \"singapore-onenorth\"}",
        log_token_.c_str());
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile sf(path("sensor")), cf(path("calibrated_sensor"));
    for (size_t c = 0; c < sensor_tokens_.size(); ++c) {
      const bool lidar = c == cameras_.size();
      const std::string channel = lidar ? kLidar : cameras_[c].channel;
      std::fprintf(sf.Row(), "{\"token\": \"%s\", \"channel\": \"%s\", \"modality\": \"%s\"}",
                   sensor_tokens_[c].c_str(), channel.c_str(), lidar ? "lidar" : "camera");
      const Pose& p = lidar ? lidar_ : cameras_[c].sensor_to_ego;
      FILE* r = cf.Row();
      std::fprintf(r, "{\"token\": \"%s\", \"sensor_token\": \"%s\", ", calib_tokens_[c].c_str(),
                   sensor_tokens_[c].c_str());
      PrintVec(r, "translation", p.translation);
      std::fputs(", ", r);
      PrintQuat(r, "rotation", p.rotation);
      if (lidar) {
        std::fputs(", \"camera_intrinsic\": []}", r);
      } else {
        const Eigen::Matrix3d& k = cameras_[c].intrinsic;
        std::fprintf(r,
                     ", \"camera_intrinsic\": [[%.17g, %.17g, %.17g], [%.17g, %.17g, %.17g], "
                     "[%.17g, %.17g, %.17g]]}",
                     k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1), k(1, 2), k(2, 0), k(2, 1),
                     k(2, 2));
      }
    }
    VISA_RETURN_IF_ERROR(sf.Close());
    VISA_RETURN_IF_ERROR(cf.Close());
  }
  // Samples per scene in insertion order (callers add them in time order).
  std::unordered_map<std::string, std::vector<size_t>> scene_samples;
  for (size_t i = 0; i < samples_.size(); ++i) scene_samples[samples_[i].scene].push_back(i);
  {
    TableFile f(path("scene"));
    for (const auto& [tok, name] : scenes_) {
      const auto& ss = scene_samples[tok];
      std::fprintf(f.Row(),
                   "{\"token\": \"%s\", \"log_token\": \"%s\", \"nbr_samples\": %zu, "
                   "\"first_sample_token\": \"%s\", \"last_sample_token\": \"%s\", \"name\": "
                   "\"%s\", \"description\": \"synthetic\"}",
                   tok.c_str(), log_token_.c_str(), ss.size(),
                   ss.empty() ? "" : samples_[ss.front()].token.c_str(),
                   ss.empty() ? "" : samples_[ss.back()].token.c_str(), name.c_str());
    }
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile f(path("sample")), df(path("sample_data")), ef(path("ego_pose"));
    for (const auto& [scene_tok, scene_name] : scenes_) {
      const std::vector<size_t>& ss = scene_samples[scene_tok];
      for (size_t k = 0; k < ss.size(); ++k) {
        const SampleRow& s = samples_[ss[k]];
        const std::string prev = k > 0 ? samples_[ss[k - 1]].token : "";
        const std::string next = k + 1 < ss.size() ? samples_[ss[k + 1]].token : "";
        std::fprintf(f.Row(),
                     "{\"token\": \"%s\", \"timestamp\": %lld, \"prev\": \"%s\", \"next\": "
                     "\"%s\", \"scene_token\": \"%s\"}",
                     s.token.c_str(), static_cast<long long>(s.timestamp), prev.c_str(),
                     next.c_str(), scene_tok.c_str());
        for (size_t c = 0; c < s.data_tokens.size(); ++c) {
          const bool lidar = c == cameras_.size();
          // Chains per channel across the scene's key frames (no sweeps are generated).
          const std::string dprev = k > 0 ? samples_[ss[k - 1]].data_tokens[c] : "";
          const std::string dnext = k + 1 < ss.size() ? samples_[ss[k + 1]].data_tokens[c] : "";
          std::fprintf(df.Row(),
                       "{\"token\": \"%s\", \"sample_token\": \"%s\", \"ego_pose_token\": \"%s\", "
                       "\"calibrated_sensor_token\": \"%s\", \"timestamp\": %lld, "
                       "\"fileformat\": \"%s\", \"is_key_frame\": true, \"height\": %d, "
                       "\"width\": %d, \"filename\": \"%s\", \"prev\": \"%s\", \"next\": \"%s\"}",
                       s.data_tokens[c].c_str(), s.token.c_str(), s.ego_tokens[c].c_str(),
                       calib_tokens_[c].c_str(), static_cast<long long>(s.timestamp),
                       lidar ? "pcd" : "jpg", lidar ? 0 : cameras_[c].height,
                       lidar ? 0 : cameras_[c].width, s.filenames[c].c_str(), dprev.c_str(),
                       dnext.c_str());
          FILE* r = ef.Row();
          std::fprintf(r, "{\"token\": \"%s\", \"timestamp\": %lld, ", s.ego_tokens[c].c_str(),
                       static_cast<long long>(s.timestamp));
          PrintQuat(r, "rotation", s.ego.rotation);
          std::fputs(", ", r);
          PrintVec(r, "translation", s.ego.translation);
          std::fputs("}", r);
        }
      }
    }
    VISA_RETURN_IF_ERROR(f.Close());
    VISA_RETURN_IF_ERROR(df.Close());
    VISA_RETURN_IF_ERROR(ef.Close());
  }
  // Tracks: annotations of each instance in insertion (time) order.
  std::unordered_map<std::string, std::vector<size_t>> tracks;
  for (size_t i = 0; i < anns_.size(); ++i) tracks[anns_[i].instance].push_back(i);
  {
    TableFile f(path("instance"));
    for (const auto& [tok, cat] : instances_) {
      const auto& t = tracks[tok];
      std::fprintf(f.Row(),
                   "{\"token\": \"%s\", \"category_token\": \"%s\", \"nbr_annotations\": %zu, "
                   "\"first_annotation_token\": \"%s\", \"last_annotation_token\": \"%s\"}",
                   tok.c_str(), cat_token[cat].c_str(), t.size(),
                   t.empty() ? "" : anns_[t.front()].token.c_str(),
                   t.empty() ? "" : anns_[t.back()].token.c_str());
    }
    VISA_RETURN_IF_ERROR(f.Close());
  }
  std::vector<std::string> prev(anns_.size()), next(anns_.size());
  for (const auto& [tok, t] : tracks) {
    if (tok.empty()) continue;
    for (size_t k = 0; k + 1 < t.size(); ++k) {
      next[t[k]] = anns_[t[k + 1]].token;
      prev[t[k + 1]] = anns_[t[k]].token;
    }
  }
  {
    TableFile f(path("sample_annotation"));
    for (size_t i = 0; i < anns_.size(); ++i) {
      const AnnRow& a = anns_[i];
      FILE* r = f.Row();
      std::fprintf(r,
                   "{\"token\": \"%s\", \"sample_token\": \"%s\", \"instance_token\": \"%s\", "
                   "\"visibility_token\": \"%s\", \"attribute_tokens\": [], ",
                   a.token.c_str(), a.sample.c_str(), a.instance.c_str(), a.visibility.c_str());
      PrintVec(r, "translation", a.box.center);
      std::fputs(", ", r);
      PrintVec(r, "size", a.box.size);
      std::fputs(", ", r);
      PrintQuat(r, "rotation", a.box.orientation);
      std::fprintf(r,
                   ", \"prev\": \"%s\", \"next\": \"%s\", \"num_lidar_pts\": %d, "
                   "\"num_radar_pts\": %d}",
                   prev[i].c_str(), next[i].c_str(), a.lidar_pts, a.lidar_pts / 20);
    }
    VISA_RETURN_IF_ERROR(f.Close());
  }
  {
    TableFile f(path("map"));
    VISA_RETURN_IF_ERROR(f.Close());
  }
  return Status::Ok();
}

}  // namespace visa::sim
