// Re-audits from the next-best view through the real binaries and the real simulator (which
// judges reliability from the pixels: small, dark, cut and occluded crops get low reliability):
//   - `visa audit --reaudit-below R --reaudit-max-views K` audits an instance's views one at a
//     time until one is usable, records the most reliable valid one as the instance's audit,
//     sends no held view to the VLM, and a rerun sends nothing;
//   - `visa serve` with the policy, SIGKILLed in the middle of re-auditing and restarted, ends
//     with the bank an uninterrupted run gives, no request for a view after its commit, and
//     GetAudit / `visa get --views` returning the chosen audit and every view;
//   - `visa stats --json` reports the re-audits.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "core/record_json.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "sim/painted_manifest.h"
#include "storage/bank.h"
#include "storage/test_bank.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kInstances = 36;
constexpr int kViews = 3;
constexpr double kBelow = 0.4;

// The painting of view `rank` of instance i: view 0 is often hard (small, dark, occluded or
// cut), later views easier, some instances hard in every view.
sim::CropSpec SpecOf(int i, int rank) {
  sim::CropSpec s;
  s.cls = ObjectClassAt(i % kNumObjectClasses);
  s.seed = static_cast<uint64_t>(1000 * rank + i);
  const int kind = i % 4;
  const bool hopeless = i % 6 == 5;
  if (hopeless) {  // small and dark in every view: below tau_r (0.2) whatever is tried
    s.width = s.height = 20;
    s.shade = 0.12;
  } else if (rank == 0) {
    if (kind == 0) s.width = s.height = 20, s.shade = 0.12;  // small and dark
    if (kind == 1) s.shade = 0.12, s.occlusion = 0.6;        // dark and occluded
    if (kind == 2) s.width = s.height = 20;                  // small
    if (kind == 3) s.cut = 0.7;                              // cut off (still usable)
    if (i % 6 == 0) s = {.cls = s.cls, .seed = s.seed};      // an easy view 0
  } else {
    s.width = s.height = 96 + 16 * rank;
    s.shade = 0.85;
  }
  return s;
}

// A manifest of kInstances instances with kViews views each (keys "inst-<i>", "inst-<i>#v<k>"),
// every view its own image.
std::vector<CropRecord> WriteViewsManifest(const std::string& dir) {
  return sim::WritePaintedViewsManifest(dir, kInstances, kViews, SpecOf, "inst-");
}

bool Usable(const AuditRecord& a) {
  return (a.status == AuditStatus::kValid || a.status == AuditStatus::kRepaired) &&
         a.audit.reliability && *a.audit.reliability >= kBelow;
}

// What the policy must have done with one instance's audited views (by rank), and its choice.
struct InstanceOutcome {
  std::vector<int> ranks;  // audited views
  std::string chosen;      // key of the chosen audit
  friend bool operator==(const InstanceOutcome&, const InstanceOutcome&) = default;
};

std::map<std::string, InstanceOutcome> CheckPolicyHeld(storage::Bank& bank, int max_views) {
  std::map<std::string, InstanceOutcome> out;
  for (int i = 0; i < kInstances; ++i) {
    const std::string key = "inst-" + std::to_string(i);
    SCOPED_TRACE(key);
    size_t chosen = 99;
    auto views = bank.AuditsOfInstance(key, &chosen);
    if (!views.ok()) {
      ADD_FAILURE() << views.status().ToString();
      continue;
    }
    InstanceOutcome o;
    for (size_t k = 0; k < views->size(); ++k) {
      const AuditRecord& v = (*views)[k];
      o.ranks.push_back(v.crop.view_rank);
      EXPECT_EQ(v.crop.view_rank, static_cast<int>(k)) << "views audited out of rank order";
      // A view after this one was audited only because this one was not usable.
      if (k + 1 < views->size()) {
        EXPECT_FALSE(Usable(v)) << v.key() << " was usable";
      }
    }
    const AuditRecord& last = views->back();
    EXPECT_TRUE(Usable(last) || static_cast<int>(views->size()) == max_views)
        << "the re-audits stopped early at " << last.key();
    // The chosen one: the most reliable valid audit, ties to the lower rank.
    size_t want = 0;
    bool any_valid = false;
    for (size_t k = 0; k < views->size(); ++k) {
      const AuditRecord& v = (*views)[k];
      if (v.status != AuditStatus::kValid && v.status != AuditStatus::kRepaired) continue;
      const double r = v.audit.reliability.value_or(-1);
      if (!any_valid || r > (*views)[want].audit.reliability.value_or(-1)) want = k;
      any_valid = true;
    }
    EXPECT_EQ(chosen, want);
    o.chosen = (*views)[want].key();
    auto got = bank.GetAudit(key);
    EXPECT_TRUE(got.ok());
    if (got.ok()) {
      EXPECT_EQ(got->key(), o.chosen);
    }
    out[key] = o;
  }
  return out;
}

