#include "trainer/eval_inputs.h"

#include <algorithm>
#include <cstdlib>

#include "trainer/occupancy_labels.h"

namespace visa::trainer {

namespace fs = std::filesystem;

StatusOr<EvalSpec> SpecFromFlags(const std::string& protocol, const std::string& classes,
                                 const std::string& mask, const std::string& absent) {
  std::optional<Protocol> p = ProtocolFromName(protocol);
  if (!p) {
    return Status::InvalidArgument("--protocol: expected " + ProtocolNames() + ", got '" +
                                   protocol + "'");
  }
  EvalSpec spec = SpecFor(*p);
  if (!classes.empty()) {
    StatusOr<std::vector<int>> c = ParseClassList(classes);
    if (!c.ok()) return Status::InvalidArgument("--classes: " + c.status().message());
    spec.miou_classes = std::move(c).value();
  }
  if (!mask.empty()) {
    std::optional<EvalMask> m = EvalMaskFromName(mask);
    if (!m) {
      return Status::InvalidArgument("--mask: expected none, camera or lidar, got '" + mask + "'");
    }
    spec.mask = *m;
  }
  if (!absent.empty()) {
    std::optional<AbsentClass> a = AbsentClassFromName(absent);
    if (!a) {
      return Status::InvalidArgument("--absent: expected skip, full, zero or nan, got '" + absent +
                                     "'");
    }
    spec.absent = *a;
  }
  if (!ReadsOcc3dLabels(*p) && spec.mask != EvalMask::kNone) {
    return Status::InvalidArgument(
        "--mask " + std::string(EvalMaskName(spec.mask)) +
        ": SurroundOcc labels carry no camera or lidar mask; use --mask none, or an Occ3D "
        "protocol (occworld, occ3d) for Occ3D labels");
  }
  return spec;
}

StatusOr<std::vector<int>> ParseHorizons(const std::string& text, const std::string& flag) {
  std::vector<int> out;
  for (std::string_view view : CommaParts(text)) {
    const std::string part(view);
    char* end = nullptr;
    long v = std::strtol(part.c_str(), &end, 10);
    if (part.empty() || end == part.c_str() || *end != '\0' || v < 1 || v > 40) {
      return Status::InvalidArgument(flag + ": '" + part +
                                     "' is not a horizon in key frames (1..40; 1 = 0.5 s)");
    }
    out.push_back(static_cast<int>(v));
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

const GridSpec& GridOfProtocol(Protocol p) {
  return ReadsOcc3dLabels(p) ? Occ3dGrid() : SurroundOccGrid();
}

std::string GroundTruthLayout(Protocol p) {
  return ReadsOcc3dLabels(p) ? "Occ3D gts/<scene>/<sample>/labels.npz"
                             : "SurroundOcc <LIDAR_TOP file>.npy";
}

std::vector<fs::path> ListGroundTruth(const fs::path& root, Protocol p) {
  std::vector<fs::path> out;
  const bool occ3d = ReadsOcc3dLabels(p);
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const fs::path& f = e.path();
    if (occ3d ? f.filename() == "labels.npz" : f.extension() == ".npy") {
      out.push_back(fs::relative(f, root));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::optional<fs::path> FindPrediction(const fs::path& pred_root, const fs::path& rel) {
  fs::path p = pred_root / rel;
  if (fs::exists(p)) return p;
  fs::path q = p;
  q.replace_extension(p.extension() == ".npz" ? ".npy" : ".npz");
  if (fs::exists(q)) return q;
  return std::nullopt;
}

StatusOr<std::vector<uint8_t>> ReadPrediction(const fs::path& path, const GridSpec& grid,
                                              const EvalSpec& spec) {
  std::vector<uint8_t> labels;
  if (path.extension() == ".npz") {
    StatusOr<Occ3dLabels> l = ReadOcc3dLabels(path.string(), /*require_masks=*/false);
    if (!l.ok()) return l.status();
    labels = std::move(l->semantics);
  } else {
    StatusOr<std::vector<uint8_t>> l = ReadSurroundOccLabels(
        path.string(), grid, spec.zero_is_empty ? uint8_t{0} : uint8_t{kOccupancyFree});
    if (!l.ok()) return l.status();
    labels = std::move(l).value();
  }
  if (Status s = CheckEmptyLabelConvention(labels, spec, path.string()); !s.ok()) return s;
  return labels;
}

StatusOr<GroundTruth> ReadGroundTruth(const fs::path& path, const EvalSpec& spec,
                                      const GridSpec& grid) {
  GroundTruth g;
  if (ReadsOcc3dLabels(spec.protocol)) {
    StatusOr<Occ3dLabels> l = ReadOcc3dLabels(path.string());
    if (!l.ok()) return l.status();
    g.labels = std::move(l->semantics);
    if (spec.mask == EvalMask::kCamera) g.mask = std::move(l->mask_camera);
    if (spec.mask == EvalMask::kLidar) g.mask = std::move(l->mask_lidar);
    return g;
  }
  StatusOr<std::vector<uint8_t>> l = ReadSurroundOccLabels(path.string(), grid);
  if (!l.ok()) return l.status();
  g.labels = std::move(l).value();
  return g;
}

StatusOr<const GroundTruth*> GroundTruthCache::Get(const fs::path& path, const EvalSpec& spec,
                                                   const GridSpec& grid) {
  for (const auto& [p, g] : entries_) {
    if (p == path) return g.get();
  }
  StatusOr<GroundTruth> g = ReadGroundTruth(path, spec, grid);
  if (!g.ok()) return g.status();
  if (entries_.size() >= capacity_) entries_.pop_front();
  entries_.emplace_back(path, std::make_unique<GroundTruth>(std::move(g).value()));
  return entries_.back().second.get();
}

std::map<fs::path, int> SamplesOfGroundTruth(const nuscenes::Dataset& ds,
                                             const std::vector<fs::path>& gts, bool occ3d) {
  std::map<std::string, int> by_key;
  for (int s = 0; s < static_cast<int>(ds.samples().size()); ++s) {
    const nuscenes::Sample& sample = ds.sample(s);
    if (occ3d) {
      by_key[sample.token.Hex()] = s;
    } else if (sample.lidar >= 0) {
      by_key[fs::path(ds.data(sample.lidar).filename).filename().string()] = s;
    }
  }
  std::map<fs::path, int> out;
  for (const fs::path& rel : gts) {
    std::string key =
        occ3d ? rel.parent_path().filename().string() : rel.filename().replace_extension().string();
    if (auto it = by_key.find(key); it != by_key.end()) out[rel] = it->second;
  }
  return out;
}

}  // namespace visa::trainer
