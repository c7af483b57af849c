#include "sim/painted_manifest.h"

#include <filesystem>
#include <fstream>

#include "core/record_json.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "sim/painted_crop.h"

namespace visa::sim {

std::string WritePaintedManifest(const std::string& dir, int crops) {
  std::filesystem::create_directories(dir + "/img");
  std::string path = dir + "/manifest.jsonl";
  std::ofstream m(path);
  for (int i = 0; i < crops; ++i) {
    ObjectClass cls = ObjectClassAt(i % kNumObjectClasses);
    std::string jpeg = PaintCropJpeg(
        {.cls = cls, .shade = 0.5 + 0.4 * (i % 3) / 2.0, .seed = static_cast<uint64_t>(i)});
    CropRecord c;
    c.audit_key = "instance-" + std::to_string(i);
    c.instance_token = c.audit_key;
    c.scene_token = "scene-" + std::to_string(i % 4);
    c.sample_token = "sample-" + std::to_string(i % 12);
    c.annotation_class = cls;
    c.image_path = "img/" + std::to_string(i) + ".jpg";
    c.image_hash = Hex64(Fnv1a64(jpeg));
    c.crop_width = c.crop_height = 96;
    std::ofstream(dir + "/" + c.image_path, std::ios::binary) << jpeg;
    m << CropRecordToJsonLine(c) << "\n";
  }
  return path;
}

std::vector<CropRecord> WritePaintedViewsManifest(const std::string& dir, int instances, int views,
                                                  const ViewSpecFn& spec_of,
                                                  const std::string& key_prefix) {
  std::filesystem::create_directories(dir + "/img");
  std::ofstream m(dir + "/manifest.jsonl");
  std::vector<CropRecord> out;
  for (int i = 0; i < instances; ++i) {
    for (int k = 0; k < views; ++k) {
      const CropSpec spec = spec_of(i, k);
      const std::string jpeg = PaintCropJpeg(spec);
      CropRecord c;
      const std::string instance = key_prefix + std::to_string(i);
      c.audit_key = ViewKey(instance, k);
      c.view_rank = k;
      if (k >= 1) c.instance_key = instance;
      c.instance_token = instance;
      c.scene_token = "scene-" + std::to_string(i % 3);
      c.sample_token = "sample-" + std::to_string((i + k) % 9);
      c.annotation_class = spec.cls;
      c.image_path = "img/" + std::to_string(i) + "_" + std::to_string(k) + ".jpg";
      c.image_hash = Hex64(Fnv1a64(jpeg));
      c.crop_width = spec.width;
      c.crop_height = spec.height;
      std::ofstream(dir + "/" + c.image_path, std::ios::binary) << jpeg;
      m << CropRecordToJsonLine(c) << "\n";
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace visa::sim
