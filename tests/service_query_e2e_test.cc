// The query side of a real `visa serve` process over loopback gRPC: audits stored in a real
// bank are read back through GetAudit, BatchGetAudits, ListAudits and GetStats; SubmitCrops
// queues real JPEG crops; and the auth and bad-input matrices assert each status code.
#include <grpcpp/grpcpp.h>
#include <grpcpp/impl/rpc_method.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "proto_convert/proto_convert.h"
#include "server/version_info.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "visa/v1/audit_service.grpc.pb.h"
#include "visa/v1/version.grpc.pb.h"

namespace visa::testing {
namespace {

constexpr int kCrops = 40;
constexpr int kAudited = 30;

class ServiceQueryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("service_query"));
    crops_ = new std::vector<CropRecord>(WriteCropDataset(*dir_, kCrops));
    audits_ = new std::vector<AuditRecord>();
    {
      storage::BankOptions o;
      o.create_shards = 2;
      auto bank = storage::Bank::Open(*dir_ + "/bank", o);
      ASSERT_TRUE(bank.ok()) << bank.status().ToString();
      for (int i = 0; i < kAudited; ++i) audits_->push_back(storage::SampleAudit((*crops_)[i], i));
      ASSERT_TRUE((*bank)->CommitAudits(*audits_).ok());
    }
    server_ = new ServerProcess(ServerProcess::Start(
        *dir_, {"--limits-max-image-bytes", "200000", "--limits-max-message-bytes", "400000",
                "--limits-max-batch-keys", "100"}));
  }
  static void TearDownTestSuite() {
    delete server_;
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete crops_;
    delete audits_;
  }
  static std::string* dir_;
  static std::vector<CropRecord>* crops_;
  static std::vector<AuditRecord>* audits_;
  static ServerProcess* server_;
};
std::string* ServiceQueryTest::dir_;
std::vector<CropRecord>* ServiceQueryTest::crops_;
std::vector<AuditRecord>* ServiceQueryTest::audits_;
ServerProcess* ServiceQueryTest::server_;

std::string ImageOf(const std::string& dir, const CropRecord& c) {
  return ReadFile(dir + "/" + c.image_path);
}

