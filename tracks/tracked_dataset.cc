#include "tracks/tracked_dataset.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <map>
#include <utility>

#include "core/record_json.h"
#include "core/shard.h"

namespace visa::tracks {
namespace {

bool SafeId(std::string_view id) {
  return !id.empty() && std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '-';
  });
}

// 16 bytes from a text, for the made-up tokens of tracked instances and boxes.
nuscenes::Token TokenOf(const std::string& text) {
  nuscenes::Token t;
  const uint64_t a = Fnv1a64(text), b = Fnv1a64(text + "#");
  std::memcpy(t.bytes.data(), &a, 8);
  std::memcpy(t.bytes.data() + 8, &b, 8);
  if (t.empty()) t.bytes[0] = 1;
  return t;
}

}  // namespace

std::string TrackKey(const std::string& scene_token, std::string_view tracking_id) {
  const std::string id =
      SafeId(tracking_id) ? std::string(tracking_id) : ":" + Hex64(Fnv1a64(tracking_id));
  return std::string(kTrackKeyPrefix) + scene_token + "-" + id;
}

bool IsTrackKey(std::string_view key) {
  return key.substr(0, kTrackKeyPrefix.size()) == kTrackKeyPrefix;
}

StatusOr<std::unique_ptr<nuscenes::Dataset>> TrackedDataset(const nuscenes::Dataset& ds,
                                                            const Submission& t) {
  if (t.kind != SubmissionKind::kTracking) {
    return Status::InvalidArgument(
        "tracked boxes come from a tracking submission, not a detection one");
  }
  if (t.BoxCount() == 0) {
    return Status::InvalidArgument("the tracking file holds no box: nothing to extract or ground");
  }
  std::vector<nuscenes::Category> categories(kNumObjectClasses);
  for (int c = 0; c < kNumObjectClasses; ++c) {
    categories[c].name =
        std::string(kTrackerCategoryPrefix) + std::string(ObjectClassName(ObjectClassAt(c)));
    categories[c].token = TokenOf(categories[c].name);
    categories[c].object_class = ObjectClassAt(c);
  }
  // (scene, track id) -> instance; class votes per instance.
  std::map<std::pair<int, int32_t>, int> instance_of;
  std::vector<nuscenes::Instance> instances;
  std::vector<std::array<int, kNumObjectClasses>> votes;
  std::vector<int> first_class;
  std::vector<nuscenes::Annotation> annotations;
  // The samples in dataset order, so that each sample's boxes are contiguous and in file order.
  std::vector<const SampleBoxes*> by_sample(ds.samples().size(), nullptr);
  for (const SampleBoxes& sb : t.samples) by_sample[sb.sample] = &sb;
  for (size_t s = 0; s < by_sample.size(); ++s) {
    if (!by_sample[s]) continue;
    const nuscenes::Sample& sample = ds.sample(static_cast<int>(s));
    const std::string scene_token = ds.scene(sample.scene).token.Hex();
    for (const SubmissionBox& b : by_sample[s]->boxes) {
      auto [it, inserted] = instance_of.emplace(std::make_pair(sample.scene, b.track),
                                                static_cast<int>(instances.size()));
      if (inserted) {
        nuscenes::Instance inst;
        inst.key = TrackKey(scene_token, t.track_ids[b.track]);
        inst.token = TokenOf(inst.key);
        instances.push_back(std::move(inst));
        votes.push_back({});
        first_class.push_back(Index(b.object_class));
      }
      ++votes[it->second][Index(b.object_class)];
      nuscenes::Annotation a;
      a.sample = static_cast<int>(s);
      a.instance = it->second;
      a.token = TokenOf(instances[it->second].key + "/" + sample.token.Hex());
      a.translation = {b.translation[0], b.translation[1], b.translation[2]};
      a.size = {b.size[0], b.size[1], b.size[2]};
      a.rotation = Eigen::Quaterniond(b.rotation[0], b.rotation[1], b.rotation[2], b.rotation[3])
                       .normalized();
      annotations.push_back(a);
    }
  }
  for (size_t i = 0; i < instances.size(); ++i) {
    int best = first_class[i];
    for (int c = 0; c < kNumObjectClasses; ++c) {
      if (votes[i][c] > votes[i][best]) best = c;
    }
    instances[i].category = best;
  }
  return ds.WithBoxes(std::move(categories), std::move(instances), std::move(annotations));
}

StatusOr<std::unique_ptr<nuscenes::Dataset>> ReadTrackedDataset(const std::string& path,
                                                                const nuscenes::Dataset& ds) {
  StatusOr<Submission> t = ReadSubmission(path, SubmissionKind::kTracking, ds);
  if (!t.ok()) return t.status();
  return TrackedDataset(ds, *t);
}

}  // namespace visa::tracks
