// libFuzzer target over the nuScenes submission reader and writer (tracks/submission.h). The
// input is one results.json: its first byte picks the kind (even: detection, odd: tracking),
// the rest is the file, where "@0", "@1" and "@2" stand for the sample tokens of a fixed
// three-sample dataset (so that mutations reach the box checks). Beyond "no crash, no
// sanitizer report" it checks, and traps when it does not hold:
//   - a refused file's message names the file (and is not empty);
//   - an accepted file writes canonically, and that text reads back to the same text (the
//     round trip of tracks_test, on every accepted input).
// Seeds: tests/fuzz/corpus/submission/ (hand-written, one per part of the format).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "tracks/submission.h"

namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

struct Fixed {
  std::string dir;
  std::unique_ptr<visa::nuscenes::Dataset> ds;
  std::string tokens[3];
};

const Fixed& World() {
  static const Fixed* w = [] {
    auto* f = new Fixed;
    std::string t =
        (std::filesystem::temp_directory_path() / "visa-fuzz-submission-XXXXXX").string();
    if (mkdtemp(t.data()) == nullptr) std::abort();
    f->dir = t;
    visa::sim::TablesBuilder b(11);
    b.SetRig(visa::sim::RealCameraRig(), visa::sim::RealLidarPose());
    const std::string scene = b.AddScene("scene-0001");
    for (int i = 0; i < 3; ++i) {
      f->tokens[i] = b.AddSample(scene, 1000000 + 500000 * i, visa::nuscenes::Pose());
    }
    if (!b.Write(t, "v1.0-fuzz").ok()) std::abort();
    auto ds = visa::nuscenes::LoadDataset({t, "v1.0-fuzz"});
    if (!ds.ok()) std::abort();
    f->ds = std::move(*ds);
    return f;
  }();
  return *w;
}

std::string Substituted(std::string_view in, const Fixed& w) {
  std::string out;
  out.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    if (in[i] == '@' && i + 1 < in.size() && in[i + 1] >= '0' && in[i + 1] <= '2') {
      out += w.tokens[in[i + 1] - '0'];
      ++i;
    } else {
      out += in[i];
    }
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const Fixed& w = World();
  const auto kind = (data[0] & 1) ? visa::tracks::SubmissionKind::kTracking
                                  : visa::tracks::SubmissionKind::kDetection;
  const std::string path = w.dir + "/results.json";
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      << Substituted(std::string_view(reinterpret_cast<const char*>(data) + 1, size - 1), w);
  visa::StatusOr<visa::tracks::Submission> s = visa::tracks::ReadSubmission(path, kind, *w.ds);
  if (!s.ok()) {
    Check(s.status().message().find(path) != std::string::npos);
    return 0;
  }
  const std::string text = visa::tracks::SubmissionText(*s, *w.ds);
  const std::string again_path = w.dir + "/again.json";
  std::ofstream(again_path, std::ios::binary | std::ios::trunc) << text;
  visa::StatusOr<visa::tracks::Submission> again =
      visa::tracks::ReadSubmission(again_path, kind, *w.ds);
  Check(again.ok());
  Check(visa::tracks::SubmissionText(*again, *w.ds) == text);
  return 0;
}