TEST_F(ServiceQueryTest, GetAuditReturnsTheStoredRecordExactly) {
  auto c = server_->Client(TestRole::kReader);
  for (int i : {0, 7, kAudited - 1}) {
    StatusOr<AuditRecord> r = c->GetAudit((*audits_)[i].key());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(*r, (*audits_)[i]);
  }
  StatusOr<AuditRecord> missing = c->GetAudit((*crops_)[kAudited].audit_key);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

// MetaService/GetVersion names the build serving: the same text `visa version` of that binary
// prints, with a real revision and real library versions (this tree is a git checkout).
TEST_F(ServiceQueryTest, GetVersionNamesTheServingBuild) {
  auto channel = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
  auto meta = v1::MetaService::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + TokenOf(TestRole::kReader));
  v1::GetVersionResponse resp;
  grpc::Status s = meta->GetVersion(&ctx, v1::GetVersionRequest(), &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  const v1::VersionInfo& v = resp.version_info();
  RunResult printed = RunProcess({VISA_BIN, "version"});
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  EXPECT_EQ(server::VersionText(v), printed.out);
  EXPECT_NE(v.git_revision(), "unknown");
  EXPECT_EQ(v.git_revision().size(), 12u);
  EXPECT_EQ(v.sqlite_version().substr(0, 2), "3.");
  EXPECT_FALSE(v.grpc_version().empty());
  EXPECT_FALSE(v.opencv_version().empty());
  EXPECT_FALSE(v.curl_version().empty());
}

TEST_F(ServiceQueryTest, BatchGetKeepsRequestOrderAndNamesMissingKeys) {
  auto c = server_->Client(TestRole::kReader);
  std::vector<std::string> keys;
  std::vector<std::string> want_found, want_missing;
  std::mt19937 rng(7);
  for (int i = 0; i < 64; ++i) {
    int k = static_cast<int>(rng() % kCrops);
    keys.push_back((*crops_)[k].audit_key);
    (k < kAudited ? want_found : want_missing).push_back(keys.back());
  }
  keys.push_back("never-submitted-key");
  want_missing.push_back("never-submitted-key");
  StatusOr<client::AuditBatch> b = c->BatchGetAudits(keys);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(b->found.size(), want_found.size());
  for (size_t i = 0; i < want_found.size(); ++i) EXPECT_EQ(b->found[i].key(), want_found[i]);
  EXPECT_EQ(b->missing, want_missing);
}

// The training view through every read RPC: each record is the stored one with only the
// fields trainers read (proto_convert/audit_view.h), the same from BatchGetAudits (cache miss and
// hit), GetAudit and ListAudits.
TEST_F(ServiceQueryTest, TheTrainingViewCarriesWhatTrainersReadThroughEveryRead) {
  auto c = server_->Client(TestRole::kReader);
  auto in_view = [](const AuditRecord& r) { return InView(r, v1::AUDIT_VIEW_TRAINING); };
  std::map<std::string, AuditRecord> want;
  std::vector<std::string> keys;
  for (int i = 0; i < 20; ++i) {
    const AuditRecord& r = (*audits_)[i];
    keys.push_back(r.key());
    want[r.key()] = in_view(r);
    EXPECT_FALSE(r.raw_response.empty());
    EXPECT_TRUE(want[r.key()].raw_response.empty());
  }
  for (int round = 0; round < 2; ++round) {
    StatusOr<client::AuditBatch> b = c->BatchGetAudits(keys, v1::AUDIT_VIEW_TRAINING);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    ASSERT_EQ(b->found.size(), keys.size());
    for (const AuditRecord& r : b->found) EXPECT_EQ(r, want[r.key()]) << r.key();
  }
  StatusOr<AuditRecord> one = c->GetAudit(keys[4], v1::AUDIT_VIEW_TRAINING);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  EXPECT_EQ(*one, want[keys[4]]);
  // The full view is still the stored record.
  StatusOr<client::AuditBatch> full = c->BatchGetAudits({keys[0]});
  ASSERT_TRUE(full.ok());
  ASSERT_EQ(full->found.size(), 1u);
  EXPECT_EQ(full->found[0], (*audits_)[0]);
  // ListAudits: the training view of each page is the full view's records in that view.
  std::map<std::string, AuditRecord> listed_full;
  v1::ListAuditsRequest req;
  ASSERT_TRUE(c->ListAudits(req, [&](const AuditRecord& r) {
                 listed_full[r.key()] = r;
                 return true;
               }).ok());
  req.set_view(v1::AUDIT_VIEW_TRAINING);
  size_t listed = 0;
  ASSERT_TRUE(c->ListAudits(req, [&](const AuditRecord& r) {
                 auto it = listed_full.find(r.key());
                 EXPECT_NE(it, listed_full.end()) << r.key();
                 if (it != listed_full.end()) {
                   EXPECT_EQ(r, in_view(it->second)) << r.key();
                 }
                 ++listed;
                 return true;
               }).ok());
  EXPECT_EQ(listed, listed_full.size());
  EXPECT_GE(listed, keys.size());
}

// The server's BatchGetAudits cache follows the bank: a record replaced by another process (this
// test process, on the same bank files) is served within a few change-stamp periods, and the
// same record stays exact through repeated (cached) calls.
TEST_F(ServiceQueryTest, BatchGetFollowsAWriteByAnotherProcess) {
  auto c = server_->Client(TestRole::kReader);
  const AuditRecord original = (*audits_)[3];
  auto served = [&]() -> std::optional<AuditRecord> {
    StatusOr<client::AuditBatch> b = c->BatchGetAudits({original.key()});
    if (!b.ok() || b->found.size() != 1) return std::nullopt;
    return b->found[0];
  };
  for (int i = 0; i < 3; ++i) EXPECT_EQ(served(), original);  // the first fills the cache
  auto replace_and_wait = [&](const AuditRecord& r) {
    {
      auto bank = storage::Bank::Open(*dir_ + "/bank", storage::BankOptions());
      ASSERT_TRUE(bank.ok()) << bank.status().ToString();
      ASSERT_TRUE((*bank)->PutAudits({r}, storage::ConflictPolicy::kReplace).ok());
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    std::optional<AuditRecord> got = served();
    while (got != r && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      got = served();
    }
    EXPECT_EQ(got, r);
  };
  AuditRecord changed = original;
  changed.raw_response = "re-audited by another process";
  replace_and_wait(changed);
  replace_and_wait(original);  // the other tests expect the stored records
}

TEST_F(ServiceQueryTest, ListAuditsPagesFiltersAndResumes) {
  auto c = server_->Client(TestRole::kReader);
  std::vector<std::string> all;
  v1::ListAuditsRequest req;
  req.set_page_size(7);
  ASSERT_TRUE(c->ListAudits(req, [&](const AuditRecord& r) {
                 all.push_back(r.key());
                 return true;
               }).ok());
  std::vector<std::string> want;
  for (const AuditRecord& a : *audits_) want.push_back(a.key());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(all, want);

  // Stop after 10 via limit, then resume from the token: the rest, nothing twice.
  std::vector<std::string> first, rest;
  std::string token;
  req.set_limit(10);
  ASSERT_TRUE(c->ListAudits(
                   req,
                   [&](const AuditRecord& r) {
                     first.push_back(r.key());
                     return true;
                   },
                   &token)
                  .ok());
  ASSERT_EQ(first.size(), 10u);
  ASSERT_FALSE(token.empty());
  req.set_limit(0);
  req.set_page_token(token);
  ASSERT_TRUE(c->ListAudits(req, [&](const AuditRecord& r) {
                 rest.push_back(r.key());
                 return true;
               }).ok());
  first.insert(first.end(), rest.begin(), rest.end());
  EXPECT_EQ(first, want);

  // Filters: scene, status, audited class.
  auto count = [&](v1::ListAuditsRequest r) {
    int n = 0;
    EXPECT_TRUE(c->ListAudits(r, [&](const AuditRecord&) { return ++n, true; }).ok());
    return n;
  };
  int scene0 = 0, repaired = 0, cars = 0;
  for (const AuditRecord& a : *audits_) {
    scene0 += a.crop.scene_token == "scene0";
    repaired += a.status == AuditStatus::kRepaired;
    cars += a.audit.cls == ObjectClass::kCar;
  }
  v1::ListAuditsRequest f;
  f.set_scene_token("scene0");
  EXPECT_EQ(count(f), scene0);
  f.Clear();
  f.set_status(v1::AUDIT_STATUS_REPAIRED);
  EXPECT_EQ(count(f), repaired);
  f.Clear();
  f.set_object_class(v1::OBJECT_CLASS_CAR);
  EXPECT_EQ(count(f), cars);
  ASSERT_GT(cars, 0);
}

TEST_F(ServiceQueryTest, StatsCountTheBank) {
  auto c = server_->Client(TestRole::kReader);
  StatusOr<v1::GetStatsResponse> s = c->GetStats();
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->audited_instances(), kAudited);
  int repaired = 0;
  for (const AuditRecord& a : *audits_) repaired += a.status == AuditStatus::kRepaired;
  EXPECT_EQ(s->repaired(), repaired);
  EXPECT_EQ(s->valid(), kAudited - repaired);
  EXPECT_DOUBLE_EQ(s->parse_valid_rate(), 1.0);
  EXPECT_EQ(s->classes_size(), kNumObjectClasses);
  EXPECT_DOUBLE_EQ(s->overall().top1_rate(), 1.0);  // the sample audits agree
}

TEST_F(ServiceQueryTest, SubmitQueuesOnceAndResubmittingChangesNothing) {
  auto w = server_->Client(TestRole::kWriter);
  auto submit = [&](int from, int to) {
    auto s = w->StartSubmit(std::chrono::seconds(30));
    for (int i = from; i < to; ++i) {
      EXPECT_TRUE(s->Write((*crops_)[i], ImageOf(*dir_, (*crops_)[i])));
    }
    return s->Finish();
  };
  StatusOr<v1::Progress> before = w->GetProgress();
  ASSERT_TRUE(before.ok());
  StatusOr<v1::SubmitCropsResponse> first = submit(kAudited, kCrops);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_EQ(first->received(), kCrops - kAudited);
  EXPECT_EQ(first->accepted() + first->already_known(), kCrops - kAudited);
  EXPECT_EQ(first->rejected(), 0);
  StatusOr<v1::SubmitCropsResponse> again = submit(kAudited, kCrops);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->accepted(), 0);
  EXPECT_EQ(again->already_known(), kCrops - kAudited);
  // Audited crops are known too: nothing is queued again.
  StatusOr<v1::SubmitCropsResponse> done = submit(0, 5);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->already_known(), 5);
  StatusOr<v1::Progress> p = w->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->pending(), kCrops - kAudited);
  EXPECT_EQ(p->done(), kAudited);
  EXPECT_EQ(p->total(), kCrops);
  // The audited record did not change.
  StatusOr<AuditRecord> r = w->GetAudit((*audits_)[0].key());
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, (*audits_)[0]);
}

