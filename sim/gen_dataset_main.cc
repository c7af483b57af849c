// visa_gen_dataset: writes a synthetic nuScenes-format dataset (synthetic_dataset.h).
#include <iostream>

#include "cli/flags.h"
#include "sim/synthetic_dataset.h"

int main(int argc, char** argv) {
  visa::sim::GeneratorOptions o;
  int64_t scenes = o.scenes, val = o.val_scenes, samples = o.samples_per_scene,
          objects = o.objects_per_scene, seed = static_cast<int64_t>(o.seed),
          quality = o.jpeg_quality, threads = o.threads;
  bool no_images = false, no_occupancy = false;
  visa::cli::FlagSet flags(
      "visa_gen_dataset",
      "Writes a synthetic nuScenes v1.0 dataset: tables, 1600x900 camera JPEGs and Occ3D / "
      "SurroundOcc occupancy labels, deterministic by seed.",
      "visa_gen_dataset --out /tmp/nus --scenes 4 --samples-per-scene 10 --seed 7");
  flags.String("out", &o.out, "dataroot to write", /*required=*/true);
  flags.String("version", &o.version, "table directory name (v1.0-trainval, v1.0-mini, ...)");
  flags.Int("scenes", &scenes, "number of scenes (named after the devkit train split)");
  flags.Int("val-scenes", &val, "how many of them (the last) get val-split names");
  flags.Int("samples-per-scene", &samples, "key frames per scene (2 Hz)");
  flags.Int("objects-per-scene", &objects, "objects placed along each scene's road");
  flags.Int("seed", &seed, "random seed");
  flags.Int("jpeg-quality", &quality, "JPEG quality of the camera images");
  flags.Int("threads", &threads, "threads for images and labels");
  flags.Bool("no-images", &no_images, "write no camera images");
  flags.Bool("no-occupancy", &no_occupancy, "write no occupancy labels");
  std::vector<std::string> args(argv + 1, argv + argc);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  o.scenes = static_cast<int>(scenes);
  o.val_scenes = static_cast<int>(val);
  o.samples_per_scene = static_cast<int>(samples);
  o.objects_per_scene = static_cast<int>(objects);
  o.seed = static_cast<uint64_t>(seed);
  o.jpeg_quality = static_cast<int>(quality);
  o.threads = static_cast<int>(threads);
  o.images = !no_images;
  o.occupancy = !no_occupancy;
  auto stats = visa::sim::GenerateDataset(o);
  if (!stats.ok()) {
    std::cerr << "visa_gen_dataset: " << stats.status().message() << "\n";
    return 1;
  }
  std::cout << "wrote " << o.out << ": " << stats->scenes << " scenes, " << stats->samples
            << " samples, " << stats->instances << " instances, " << stats->annotations
            << " boxes, " << stats->images << " images, " << stats->labels << " label sets\n";
  return 0;
}