std::unique_ptr<storage::Bank> OpenReadOnly(const std::string& dir) {
  storage::BankOptions o;
  o.read_only = true;
  return storage::OpenTestBank(dir, o);
}

RunResult Audit(const SimProcess& sim, const std::string& manifest, const std::string& bank) {
  return RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints", sim.base_url(),
                     "--bank", bank, "--bank-shards", "2", "--vlm-max-in-flight", "4",
                     "--reaudit-below", "0.4", "--reaudit-max-views", std::to_string(kViews)});
}

TEST(ReauditTest, AuditReauditsUnusableInstancesFromTheNextViewAndRecordsTheChosenOne) {
  const std::string dir = MakeTempDir("reaudit_audit");
  const std::vector<CropRecord> crops = WriteViewsManifest(dir + "/crops");
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  RunResult r = Audit(sim, dir + "/crops/manifest.jsonl", dir + "/bank");
  ASSERT_EQ(r.exit_code, 0) << r.err;

  auto bank = OpenReadOnly(dir + "/bank");
  ASSERT_NE(bank, nullptr);
  const auto outcomes = CheckPolicyHeld(*bank, kViews);
  int reaudited = 0, extra = 0, chosen_later = 0;
  std::set<std::string> audited_keys;
  for (const auto& [key, o] : outcomes) {
    reaudited += o.ranks.size() > 1;
    extra += static_cast<int>(o.ranks.size()) - 1;
    chosen_later += o.chosen != key;
    for (int k : o.ranks) audited_keys.insert(ViewKey(key, k));
  }
  // The painting makes each case happen: some re-audited, some not, some chosen from a view.
  EXPECT_GT(reaudited, 0);
  EXPECT_LT(reaudited, kInstances);
  EXPECT_GT(chosen_later, 0);
  EXPECT_EQ(bank->CountsByState()->held, static_cast<int64_t>(crops.size() - audited_keys.size()));

  // The simulator saw each audited view exactly once and no held view.
  std::map<std::string, int> requests;
  for (const nlohmann::json& e : sim.Log()) ++requests[e.value("image_hash", "")];
  for (const CropRecord& c : crops) {
    EXPECT_EQ(requests[c.image_hash], audited_keys.count(c.audit_key) ? 1 : 0) << c.audit_key;
  }

  // `visa stats --json`: the re-audit figures.
  RunResult st = RunProcess({VISA_BIN, "stats", "--bank", dir + "/bank", "--json"});
  ASSERT_EQ(st.exit_code, 0) << st.err;
  nlohmann::json j = nlohmann::json::parse(st.out);
  EXPECT_EQ(j["reaudits"]["reaudited_instances"], reaudited);
  EXPECT_EQ(j["reaudits"]["extra_vlm_calls"], extra);
  EXPECT_EQ(j["reaudits"]["chosen_not_view0"], chosen_later);
  EXPECT_GT(j["reaudits"]["became_usable"].get<int>(), 0);
  EXPECT_EQ(j["diagnostics"]["audited_instances"], kInstances);  // one per instance
  EXPECT_GE(j["reaudits"]["usable_after"].get<int>(), j["reaudits"]["usable_before"].get<int>());
  RunResult text = RunProcess({VISA_BIN, "stats", "--bank", dir + "/bank"});
  EXPECT_NE(text.out.find("instances re-audited"), std::string::npos) << text.out;

  // `visa gallery` shows one crop per instance (its chosen audit) and counts them as such, not
  // as the bank's audits of every view.
  const int64_t every_view = *bank->CountAudits();
  ASSERT_GT(every_view, kInstances);
  RunResult gal = RunProcess({VISA_BIN, "gallery", "--bank", dir + "/bank", "--crops",
                              dir + "/crops", "--out", dir + "/gallery"});
  ASSERT_EQ(gal.exit_code, 0) << gal.err;
  EXPECT_NE(
      gal.out.find("of " + std::to_string(kInstances) + " matching instances (" +
                   std::to_string(kInstances) + " in the bank, each by its chosen audit, of " +
                   std::to_string(every_view) + " audits over every view)"),
      std::string::npos)
      << gal.out;
  RunResult none =
      RunProcess({VISA_BIN, "gallery", "--bank", dir + "/bank", "--crops", dir + "/crops", "--out",
                  dir + "/gallery-none", "--status", "failed"});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("none of the " + std::to_string(kInstances) +
                          " instances in the bank (each by its chosen audit, of " +
                          std::to_string(every_view) +
                          " audits over every view) matches --status "
                          "failed"),
            std::string::npos)
      << none.err;

  // A rerun sends nothing.
  const size_t sent = sim.Log().size();
  r = Audit(sim, dir + "/crops/manifest.jsonl", dir + "/bank");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(sim.Log().size(), sent) << "a committed view was sent again";

  // `visa get --bank KEY --views --json` marks the chosen view.
  const auto& [some_key, some] = *std::find_if(
      outcomes.begin(), outcomes.end(), [](const auto& kv) { return kv.second.ranks.size() > 1; });
  RunResult g =
      RunProcess({VISA_BIN, "get", some_key, "--bank", dir + "/bank", "--views", "--json"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  std::istringstream lines(g.out);
  int n = 0, marked = 0;
  for (std::string line; std::getline(lines, line); ++n) {
    nlohmann::json v = nlohmann::json::parse(line);
    if (v["chosen"].get<bool>()) {
      ++marked;
      EXPECT_EQ(v["audit_key"], some.chosen);
    }
  }
  EXPECT_EQ(n, static_cast<int>(some.ranks.size()));
  EXPECT_EQ(marked, 1);
  // Bad policy values are refused, naming the flag.
  RunResult bad =
      RunProcess({VISA_BIN, "audit", "--manifest", dir + "/crops/manifest.jsonl", "--vlm-endpoints",
                  sim.base_url(), "--bank", dir + "/bank", "--reaudit-below", "1.5"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--reaudit-below"), std::string::npos) << bad.err;
  bad =
      RunProcess({VISA_BIN, "audit", "--manifest", dir + "/crops/manifest.jsonl", "--vlm-endpoints",
                  sim.base_url(), "--bank", dir + "/bank", "--reaudit-max-views", "2"});
  EXPECT_EQ(bad.exit_code, 2);
  // The one check of the policy names the key and, for this command, the flag to give.
  EXPECT_NE(bad.err.find("needs reaudit.below_reliability (--reaudit-below)"), std::string::npos)
      << bad.err;
  if (!HasFailure()) fs::remove_all(dir);
}

// Off first (views held, never sent), then the policy on a resume: the bank ends as one run
// with the policy gives, and the first run's audits are not sent again.
TEST(ReauditTest, APolicyGivenOnAResumeEndsAsOneRunWithIt) {
  const std::string dir = MakeTempDir("reaudit_resume");
  const std::vector<CropRecord> crops = WriteViewsManifest(dir + "/crops");
  const std::string manifest = dir + "/crops/manifest.jsonl";
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  RunResult off = RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints",
                              sim.base_url(), "--bank", dir + "/bank", "--bank-shards", "2"});
  ASSERT_EQ(off.exit_code, 0) << off.err;
  EXPECT_EQ(sim.Log().size(), static_cast<size_t>(kInstances)) << "a held view was sent";
  {
    auto bank = OpenReadOnly(dir + "/bank");
    ASSERT_NE(bank, nullptr);
    EXPECT_EQ(bank->CountsByState()->held, static_cast<int64_t>(crops.size()) - kInstances);
    RunResult st = RunProcess({VISA_BIN, "stats", "--bank", dir + "/bank", "--json"});
    ASSERT_EQ(st.exit_code, 0) << st.err;
    EXPECT_EQ(nlohmann::json::parse(st.out)["queue"]["held"],
              static_cast<int64_t>(crops.size()) - kInstances);
  }
  RunResult on = Audit(sim, manifest, dir + "/bank");
  ASSERT_EQ(on.exit_code, 0) << on.err;
  std::map<std::string, int> requests;
  for (const nlohmann::json& e : sim.Log()) ++requests[e.value("image_hash", "")];
  for (const auto& [hash, n] : requests) EXPECT_EQ(n, 1) << "image " << hash << " sent twice";

  SimProcess sim2 = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim2.ok()) << sim2.error();
  RunResult once = Audit(sim2, manifest, dir + "/bank-once");
  ASSERT_EQ(once.exit_code, 0) << once.err;
  auto resumed = OpenReadOnly(dir + "/bank");
  auto one_run = OpenReadOnly(dir + "/bank-once");
  ASSERT_NE(resumed, nullptr);
  ASSERT_NE(one_run, nullptr);
  EXPECT_EQ(CheckPolicyHeld(*resumed, kViews), CheckPolicyHeld(*one_run, kViews));
  if (!HasFailure()) fs::remove_all(dir);
}