TEST_F(ServiceQueryTest, HealthServesTheServerAndTheAuditService) {
  auto c = server_->Client(TestRole::kReader);
  EXPECT_EQ(c->HealthCheck("").value(), "SERVING");
  EXPECT_EQ(c->HealthCheck("visa.v1.AuditService").value(), "SERVING");
  EXPECT_EQ(c->HealthCheck("no.such.Service").status().code(), StatusCode::kNotFound);
}

TEST_F(ServiceQueryTest, DeadlinesAreHonoured) {
  auto c = server_->Client(TestRole::kReader);
  grpc::ClientContext ctx;
  c->PrepareContext(&ctx, std::chrono::milliseconds(300));
  v1::WatchProgressRequest req;
  req.set_interval_ms(100);
  auto reader = c->stub()->WatchProgress(&ctx, req);
  v1::WatchProgressResponse p;
  int n = 0;
  auto start = std::chrono::steady_clock::now();
  while (reader->Read(&p)) ++n;
  grpc::Status s = reader->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_GE(n, 1);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
}

// ---- the auth matrix: every RPC x no token / reader / writer / admin. Health (Check, Watch)
// needs no token (needed = kNone): a Kubernetes grpc readiness probe sends no headers; every
// other RPC needs its role.

struct Stubs {
  v1::AuditService::Stub* audit;
  grpc::health::v1::Health::Stub* health;
  v1::MetaService::Stub* meta;
};
using Call = std::function<grpc::Status(const Stubs&, grpc::ClientContext*)>;

struct RpcCase {
  const char* name;
  TestRole needed;
  grpc::StatusCode when_allowed;  // what an allowed caller gets from this server
  Call call;
};

