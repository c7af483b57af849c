// libFuzzer target over the nuScenes v1.0 reader (nuscenes/reader.h) and the streaming
// table splitter under it (json_array_stream.h). The input is the tables of a dataset, one after
// another, separated by NUL bytes, in the order the reader reads them (kTables below); a
// missing table is absent from the directory. Each run writes them as files into this process's
// own temporary dataroot and loads it. Beyond "no crash, no sanitizer report" it checks, and
// traps when it does not hold:
//   - every table splits into the same elements whatever the chunk size (4 MiB, 7, 61 bytes),
//     and to the same result (OK or the same error);
//   - a loaded dataset's links stay inside its tables (every scene's samples, every sample's
//     annotations and every annotation's instance (or -1, none) are valid indices).
// Seeds: tests/fuzz/corpus/nuscenes_reader/ (tables written by tests/tooling's TablesBuilder,
// see make_fuzz_seeds.cc).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "nuscenes/json_array_stream.h"
#include "nuscenes/reader.h"

namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

constexpr const char* kTables[] = {"category", "sensor",   "calibrated_sensor",
                                   "scene",    "sample",   "sample_data",
                                   "ego_pose", "instance", "sample_annotation"};

const std::string& Root() {
  static const std::string* root = [] {
    std::string t = (std::filesystem::temp_directory_path() / "visa-fuzz-nuscenes-XXXXXX").string();
    if (mkdtemp(t.data()) == nullptr) std::abort();
    std::filesystem::create_directories(t + "/v1.0-fuzz");
    return new std::string(t);
  }();
  return *root;
}

struct Split {
  visa::Status status;
  std::vector<std::string> elements;
};

Split SplitTable(const std::string& path, size_t chunk) {
  Split s;
  s.status = visa::nuscenes::StreamJsonArray(
      path,
      [&](std::string_view el) {
        // The promised padding after each element must be readable.
        volatile char pad = el.data()[el.size() + visa::nuscenes::kJsonElementPadding - 1];
        (void)pad;
        s.elements.emplace_back(el);
        return visa::Status::Ok();
      },
      chunk);
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::string dir = Root() + "/v1.0-fuzz";
  size_t pos = 0;
  for (const char* table : kTables) {
    const std::string path = dir + "/" + table + ".json";
    if (pos > input.size()) {
      std::filesystem::remove(path);
      continue;
    }
    size_t nul = input.find('\0', pos);
    if (nul == std::string_view::npos) nul = input.size();
    std::ofstream(path, std::ios::binary | std::ios::trunc) << input.substr(pos, nul - pos);
    pos = nul + 1;
  }

  for (const char* table : kTables) {
    const std::string path = dir + "/" + table + ".json";
    if (!std::filesystem::exists(path)) continue;
    const Split whole = SplitTable(path, 4 << 20);
    for (size_t chunk : {size_t{7}, size_t{61}}) {
      const Split small = SplitTable(path, chunk);
      Check(small.status.code() == whole.status.code());
      Check(small.elements == whole.elements);
    }
  }

  visa::StatusOr<std::unique_ptr<visa::nuscenes::Dataset>> ds =
      visa::nuscenes::LoadDataset({Root(), "v1.0-fuzz"});
  if (!ds.ok()) {
    Check(!ds.status().message().empty());
    return 0;
  }
  const visa::nuscenes::Dataset& d = **ds;
  for (const auto& scene : d.scenes()) {
    for (int s : scene.samples) Check(s >= 0 && static_cast<size_t>(s) < d.samples().size());
  }
  for (const auto& sample : d.samples()) {
    for (int a : sample.annotations) {
      Check(a >= 0 && static_cast<size_t>(a) < d.annotations().size());
    }
  }
  for (const auto& ann : d.annotations()) {
    Check(ann.instance >= -1 && ann.instance < static_cast<int>(d.instances().size()));
  }
  return 0;
}