// The reliabilities `visa audit --reaudit-below R` recorded for the view 0s of the instances
// "at-<i>", and how many views of each it audited.
struct ThresholdRun {
  std::vector<double> view0_reliability;
  std::vector<int> audited_views;
};

ThresholdRun AuditAtThreshold(const SimProcess& sim, const std::string& manifest,
                              const std::string& bank_dir, int instances, double below) {
  char r[32];
  std::snprintf(r, sizeof r, "%.17g", below);  // the exact double on the command line
  ThresholdRun out;
  RunResult run =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints", sim.base_url(),
                  "--bank", bank_dir, "--bank-shards", "1", "--vlm-max-in-flight", "2",
                  "--reaudit-below", r, "--reaudit-max-views", "2"});
  EXPECT_EQ(run.exit_code, 0) << run.err;
  auto bank = OpenReadOnly(bank_dir);
  if (bank == nullptr) {
    ADD_FAILURE() << "cannot open " << bank_dir;
    return out;
  }
  for (int i = 0; i < instances; ++i) {
    size_t chosen = 0;
    auto views = bank->AuditsOfInstance("at-" + std::to_string(i), &chosen);
    if (!views.ok() || views->empty()) {
      ADD_FAILURE() << "at-" << i << ": no audit";
      out.view0_reliability.push_back(-1);
      out.audited_views.push_back(0);
      continue;
    }
    const AuditRecord& v0 = views->front();
    EXPECT_TRUE(v0.status == AuditStatus::kValid || v0.status == AuditStatus::kRepaired)
        << v0.key() << " is not valid";
    out.view0_reliability.push_back(v0.audit.reliability.value_or(-1));
    out.audited_views.push_back(static_cast<int>(views->size()));
  }
  return out;
}