std::vector<RpcCase> RpcCases(const std::string& dir, const std::vector<CropRecord>& crops) {
  CropRecord crop = crops[0];
  std::string image = ReadFile(dir + "/" + crop.image_path);
  std::string key = crops[0].audit_key;
  auto finish_stream = [](auto reader, auto* msg) {
    reader->Read(msg);
    return reader->Finish();
  };
  return {
      {"SubmitCrops", TestRole::kWriter, grpc::StatusCode::OK,
       [crop, image](const Stubs& st, grpc::ClientContext* ctx) {
         v1::SubmitCropsResponse sum;
         auto w = st.audit->SubmitCrops(ctx, &sum);
         v1::SubmitCropsRequest c;
         proto_convert::ToProto(crop, c.mutable_record());
         c.set_image(image);
         w->Write(c);
         w->WritesDone();
         return w->Finish();
       }},
      {"GetProgress", TestRole::kReader, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::GetProgressResponse p;
         return st.audit->GetProgress(ctx, v1::GetProgressRequest(), &p);
       }},
      {"WatchProgress", TestRole::kReader, grpc::StatusCode::DEADLINE_EXCEEDED,
       [finish_stream](const Stubs& st, grpc::ClientContext* ctx) {
         v1::WatchProgressResponse p;
         return finish_stream(st.audit->WatchProgress(ctx, v1::WatchProgressRequest()), &p);
       }},
      {"GetAudit", TestRole::kReader, grpc::StatusCode::OK,
       [key](const Stubs& st, grpc::ClientContext* ctx) {
         v1::GetAuditRequest r;
         r.set_audit_key(key);
         v1::GetAuditResponse out;
         return st.audit->GetAudit(ctx, r, &out);
       }},
      {"BatchGetAudits", TestRole::kReader, grpc::StatusCode::OK,
       [key](const Stubs& st, grpc::ClientContext* ctx) {
         v1::BatchGetAuditsRequest r;
         r.add_audit_keys(key);
         v1::BatchGetAuditsResponse out;
         return st.audit->BatchGetAudits(ctx, r, &out);
       }},
      {"ListAudits", TestRole::kReader, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::ListAuditsRequest r;
         r.set_limit(1);
         v1::ListAuditsResponse p;
         auto reader = st.audit->ListAudits(ctx, r);
         while (reader->Read(&p)) {
         }
         return reader->Finish();
       }},
      {"GetStats", TestRole::kReader, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::GetStatsResponse out;
         return st.audit->GetStats(ctx, v1::GetStatsRequest(), &out);
       }},
      {"Pause", TestRole::kAdmin, grpc::StatusCode::FAILED_PRECONDITION,  // no workers here
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::PauseResponse out;
         return st.audit->Pause(ctx, v1::PauseRequest(), &out);
       }},
      {"Resume", TestRole::kAdmin, grpc::StatusCode::FAILED_PRECONDITION,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::ResumeResponse out;
         return st.audit->Resume(ctx, v1::ResumeRequest(), &out);
       }},
      {"RetryFailed", TestRole::kAdmin, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::RetryFailedResponse out;
         return st.audit->RetryFailed(ctx, v1::RetryFailedRequest(), &out);
       }},
      {"Health.Check", TestRole::kNone, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         grpc::health::v1::HealthCheckResponse out;
         return st.health->Check(ctx, grpc::health::v1::HealthCheckRequest(), &out);
       }},
      {"Health.Watch", TestRole::kNone, grpc::StatusCode::DEADLINE_EXCEEDED,
       [finish_stream](const Stubs& st, grpc::ClientContext* ctx) {
         grpc::health::v1::HealthCheckResponse out;
         return finish_stream(st.health->Watch(ctx, grpc::health::v1::HealthCheckRequest()), &out);
       }},
      {"MetaService.GetVersion", TestRole::kReader, grpc::StatusCode::OK,
       [](const Stubs& st, grpc::ClientContext* ctx) {
         v1::GetVersionResponse out;
         return st.meta->GetVersion(ctx, v1::GetVersionRequest(), &out);
       }},
  };
}

