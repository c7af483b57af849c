// `visa_gen_dataset` and `visa extract` as a user runs them, including a SIGKILL mid-run.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "core/taxonomy.h"
#include "core/view_key.h"
#include "extract/crop_extractor.h"
#include "nuscenes/reader.h"
#include "tests/tooling/hostile_images.h"
#include "tests/tooling/subprocess.h"

namespace {

using visa::testing::Child;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;

std::string Generate(int scenes, int samples) {
  std::string root = MakeTempDir("e2e-nus");
  auto r =
      RunProcess({GEN_BIN, "--out", root, "--scenes", std::to_string(scenes), "--val-scenes", "1",
                  "--samples-per-scene", std::to_string(samples), "--seed", "2", "--no-occupancy"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return root;
}

size_t Lines(const std::string& path) {
  std::string t = ReadFile(path);
  return static_cast<size_t>(std::count(t.begin(), t.end(), '\n'));
}

TEST(ExtractE2e, ExtractsTheTrainSplitAndResumes) {
  const std::string root = Generate(3, 4);
  const std::string out = MakeTempDir("e2e-out");
  auto r = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--version", "v1.0-trainval",
                       "--split", "train", "--out", out, "--threads", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("extract"), std::string::npos);  // progress on stderr
  auto m = visa::extract::ReadManifest(out + "/manifest.jsonl");
  ASSERT_TRUE(m.ok());
  ASSERT_GT(m->size(), 10u);
  std::set<std::string> scenes, keys;
  for (const auto& c : *m) {
    scenes.insert(c.scene_name);
    keys.insert(c.audit_key);
    EXPECT_TRUE(std::filesystem::exists(out + "/" + c.image_path));
  }
  EXPECT_EQ(scenes, (std::set<std::string>{"scene-0001", "scene-0002"}));  // scene-0003 is val
  EXPECT_EQ(keys.size(), m->size());
  auto again =
      RunProcess({VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out", out});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("0 crops written, " + std::to_string(m->size()) + " already there"),
            std::string::npos)
      << again.out;
  // Other selection settings into the same directory are refused.
  auto other = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out",
                           out, "--select", "largest"});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_NE(other.err.find("other settings"), std::string::npos) << other.err;
}

// A run that fails before its first crop leaves no settings that refuse the corrected command
// (nor does such a folder from before); a real mismatch names only the setting that differs.
TEST(ExtractE2e, AFailedFirstRunBindsNoSettingsAndAMismatchNamesTheSetting) {
  const std::string root = Generate(3, 2);
  const std::string out = MakeTempDir("e2e-out-fail");
  auto failed = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--version", "v1.0-mini",
                            "--split", "mini_train", "--out", out});
  ASSERT_NE(failed.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(out + "/extract.json"));
  auto fixed = RunProcess(
      {VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out", out, "--seed", "4"});
  ASSERT_EQ(fixed.exit_code, 0) << fixed.err;
  EXPECT_TRUE(std::filesystem::exists(out + "/extract.json"));
  auto other = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out",
                           out, "--seed", "4", "--select", "largest"});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_NE(other.err.find("other settings (--select \"best\" there, \"largest\" here)"),
            std::string::npos)
      << other.err;
  EXPECT_EQ(other.err.find("occlusion"), std::string::npos) << "only what differs: " << other.err;
  // Settings left by a failed run of an older build, with no crop: they bind nothing.
  const std::string stale = MakeTempDir("e2e-out-stale");
  std::ofstream(stale + "/extract.json") << R"({"version": "v1.0-mini", "select": "random"})";
  auto resumed =
      RunProcess({VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out", stale});
  EXPECT_EQ(resumed.exit_code, 0) << resumed.err;
  std::filesystem::remove_all(root);
  std::filesystem::remove_all(out);
  std::filesystem::remove_all(stale);
}

TEST(ExtractE2e, SurvivesSigkill) {
  const std::string root = Generate(5, 6);
  const std::string out = MakeTempDir("e2e-kill");
  const std::vector<std::string> cmd = {VISA_BIN, "extract", "--dataroot", root,        "--split",
                                        "train",  "--out",   out,          "--threads", "1"};
  Child c = Child::Start(cmd);
  const std::string manifest = out + "/manifest.jsonl";
  for (int i = 0; i < 2000 && Lines(manifest) < 3 && c.running(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  c.Kill(SIGKILL);
  c.Wait();
  const size_t before = Lines(manifest);
  auto r = RunProcess(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto m = visa::extract::ReadManifest(manifest);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  std::set<std::string> keys;
  for (const auto& rec : *m) keys.insert(rec.audit_key);
  EXPECT_EQ(keys.size(), m->size());  // nothing twice
  EXPECT_GE(m->size(), before);
  // The same as a clean run.
  const std::string clean = MakeTempDir("e2e-clean");
  std::vector<std::string> cmd2 = cmd;
  cmd2[7] = clean;
  ASSERT_EQ(RunProcess(cmd2).exit_code, 0);
  auto m2 = visa::extract::ReadManifest(clean + "/manifest.jsonl");
  ASSERT_TRUE(m2.ok());
  EXPECT_EQ(m2->size(), m->size());
}

// The source images of two views of a clean run's manifest: one deleted, one whose header
// says 30000x30000. Each view is skipped with a warning naming its file, counted in the
// summary; every other crop is written; the lying header costs no decode (peak memory of the
// run stays far below the 2.7 GB a 30000x30000 decode takes); a rerun resumes.
TEST(ExtractE2e, AMissingOrLyingSourceImageSkipsItsViewWithAWarning) {
  const std::string root = Generate(3, 4);
  const std::string clean = MakeTempDir("e2e-clean-views");
  const std::vector<std::string> args = {"extract", "--dataroot", root, "--split",
                                         "train",   "--threads",  "2"};
  auto run = [&](const std::string& out) {
    std::vector<std::string> argv = {VISA_BIN};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.insert(argv.end(), {"--out", out});
    return RunProcess(argv);
  };
  ASSERT_EQ(run(clean).exit_code, 0);
  auto all = visa::extract::ReadManifest(clean + "/manifest.jsonl");
  ASSERT_TRUE(all.ok());
  // The file of each (sample, camera) view, from the tables.
  auto ds = visa::nuscenes::LoadDataset({root, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  std::map<std::pair<std::string, std::string>, std::string> file_of;
  for (const auto& sd : (*ds)->sample_data()) {
    file_of[{(*ds)->samples()[sd.sample].token.Hex(), std::string(ChannelName(sd.channel))}] =
        sd.filename;
  }
  std::map<std::string, int> crops_of_file;
  for (const auto& c : *all) ++crops_of_file[file_of.at({c.sample_token, c.camera})];
  ASSERT_GE(crops_of_file.size(), 3u);
  const std::string missing = crops_of_file.begin()->first;
  const std::string lying = std::next(crops_of_file.begin())->first;
  const int skipped = crops_of_file[missing] + crops_of_file[lying];
  const std::string missing_bytes = ReadFile(root + "/" + missing);
  std::filesystem::remove(root + "/" + missing);
  const std::string real = ReadFile(root + "/" + lying);
  std::ofstream(root + "/" + lying, std::ios::binary | std::ios::trunc)
      << visa::testing::JpegClaimingSize(real, 30000, 30000);

  const std::string out = MakeTempDir("e2e-bad-views");
  auto r = run(out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("visa extract: warning: skipped the view " + missing), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("no such file"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("visa extract: warning: skipped the view " + lying), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("30000x30000 by its header, its sample_data says 1600x900"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find(std::to_string(all->size() - skipped) + " crops written"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("2 views skipped (" + std::to_string(skipped) + " crops"), std::string::npos)
      << r.out;
  rusage ru{};
  getrusage(RUSAGE_CHILDREN, &ru);
  EXPECT_LT(ru.ru_maxrss, 1 << 20) << "KiB: a child decoded the 30000x30000 header";
  // A rerun: the written crops are there, the two views warned about again; once the files
  // are back, the rest is written.
  auto again = run(out);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("0 crops written, " + std::to_string(all->size() - skipped) +
                           " already there"),
            std::string::npos)
      << again.out;
  EXPECT_NE(again.out.find("2 views skipped"), std::string::npos) << again.out;
  std::ofstream(root + "/" + lying, std::ios::binary | std::ios::trunc) << real;
  std::ofstream(root + "/" + missing, std::ios::binary) << missing_bytes;
  auto fixed = run(out);
  ASSERT_EQ(fixed.exit_code, 0) << fixed.err;
  EXPECT_NE(fixed.out.find(std::to_string(skipped) + " crops written"), std::string::npos)
      << fixed.out;
  EXPECT_EQ(fixed.out.find("skipped"), std::string::npos) << fixed.out;
  auto m = visa::extract::ReadManifest(out + "/manifest.jsonl");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->size(), all->size());
}

// --views K: view 0 of every track is the default run's crop (same record, same file bytes);
// views 1..K-1 follow the track's order, each from another camera image, each with its own
// file; a rerun with the same K writes nothing, a rerun of a K = 1 directory with a larger K
// adds only the further views, a smaller K is refused.
TEST(ExtractE2e, ViewsAddTheNextBestViewsOfEachTrack) {
  const std::string root = Generate(3, 4);
  const std::string one = MakeTempDir("e2e-views1"), three = MakeTempDir("e2e-views3");
  auto extract = [&](const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> argv = {VISA_BIN,  "extract", "--dataroot", root,
                                     "--split", "train",   "--out",      out};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return RunProcess(argv);
  };
  ASSERT_EQ(extract(one, {}).exit_code, 0);
  auto r3 = extract(three, {"--views", "3"});
  ASSERT_EQ(r3.exit_code, 0) << r3.err;
  const std::string text1 = ReadFile(one + "/manifest.jsonl");
  EXPECT_EQ(text1.find("view_rank"), std::string::npos);  // K = 1 writes today's records
  EXPECT_EQ(text1.find("priority"), std::string::npos);
  EXPECT_EQ(ReadFile(one + "/extract.json").find("views"), std::string::npos);
  auto m1 = visa::extract::ReadManifest(one + "/manifest.jsonl");
  auto m3 = visa::extract::ReadManifest(three + "/manifest.jsonl");
  ASSERT_TRUE(m1.ok() && m3.ok());
  std::map<std::string, visa::CropRecord> first;
  for (const auto& c : *m1) first[c.audit_key] = c;
  std::map<std::string, std::vector<visa::CropRecord>> views;  // instance key -> by rank
  for (const auto& c : *m3) {
    ASSERT_TRUE(visa::CheckViewFields(c).ok()) << visa::CheckViewFields(c).ToString();
    auto& v = views[visa::InstanceKeyOf(c)];
    if (v.size() <= static_cast<size_t>(c.view_rank)) v.resize(c.view_rank + 1);
    v[c.view_rank] = c;
    EXPECT_TRUE(std::filesystem::exists(three + "/" + c.image_path)) << c.image_path;
  }
  ASSERT_EQ(views.size(), first.size());
  size_t deeper = 0;
  for (const auto& [key, v] : views) {
    ASSERT_TRUE(first.count(key)) << key;
    ASSERT_LE(v.size(), 3u);
    EXPECT_EQ(v[0], first[key]) << "view 0 differs from the K = 1 crop of " << key;
    EXPECT_EQ(ReadFile(three + "/" + v[0].image_path), ReadFile(one + "/" + v[0].image_path));
    std::set<std::pair<std::string, std::string>> images;
    std::set<std::string> files;
    for (size_t k = 0; k < v.size(); ++k) {
      ASSERT_EQ(v[k].view_rank, static_cast<int>(k)) << key << ": a rank is missing";
      EXPECT_EQ(v[k].audit_key, visa::ViewKey(key, static_cast<int>(k)));
      EXPECT_EQ(v[k].instance_token, key);
      EXPECT_TRUE(images.insert({v[k].sample_token, v[k].camera}).second)
          << key << ": two views of one camera image";
      EXPECT_TRUE(files.insert(v[k].image_path).second);
      // Ranked: an unoccluded view never follows an occluded one.
      if (k > 0) {
        EXPECT_LE(v[k - 1].occluded, v[k].occluded) << key;
      }
    }
    if (v.size() > 1) ++deeper;
  }
  EXPECT_GT(deeper, first.size() / 2) << "most tracks of 4 frames have a second view";
  // The same K again: nothing to do.
  auto again = extract(three, {"--views", "3"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("0 crops written, " + std::to_string(m3->size()) + " already there, " +
                           std::to_string(m3->size()) + " crops of " +
                           std::to_string(first.size()) + " objects"),
            std::string::npos)
      << again.out;
  // A larger K over the K = 1 directory: only the further views, the same as a fresh run.
  auto grow = extract(one, {"--views", "3"});
  ASSERT_EQ(grow.exit_code, 0) << grow.err;
  EXPECT_NE(grow.out.find(std::to_string(m3->size() - m1->size()) + " crops written, " +
                          std::to_string(m1->size()) + " already there"),
            std::string::npos)
      << grow.out;
  auto grown = visa::extract::ReadManifest(one + "/manifest.jsonl");
  ASSERT_TRUE(grown.ok());
  std::map<std::string, visa::CropRecord> a, b;
  for (const auto& c : *grown) a[c.audit_key] = c;
  for (const auto& c : *m3) b[c.audit_key] = c;
  EXPECT_EQ(a, b);
  // A smaller K cannot take views back; bad values name the flag.
  auto shrink = extract(three, {"--views", "2"});
  EXPECT_EQ(shrink.exit_code, 1);
  EXPECT_NE(shrink.err.find("holds up to 3 views per track"), std::string::npos) << shrink.err;
  for (const char* bad : {"0", "9"}) {
    auto r = extract(MakeTempDir("e2e-views-bad"), {"--views", bad});
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("--views must be in 1..8"), std::string::npos) << r.err;
  }
}

// --priority rare-first: the crops of the paper's six rare classes carry priority 1, every
// other crop none; the choice is a setting of the directory.
TEST(ExtractE2e, RareFirstGivesTheRareClassesPriority) {
  const std::string root = Generate(3, 4);
  const std::string out = MakeTempDir("e2e-rare");
  auto r = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out", out,
                       "--priority", "rare-first", "--views", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto m = visa::extract::ReadManifest(out + "/manifest.jsonl");
  ASSERT_TRUE(m.ok());
  size_t rare = 0;
  for (const auto& c : *m) {
    ASSERT_TRUE(c.annotation_class.has_value());
    const bool is_rare = visa::IsRare(*c.annotation_class);
    EXPECT_EQ(c.priority, is_rare ? 1 : 0) << c.audit_key;
    rare += is_rare;
  }
  EXPECT_GT(rare, 0u);
  EXPECT_LT(rare, m->size());
  auto other = RunProcess(
      {VISA_BIN, "extract", "--dataroot", root, "--split", "train", "--out", out, "--views", "2"});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_NE(other.err.find("other settings"), std::string::npos) << other.err;
  auto bad = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--out", MakeTempDir("e2e-rb"),
                         "--priority", "rare"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--priority"), std::string::npos) << bad.err;
}

TEST(ExtractE2e, BadFlagsNameTheFlag) {
  const std::string root = Generate(2, 2);
  const std::string out = MakeTempDir("e2e-bad");
  auto sel = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--out", out, "--select", "x"});
  EXPECT_EQ(sel.exit_code, 2);
  EXPECT_NE(sel.err.find("--select"), std::string::npos) << sel.err;
  auto split = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--out", out, "--split", "x"});
  EXPECT_EQ(split.exit_code, 2);
  EXPECT_NE(split.err.find("--split"), std::string::npos) << split.err;
  auto dr = RunProcess({VISA_BIN, "extract", "--dataroot", root + "/nope", "--out", out});
  EXPECT_EQ(dr.exit_code, 2);
  EXPECT_NE(dr.err.find("--dataroot"), std::string::npos) << dr.err;
  auto ver =
      RunProcess({VISA_BIN, "extract", "--dataroot", root, "--version", "v1.0-mini", "--out", out});
  EXPECT_EQ(ver.exit_code, 1);
  EXPECT_NE(ver.err.find("v1.0-mini"), std::string::npos) << ver.err;
  auto scenes = RunProcess(
      {VISA_BIN, "extract", "--dataroot", root, "--scenes", out + "/none.txt", "--out", out});
  EXPECT_EQ(scenes.exit_code, 2);
  EXPECT_NE(scenes.err.find("--scenes"), std::string::npos) << scenes.err;
  auto help = RunProcess({VISA_BIN, "extract", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Example:"), std::string::npos);
  auto gen = RunProcess({GEN_BIN, "--out", out + "/g", "--scenes", "0"});
  EXPECT_EQ(gen.exit_code, 1);
  EXPECT_NE(gen.err.find("scenes"), std::string::npos) << gen.err;
}

}  // namespace