// An instance whose view 0 has reliability exactly R is usable: `--reaudit-below R` sends no
// second view for it; just above R it does, just below it does not.
TEST(ReauditTest, AReliabilityExactlyAtTheThresholdSendsNoSecondView) {
  constexpr int kAt = 3;
  const std::string dir = MakeTempDir("reaudit_at");
  // View 0 a small crop (a middling reliability), view 1 an easy one.
  auto spec = [](int i, int rank) {
    sim::CropSpec s;
    s.cls = ObjectClassAt(i % kNumObjectClasses);
    s.seed = static_cast<uint64_t>(500 + 10 * rank + i);
    if (rank == 0) s.width = s.height = 24 + 8 * i;
    return s;
  };
  sim::WritePaintedViewsManifest(dir + "/crops", kAt, 2, spec, "at-");
  const std::string manifest = dir + "/crops/manifest.jsonl";
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  // R = 0: every valid view 0 is usable; this run tells each view 0's reliability.
  const ThresholdRun first = AuditAtThreshold(sim, manifest, dir + "/bank-0", kAt, 0);
  ASSERT_EQ(first.audited_views, std::vector<int>(kAt, 1));
  const double r = first.view0_reliability[0];
  ASSERT_GT(r, 0);
  ASSERT_LT(r, 1);
  struct Case {
    const char* name;  // R's place against at-0's view 0 reliability; the bank's name
    double below;
  };
  for (const Case& c : {Case{"at", r}, Case{"just-below", std::nextafter(r, 0.0)},
                        Case{"just-above", std::nextafter(r, 1.0)}}) {
    SCOPED_TRACE(std::string("R ") + c.name + " at-0's view 0 reliability");
    const ThresholdRun run = AuditAtThreshold(sim, manifest, dir + "/bank-" + c.name, kAt, c.below);
    // The simulator answers by pixels and seed: the same reliabilities as the first run.
    EXPECT_EQ(run.view0_reliability, first.view0_reliability);
    for (int i = 0; i < kAt; ++i) {
      EXPECT_EQ(run.audited_views[i], first.view0_reliability[i] < c.below ? 2 : 1)
          << "at-" << i << " (view 0 reliability " << first.view0_reliability[i] << ")";
    }
  }
  if (!HasFailure()) fs::remove_all(dir);
}