TEST_F(ServiceQueryTest, AuthMatrix) {
  auto channel = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
  auto stub = v1::AuditService::NewStub(channel);
  auto health = grpc::health::v1::Health::NewStub(channel);
  auto meta = v1::MetaService::NewStub(channel);
  const Stubs stubs{stub.get(), health.get(), meta.get()};
  int checked = 0;
  for (const RpcCase& rpc : RpcCases(*dir_, *crops_)) {
    for (TestRole role :
         {TestRole::kNone, TestRole::kReader, TestRole::kWriter, TestRole::kAdmin}) {
      for (bool wrong_token : {false, true}) {
        if (wrong_token && role != TestRole::kNone) continue;
        grpc::ClientContext ctx;
        // The watching streams run until their deadline: keep it short for them.
        bool watch = rpc.when_allowed == grpc::StatusCode::DEADLINE_EXCEEDED;
        ctx.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::milliseconds(watch ? 300 : 10000));
        if (role != TestRole::kNone) ctx.AddMetadata("authorization", "Bearer " + TokenOf(role));
        if (wrong_token) ctx.AddMetadata("authorization", "Bearer not-a-known-token-123456");
        grpc::Status s = rpc.call(stubs, &ctx);
        grpc::StatusCode want;
        if (rpc.needed == TestRole::kNone) {
          want = rpc.when_allowed;  // health: a probe without headers must pass
        } else if (role == TestRole::kNone) {
          want = grpc::StatusCode::UNAUTHENTICATED;
        } else if (static_cast<int>(role) < static_cast<int>(rpc.needed)) {
          want = grpc::StatusCode::PERMISSION_DENIED;
        } else {
          want = rpc.when_allowed;
        }
        EXPECT_EQ(s.error_code(), want)
            << rpc.name << " as " << TestRoleName(role) << (wrong_token ? " (wrong token)" : "")
            << ": " << s.error_message();
        for (TestRole t : {TestRole::kReader, TestRole::kWriter, TestRole::kAdmin}) {
          EXPECT_EQ(s.error_message().find(TokenOf(t)), std::string::npos) << "token echoed";
        }
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 13 * 5);
  std::string log = server_->log();
  for (TestRole t : {TestRole::kReader, TestRole::kWriter, TestRole::kAdmin}) {
    EXPECT_EQ(log.find(TokenOf(t)), std::string::npos) << "a token is in the server log";
  }
}

// ---- the bad-input matrix.

TEST_F(ServiceQueryTest, BadInputMatrix) {
  auto c = server_->Client(TestRole::kAdmin);
  auto* stub = c->stub();
  struct Case {
    const char* name;
    std::function<grpc::Status(grpc::ClientContext*)> call;
    grpc::StatusCode want;
    const char* field;  // the message must start with it
  };
  auto get = [stub](std::string key, int view = v1::AUDIT_VIEW_FULL) {
    return [stub, key, view](grpc::ClientContext* ctx) {
      v1::GetAuditRequest r;
      r.set_audit_key(key);
      r.set_view(static_cast<v1::AuditView>(view));
      v1::GetAuditResponse out;
      return stub->GetAudit(ctx, r, &out);
    };
  };
  auto batch = [stub](std::vector<std::string> keys, int view = v1::AUDIT_VIEW_FULL) {
    return [stub, keys, view](grpc::ClientContext* ctx) {
      v1::BatchGetAuditsRequest r;
      for (auto& k : keys) r.add_audit_keys(k);
      r.set_view(static_cast<v1::AuditView>(view));
      v1::BatchGetAuditsResponse out;
      return stub->BatchGetAudits(ctx, r, &out);
    };
  };
  auto list = [stub](std::function<void(v1::ListAuditsRequest*)> set) {
    return [stub, set](grpc::ClientContext* ctx) {
      v1::ListAuditsRequest r;
      set(&r);
      auto reader = stub->ListAudits(ctx, r);
      v1::ListAuditsResponse p;
      while (reader->Read(&p)) {
      }
      return reader->Finish();
    };
  };
  std::string big_image = std::string(450000, 'x');
  const Case cases[] = {
      {"GetAudit empty key", get(""), grpc::StatusCode::INVALID_ARGUMENT, "audit_key: empty"},
      {"GetAudit key too long", get(std::string(300, 'a')), grpc::StatusCode::INVALID_ARGUMENT,
       "audit_key: longer"},
      {"GetAudit key with a space", get("a b"), grpc::StatusCode::INVALID_ARGUMENT, "audit_key"},
      {"GetAudit key with NUL", get(std::string("a\0b", 3)), grpc::StatusCode::INVALID_ARGUMENT,
       "audit_key"},
      {"GetAudit unknown key", get("unknown-key"), grpc::StatusCode::NOT_FOUND, ""},
      {"GetAudit unknown view", get("some-key", 5), grpc::StatusCode::INVALID_ARGUMENT,
       "view: unknown value 5"},
      {"BatchGet unknown view", batch({"some-key"}, 3), grpc::StatusCode::INVALID_ARGUMENT,
       "view: unknown value 3"},
      {"List unknown view", list([](auto* r) { r->set_view(static_cast<v1::AuditView>(-3)); }),
       grpc::StatusCode::INVALID_ARGUMENT, "view: unknown value -3"},
      {"BatchGet over the maximum", batch(std::vector<std::string>(101, "k")),
       grpc::StatusCode::INVALID_ARGUMENT, "audit_keys: 101 keys, at most 100"},
      {"BatchGet a bad key", batch({"good", "bad key"}), grpc::StatusCode::INVALID_ARGUMENT,
       "audit_keys[1]"},
      {"List page too large", list([](auto* r) { r->set_page_size(5000); }),
       grpc::StatusCode::INVALID_ARGUMENT, "page_size"},
      {"List negative limit", list([](auto* r) { r->set_limit(-1); }),
       grpc::StatusCode::INVALID_ARGUMENT, "limit"},
      {"List unknown class",
       list([](auto* r) { r->set_object_class(static_cast<v1::ObjectClass>(77)); }),
       grpc::StatusCode::INVALID_ARGUMENT, "object_class"},
      {"List unknown status", list([](auto* r) { r->set_status(static_cast<v1::AuditStatus>(9)); }),
       grpc::StatusCode::INVALID_ARGUMENT, "status"},
      {"List bad scene token", list([](auto* r) { r->set_scene_token("x\ny"); }),
       grpc::StatusCode::INVALID_ARGUMENT, "scene_token"},
      {"List garbage page token", list([](auto* r) { r->set_page_token("\x01garbage"); }),
       grpc::StatusCode::INVALID_ARGUMENT, ""},
      {"Watch interval too short",
       [stub](grpc::ClientContext* ctx) {
         v1::WatchProgressRequest r;
         r.set_interval_ms(5);
         auto reader = stub->WatchProgress(ctx, r);
         v1::WatchProgressResponse p;
         reader->Read(&p);
         return reader->Finish();
       },
       grpc::StatusCode::INVALID_ARGUMENT, "interval_ms"},
      {"Submit a message over the maximum size",
       [stub, big_image](grpc::ClientContext* ctx) {
         v1::SubmitCropsResponse sum;
         auto w = stub->SubmitCrops(ctx, &sum);
         v1::SubmitCropsRequest crop;
         crop.mutable_record()->set_audit_key("big");
         crop.set_image(big_image);
         w->Write(crop);
         w->WritesDone();
         return w->Finish();
       },
       grpc::StatusCode::RESOURCE_EXHAUSTED, ""},
  };
  for (const Case& k : cases) {
    grpc::ClientContext ctx;
    c->PrepareContext(&ctx, std::chrono::seconds(10));
    grpc::Status s = k.call(&ctx);
    EXPECT_EQ(s.error_code(), k.want) << k.name << ": " << s.error_message();
    EXPECT_EQ(s.error_message().rfind(k.field, 0), 0u) << k.name << ": " << s.error_message();
  }
}

// Bad crops in a SubmitCrops stream are rejected one by one, each with a reason naming the
// field; the good ones in the same stream are queued.
TEST_F(ServiceQueryTest, SubmitRejectsBadCropsByReasonAndKeepsTheGoodOnes) {
  auto w = server_->Client(TestRole::kWriter);
  CropRecord good = (*crops_)[kCrops - 1];
  std::string good_image = ImageOf(*dir_, good);
  struct Bad {
    std::function<void(CropRecord*, std::string*)> mutate;
    const char* reason;
  };
  std::string png_noise;
  {
    cv::Mat m(300, 300, CV_8UC3);
    cv::randu(m, 0, 255);
    std::vector<unsigned char> buf;
    cv::imencode(".png", m, buf);
    png_noise.assign(buf.begin(), buf.end());
  }
  ASSERT_GT(png_noise.size(), 200000u);
  const Bad bad[] = {
      {[](CropRecord* c, std::string*) { c->audit_key = ""; }, "record.audit_key: empty"},
      {[](CropRecord* c, std::string*) { c->audit_key = "key with spaces"; }, "record.audit_key"},
      {[](CropRecord*, std::string* img) { *img = "not an image"; }, "image: neither"},
      {[](CropRecord*, std::string* img) { *img = img->substr(0, img->size() / 2); },
       "image: JPEG does not decode cleanly: Premature end of JPEG file"},
      {[&](CropRecord* c, std::string* img) {
         *img = png_noise;
         c->image_hash = "";
         c->crop_width = 0;
       },
       "image: "},
      {[](CropRecord* c, std::string*) { c->image_hash = "0000000000000000"; },
       "record.image_hash"},
      {[](CropRecord* c, std::string*) { c->crop_width += 1; }, "record.crop_width"},
      {[](CropRecord* c, std::string*) { c->category_name = std::string(300000, 'c'); },
       "record.category_name: 300000 bytes, the limit is 256"},
      {[](CropRecord* c, std::string*) { c->scene_token = std::string(1000, 's'); },
       "record.scene_token: 1000 bytes, the limit is 256"},
      {[](CropRecord* c, std::string*) { c->image_path = std::string(5000, 'p'); },
       "record.image_path: 5000 bytes, the limit is 4096"},
  };
  auto s = w->StartSubmit(std::chrono::seconds(30));
  int i = 0;
  for (const Bad& b : bad) {
    CropRecord c = good;
    c.audit_key = "bad-crop-" + std::to_string(i++);
    std::string img = good_image;
    b.mutate(&c, &img);
    ASSERT_TRUE(s->Write(c, img));
  }
  CropRecord fresh = good;
  fresh.audit_key = "fresh-good-crop";
  fresh.instance_token = fresh.audit_key;
  ASSERT_TRUE(s->Write(fresh, good_image));
  StatusOr<v1::SubmitCropsResponse> sum = s->Finish();
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  EXPECT_EQ(sum->rejected(), static_cast<int64_t>(std::size(bad)));
  EXPECT_EQ(sum->accepted() + sum->already_known(), 1);
  ASSERT_EQ(sum->rejections_size(), static_cast<int>(std::size(bad)));
  for (int k = 0; k < sum->rejections_size(); ++k) {
    EXPECT_EQ(sum->rejections(k).index(), k);
    EXPECT_EQ(sum->rejections(k).reason().rfind(bad[k].reason, 0), 0u)
        << k << ": " << sum->rejections(k).reason();
  }
}

TEST_F(ServiceQueryTest, ASecondServerOnTheSameBankRefusesToStart) {
  RunResult r = RunProcess({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank",
                            *dir_ + "/bank", "--auth-allow-unauthenticated"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("another `visa serve` is working this bank"), std::string::npos) << r.err;
}

// gRPC turns SO_REUSEPORT on by default: a second server on the port of a running one (another
// bank) bound it too, logged serve.listening, and clients reached either at random. It must
// refuse to start, naming the address, and leave the first one serving.
TEST_F(ServiceQueryTest, ASecondServerOnAPortInUseRefusesToStart) {
  const std::string dir = MakeTempDir("service_query_port");
  WriteTokenFiles(dir);
  const std::string address = server_->address();
  // coreutils' timeout ends a second server that runs (exit 124) instead of hanging the test.
  RunResult second = RunProcess({"/usr/bin/timeout", "20", VISA_BIN, "serve", "--server-listen",
                                 address, "--bank", dir + "/bank", "--bank-shards", "1",
                                 "--auth-reader-tokens-file", dir + "/reader.tokens"});
  const std::string& log = second.err;
  ASSERT_NE(second.exit_code, 124) << "a second server ran on " << address << ":\n" << log;
  EXPECT_EQ(second.exit_code, 1) << log;
  EXPECT_NE(log.find("server.listen: cannot listen on " + address), std::string::npos) << log;
  EXPECT_NE(log.find("in use"), std::string::npos) << log;
  EXPECT_EQ(log.find("serve.listening"), std::string::npos) << log;
  // Every call still reaches the first server (its bank holds the audits).
  auto c = server_->Client(TestRole::kReader);
  for (int i = 0; i < 20; ++i) {
    StatusOr<AuditRecord> r = c->GetAudit((*audits_)[0].key());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
  }
  std::filesystem::remove_all(dir);
}

TEST_F(ServiceQueryTest, ServeNamesTheBadOption) {
  struct Case {
    std::vector<std::string> args;
    int exit_code;
    const char* message;
  };
  const Case cases[] = {
      {{"--bank", *dir_ + "/other"}, 2, "auth: no token file given"},
      {{"--auth-allow-unauthenticated"}, 2, "bank.dir: required"},
      {{"--auth-allow-unauthenticated", "--bank", *dir_ + "/o", "--tls-cert", "/x.pem"},
       2,
       "tls.cert and tls.key"},
      {{"--auth-allow-unauthenticated", "--bank", *dir_ + "/o", "--server-log-level", "loud"},
       2,
       "server.log_level"},
      {{"--bank", *dir_ + "/o", "--auth-reader-tokens-file", *dir_ + "/absent"},
       1,
       "auth.reader_tokens_file"},
      {{"--auth-allow-unauthenticated", "--bank", *dir_ + "/bank", "--bank-shards", "5"},
       1,
       "bank.dir"},
      {{"--config", *dir_ + "/absent.toml"}, 2, "--config: config file: cannot read"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> argv = {VISA_BIN, "serve", "--server-listen", "127.0.0.1:0"};
    argv.insert(argv.end(), c.args.begin(), c.args.end());
    RunResult r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
  }
}

// A SubmitCrops stream whose client sends raw bytes: the messages of `frames`, each either a
// serialized Crop or bytes that are none. Returns the call's status and fills *sum on OK.
grpc::Status SubmitRaw(const std::string& address, const std::vector<std::string>& frames,
                       v1::SubmitCropsResponse* sum) {
  auto channel = grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + TokenOf(TestRole::kWriter));
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  grpc::ByteBuffer response;
  const grpc::internal::RpcMethod method("/visa.v1.AuditService/SubmitCrops",
                                         grpc::internal::RpcMethod::CLIENT_STREAMING);
  std::unique_ptr<grpc::ClientWriter<grpc::ByteBuffer>> w(
      grpc::internal::ClientWriterFactory<grpc::ByteBuffer>::Create(channel.get(), method, &ctx,
                                                                    &response));
  for (const std::string& f : frames) {
    grpc::Slice slice(f);
    if (!w->Write(grpc::ByteBuffer(&slice, 1))) break;
  }
  w->WritesDone();
  grpc::Status st = w->Finish();
  if (st.ok()) {
    EXPECT_TRUE(
        grpc::SerializationTraits<v1::SubmitCropsResponse>::Deserialize(&response, sum).ok());
  }
  return st;
}

std::string CropFrame(const CropRecord& r, const std::string& image) {
  v1::SubmitCropsRequest c;
  proto_convert::ToProto(r, c.mutable_record());
  c.set_image(image);
  return c.SerializeAsString();
}

// A message that is no Crop used to end the stream with OK, dropping it and every crop after
// it without a word. Now the call ends with INVALID_ARGUMENT naming its place; the crops before
// it are queued, the ones after it are not read.
TEST_F(ServiceQueryTest, SubmitEndsWithInvalidArgumentAtAMessageThatIsNoCrop) {
  CropRecord before = (*crops_)[kCrops - 2];
  before.audit_key = before.instance_token = "before-the-garbage";
  CropRecord after = before;
  after.audit_key = after.instance_token = "after-the-garbage";
  const std::string image = ImageOf(*dir_, (*crops_)[kCrops - 2]);
  // Field 1 (record) holding bytes that are no CropRecord: a tag with field number 0.
  const std::string garbage("\x0a\x02\x07\x07", 4);
  v1::SubmitCropsRequest probe;
  ASSERT_FALSE(probe.ParseFromString(garbage));
  v1::SubmitCropsResponse sum;
  grpc::Status st = SubmitRaw(server_->address(),
                              {CropFrame(before, image), garbage, CropFrame(after, image)}, &sum);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_EQ(st.error_message().rfind("crops[1]: not a visa.v1.SubmitCropsRequest message", 0), 0u)
      << st.error_message();
  EXPECT_NE(st.error_message().find("1 crops before it were queued"), std::string::npos)
      << st.error_message();
  // The crop before it is queued (submitting it again finds it known), the one after it is not.
  v1::SubmitCropsResponse again;
  ASSERT_TRUE(SubmitRaw(server_->address(), {CropFrame(before, image)}, &again).ok());
  EXPECT_EQ(again.already_known(), 1);
  v1::SubmitCropsResponse later;
  ASSERT_TRUE(SubmitRaw(server_->address(), {CropFrame(after, image)}, &later).ok());
  EXPECT_EQ(later.accepted(), 1) << "the crop after the garbage was queued";
}

// The bank names a crop it refuses by its place in the batch; the server queues a stream in
// batches of 64, so a refusal in the second batch said "crops[2]" with index 66. The reason now
// names the crop as its index does.
TEST_F(ServiceQueryTest, ARejectionInALaterBatchNamesItsPlaceInTheStream) {
  const CropRecord& a = (*crops_)[kCrops - 3];
  const CropRecord& b = (*crops_)[kCrops - 4];
  const std::string image_a = ImageOf(*dir_, a), image_b = ImageOf(*dir_, b);
  CropRecord conflict = a;
  conflict.audit_key = conflict.instance_token = "queued-with-another-image";
  v1::SubmitCropsResponse first;
  ASSERT_TRUE(SubmitRaw(server_->address(), {CropFrame(conflict, image_a)}, &first).ok());
  ASSERT_EQ(first.accepted(), 1);
  std::vector<std::string> frames;
  for (int i = 0; i < 66; ++i) {
    CropRecord fill = a;
    fill.audit_key = fill.instance_token = "batch-filler-" + std::to_string(i);
    frames.push_back(CropFrame(fill, image_a));
  }
  CropRecord other = b;  // the same key with another image: the bank refuses it
  other.audit_key = other.instance_token = conflict.audit_key;
  frames.push_back(CropFrame(other, image_b));
  v1::SubmitCropsResponse sum;
  grpc::Status st = SubmitRaw(server_->address(), frames, &sum);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(sum.accepted(), 66);
  ASSERT_EQ(sum.rejections_size(), 1);
  EXPECT_EQ(sum.rejections(0).index(), 66);
  EXPECT_EQ(sum.rejections(0).reason().rfind("crops[66]", 0), 0u) << sum.rejections(0).reason();
}

// An independent client: Python with Debian's python3-grpcio, discovering the API by reflection.
TEST_F(ServiceQueryTest, PythonClientFindsTheServiceByReflectionAndFetchesAnAudit) {
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "no /usr/bin/python3";
  const AuditRecord& a = (*audits_)[3];
  // ctest's environment, else the tree this test was built from.
  const char* src = std::getenv("VISA_SOURCE_DIR");
  if (src == nullptr) src = VISA_SERVICE_SOURCE_DIR;
  RunResult r =
      RunProcess({"/usr/bin/python3", std::string(src) + "/tests/service_python_client.py",
                  server_->address(), TokenOf(TestRole::kReader), a.key()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json out = nlohmann::json::parse(r.out);
  std::vector<std::string> services = out["services"];
  EXPECT_EQ(services, (std::vector<std::string>{"grpc.health.v1.Health",
                                                "grpc.reflection.v1alpha.ServerReflection",
                                                "visa.v1.AuditService", "visa.v1.MetaService"}));
  EXPECT_EQ(out["health"], "SERVING");
  EXPECT_EQ(out["audit"]["audit_key"], a.key());
  EXPECT_EQ(out["audit"]["scene_token"], a.crop.scene_token);
  std::string want_class = "OBJECT_CLASS_" + std::string(ObjectClassName(*a.audit.cls));
  for (char& ch : want_class) ch = static_cast<char>(std::toupper(ch));
  EXPECT_EQ(out["audit"]["object_class"], want_class);
  EXPECT_DOUBLE_EQ(out["audit"]["confidence"].get<double>(), *a.audit.confidence);
  EXPECT_EQ(out["audit"]["status"],
            a.status == AuditStatus::kValid ? "AUDIT_STATUS_VALID" : "AUDIT_STATUS_REPAIRED");
  EXPECT_EQ(out["no_token"], "UNAUTHENTICATED");
}

}  // namespace
}  // namespace visa::testing
