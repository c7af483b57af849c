#include "trainer/audit_match.h"

#include <gtest/gtest.h>

#include <map>

namespace visa::trainer {
namespace {

AuditRecord Record(const std::string& key, const std::string& sample, int frame_index,
                   AuditStatus status = AuditStatus::kValid) {
  AuditRecord r;
  r.crop.audit_key = key;
  r.crop.scene_token = "scene-1";
  r.crop.sample_token = sample;
  r.crop.frame_index = frame_index;
  r.status = status;
  r.audit.cls = ObjectClass::kCar;
  return r;
}

struct Bank {
  std::map<std::string, AuditRecord> records;
  void Add(AuditRecord r) { records[r.key()] = std::move(r); }
  AuditLookup Lookup() const {
    return [this](const std::string& k) -> const AuditRecord* {
      auto it = records.find(k);
      return it == records.end() ? nullptr : &it->second;
    };
  }
};

Frame MakeFrame(const std::string& sample, int index) {
  Frame f;
  f.scene_token = "scene-1";
  f.sample_token = sample;
  f.frame_index = index;
  f.boxes.push_back({"inst-a", 0, ObjectClass::kCar, {}});
  f.boxes.push_back({"", 1, ObjectClass::kCar, {}});
  return f;
}

TEST(AuditMatchTest, InstanceTokenElseSceneFrameBox) {
  Frame f = MakeFrame("s3", 3);
  EXPECT_EQ(AuditKeyOf(f, f.boxes[0]), "inst-a");
  EXPECT_EQ(AuditKeyOf(f, f.boxes[1]), "scene-1/3/1");
  Bank bank;
  bank.Add(Record("inst-a", "s0", 0));
  bank.Add(Record("scene-1/3/1", "s3", 3));
  VisaOptions o;
  EXPECT_EQ(MatchAudit(f, f.boxes[0], bank.Lookup(), o), &bank.records["inst-a"]);
  EXPECT_EQ(MatchAudit(f, f.boxes[1], bank.Lookup(), o), &bank.records["scene-1/3/1"]);
  Frame other = MakeFrame("s4", 4);
  EXPECT_EQ(MatchAudit(other, other.boxes[1], bank.Lookup(), o), nullptr);  // "scene-1/4/1"
}

TEST(AuditMatchTest, TrackBroadcastAppliesAnInstanceAuditToEveryFrame) {
  Bank bank;
  bank.Add(Record("inst-a", "s0", 0));
  VisaOptions o;
  for (int t = 0; t < 5; ++t) {
    Frame f = MakeFrame("s" + std::to_string(t), t);
    EXPECT_NE(MatchAudit(f, f.boxes[0], bank.Lookup(), o), nullptr) << t;
  }
  o.track_broadcast = false;
  for (int t = 0; t < 5; ++t) {
    Frame f = MakeFrame("s" + std::to_string(t), t);
    EXPECT_EQ(MatchAudit(f, f.boxes[0], bank.Lookup(), o) != nullptr, t == 0) << t;
  }
  // Without sample tokens the scene and frame index decide.
  Frame f = MakeFrame("", 0);
  bank.records["inst-a"].crop.sample_token = "";
  EXPECT_NE(MatchAudit(f, f.boxes[0], bank.Lookup(), o), nullptr);
  f.frame_index = 1;
  EXPECT_EQ(MatchAudit(f, f.boxes[0], bank.Lookup(), o), nullptr);
}

TEST(AuditMatchTest, UnusableRecordsAreNotMatched) {
  Frame f = MakeFrame("s0", 0);
  VisaOptions o;
  for (AuditStatus st : {AuditStatus::kInvalid, AuditStatus::kFailed}) {
    Bank bank;
    bank.Add(Record("inst-a", "s0", 0, st));
    EXPECT_EQ(MatchAudit(f, f.boxes[0], bank.Lookup(), o), nullptr);
  }
  Bank bank;
  bank.Add(Record("inst-a", "s0", 0, AuditStatus::kRepaired));
  EXPECT_NE(MatchAudit(f, f.boxes[0], bank.Lookup(), o), nullptr);
  EXPECT_EQ(MatchAudit(f, f.boxes[0], AuditLookup(), o), nullptr);
}

}  // namespace
}  // namespace visa::trainer