std::vector<std::string> ServeArgs(const SimProcess& sim) {
  return {"--vlm-endpoints",     sim.base_url(),
          "--vlm-max-in-flight", "4",
          "--bank-shards",       "2",
          "--reaudit-below",     "0.4",
          "--reaudit-max-views", std::to_string(kViews),
          "--workers-drain-s",   "2"};
}

TEST(ReauditTest, SigkillsWhileReauditingLoseNothingAndResendNoCommittedView) {
  const std::string dir = MakeTempDir("reaudit_kill");
  const std::vector<CropRecord> crops = WriteViewsManifest(dir + "/crops");
  std::map<std::string, std::string> key_of_hash;
  for (const CropRecord& c : crops) key_of_hash[c.image_hash] = c.audit_key;
  // Slow answers, so that kills land while views are in flight.
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "40"}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  WriteTokenFiles(dir);
  const int64_t n = static_cast<int64_t>(crops.size());
  bool submitted = false;
  int kills_with_reaudits = 0;
  for (int life = 0; life < 4; ++life) {
    ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim));
    ASSERT_GT(s.port(), 0) << s.log();
    if (!submitted) {
      RunResult sub =
          RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                      dir + "/writer.tokens", "--manifest", dir + "/crops/manifest.jsonl"});
      ASSERT_EQ(sub.exit_code, 0) << sub.err;
      submitted = true;
    }
    auto reader = s.Client(TestRole::kReader);
    ASSERT_NE(reader, nullptr);
    if (life == 3) {  // the last life runs to the end
      const auto until = Clock::now() + std::chrono::seconds(120 * TestTimeScale());
      v1::Progress p;
      while (Clock::now() < until) {
        auto got = reader->GetProgress();
        if (got.ok() && got->pending() + got->leased() == 0) {
          p = *got;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      ASSERT_EQ(p.pending() + p.leased(), 0) << "not finished in time";
      EXPECT_EQ(p.total() + p.held(), n);
      // GetAudit by instance key returns the chosen audit; with include_views, every view.
      for (int i = 0; i < kInstances; ++i) {
        const std::string key = "inst-" + std::to_string(i);
        auto a = reader->GetAudit(key);
        ASSERT_TRUE(a.ok()) << key << ": " << a.status().ToString();
        size_t chosen = 99;
        auto views = reader->GetAuditViews(key, &chosen);
        ASSERT_TRUE(views.ok()) << views.status().ToString();
        ASSERT_LT(chosen, views->size());
        EXPECT_EQ((*views)[chosen], *a);
        if (a->key() != key) {  // a view's key asks for that view
          auto v = reader->GetAudit(a->key());
          ASSERT_TRUE(v.ok());
          EXPECT_EQ(*v, *a);
        }
      }
      // The trainer's path: BatchGetAudits by instance token.
      std::vector<std::string> keys;
      for (int i = 0; i < kInstances; ++i) keys.push_back("inst-" + std::to_string(i));
      auto batch = reader->BatchGetAudits(keys);
      ASSERT_TRUE(batch.ok());
      EXPECT_EQ(batch->found.size(), keys.size());
      RunResult g = RunProcess({VISA_BIN, "get", "inst-1", "--server", s.address(), "--token-file",
                                dir + "/reader.tokens", "--views"});
      EXPECT_EQ(g.exit_code, 0) << g.err;
      EXPECT_NE(g.out.find("[chosen]"), std::string::npos) << g.out;
      s.child().Kill(SIGTERM);
      EXPECT_EQ(s.child().Wait(), 0) << s.log();
      break;
    }
    // Kill once a few more crops are done and re-audits are in the queue.
    const auto give_up = Clock::now() + std::chrono::seconds(30 * TestTimeScale());
    const int64_t target = 6 + 12 * life;
    while (Clock::now() < give_up) {
      auto got = reader->GetProgress();
      if (got.ok() && got->done() + got->failed() >= target) break;
      if (got.ok() && got->total() > 0 && got->pending() + got->leased() == 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    s.child().Kill(SIGKILL);
    ASSERT_EQ(s.child().Wait(), -SIGKILL);
    auto bank = OpenReadOnly(dir + "/bank");
    ASSERT_NE(bank, nullptr);
    ASSERT_TRUE(bank->CheckIntegrity().ok());
    int leased_views = 0;
    for (const CropRecord& c : crops) {
      auto item = bank->GetItem(c.audit_key);
      leased_views += c.view_rank >= 1 && item.ok() && item->state != storage::CropState::kHeld &&
                      item->state != storage::CropState::kDone;
    }
    kills_with_reaudits += leased_views > 0;
  }
  EXPECT_GE(kills_with_reaudits, 1) << "no kill landed while a view k >= 1 was due";

  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto bank = OpenReadOnly(dir + "/bank");
  ASSERT_NE(bank, nullptr);
  const auto outcomes = CheckPolicyHeld(*bank, kViews);
  // No request for a view after its audit was committed.
  std::map<std::string, int64_t> committed_at;
  storage::ListFilter every;
  every.all_views = true;
  ASSERT_TRUE(bank->ForEachAudit(every,
                                 [&](const AuditRecord& r) {
                                   committed_at[r.crop.image_hash] = r.completed_unix_ms;
                                   return Status::Ok();
                                 })
                  .ok());
  int late = 0;
  for (const nlohmann::json& e : sim.Log()) {
    const std::string hash = e.value("image_hash", "");
    auto c = committed_at.find(hash);
    ASSERT_NE(c, committed_at.end())
        << "a request for " << key_of_hash[hash] << ", which has no audit (a held view sent?)";
    late += e.value("t_ms", int64_t{0}) > c->second;
  }
  EXPECT_EQ(late, 0) << "requests for views after their audit was committed";

  // The same bank as one uninterrupted run gives (the simulator answers by pixels and seed).
  SimProcess sim2 = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim2.ok()) << sim2.error();
  RunResult r = Audit(sim2, dir + "/crops/manifest.jsonl", dir + "/bank-once");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto once = OpenReadOnly(dir + "/bank-once");
  ASSERT_NE(once, nullptr);
  EXPECT_EQ(CheckPolicyHeld(*once, kViews), outcomes);
  if (!HasFailure()) fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing
