#include "config/serve_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <set>

namespace visa::config {
namespace {

TEST(ServeConfigTest, DefaultsListenOnLoopback) {
  ServeConfig c;
  EXPECT_EQ(c.listen.rfind("127.0.0.1:", 0), 0u);
}

TEST(ServeConfigTest, FileSetsEveryKind) {
  ServeConfig c;
  Status s = LoadServeConfigString(R"(
[server]
listen = "127.0.0.1:6000"
reflection = false
cache_mb = 64
[limits]
max_batch_keys = 64
[tls]
cert = "/c.pem"
key = "/k.pem"
[bank]
dir = "/b"
shards = 4
[vlm]
endpoints = ["http://127.0.0.1:1/v1", "http://127.0.0.1:2/v1"]
request_timeout_s = 2.5
)",
                                   "visa.toml", &c);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(c.listen, "127.0.0.1:6000");
  EXPECT_FALSE(c.reflection);
  EXPECT_EQ(c.cache_mb, 64);
  EXPECT_EQ(c.limits.max_batch_keys, 64);
  EXPECT_EQ(c.tls_cert, "/c.pem");
  EXPECT_EQ(c.shards, 4);
  EXPECT_EQ(c.endpoints.size(), 2u);
  EXPECT_DOUBLE_EQ(c.request_timeout_s, 2.5);
  EXPECT_EQ(c.model, ServeConfig().model);  // untouched keys keep their value
}

TEST(ServeConfigTest, ErrorsNameFileLineAndKey) {
  struct Case {
    const char* toml;
    const char* want;
  };
  const Case cases[] = {
      {"[server]\nlisten = 5\n", "visa.toml:2: server.listen: expected a string"},
      {"[server]\nlistne = \"x\"\n",
       "visa.toml:2: server.listne: unknown option (did you mean 'server.listen'?)"},
      {"[bank]\nshards = -1\n", "visa.toml:2: bank.shards: expected a non-negative integer"},
      {"[vlm]\nendpoints = \"http://x\"\n", "visa.toml:2: vlm.endpoints: expected an array"},
      {"listen = \"x\"\n", "visa.toml:1: listen: expected a [section] table"},
      {"[server\n", "visa.toml:1:"},
  };
  for (const Case& c : cases) {
    ServeConfig cfg;
    Status s = LoadServeConfigString(c.toml, "visa.toml", &cfg);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.toml;
    EXPECT_EQ(s.message().rfind(c.want, 0), 0u) << s.message();
  }
  ServeConfig cfg;
  EXPECT_EQ(LoadServeConfigFile("/nonexistent/visa.toml", &cfg).code(), StatusCode::kNotFound);
}

TEST(ServeConfigTest, EveryOptionHasADistinctFlag) {
  std::set<std::string> flags;
  for (const ServeOption& o : ServeOptions()) {
    EXPECT_TRUE(flags.insert(FlagNameOf(o.key)).second) << o.key;
  }
  EXPECT_EQ(FlagNameOf("tls.client_ca"), "tls-client-ca");
}

TEST(ServeConfigTest, ValidationCatchesCrossOptionMistakes) {
  ServeConfig ok;
  ok.bank_dir = "/b";
  ok.allow_unauthenticated = true;
  ASSERT_TRUE(ValidateServeConfig(ok).ok());
  ServeConfig c = ok;
  c.tls_cert = "/c.pem";
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("tls.cert", 0), 0u);
  c = ok;
  c.allow_unauthenticated = false;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("auth", 0), 0u);
  c = ok;
  c.bank_dir = "";
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("bank.dir", 0), 0u);
  c = ok;
  c.limits.max_image_bytes = c.limits.max_message_bytes;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("limits.max_image_bytes", 0), 0u);
  c = ok;
  c.limits.max_stream_buffer_bytes = c.limits.max_image_bytes - 1;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("limits.max_stream_buffer_bytes", 0), 0u);
  c = ok;
  c.limits.max_submit_streams = 0;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("limits.max_submit_streams", 0), 0u);
  c = ok;
  c.max_response_bytes = 100;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("vlm.max_response_bytes", 0), 0u);
  // An answer is stored whole as raw_response: no more than the bank takes back.
  c.max_response_bytes = static_cast<int64_t>(kMaxRawResponseBytes) + 1;
  EXPECT_EQ(ValidateServeConfig(c).message().rfind("vlm.max_response_bytes: must be in [1024, ", 0),
            0u);
  c.max_response_bytes = static_cast<int64_t>(kMaxRawResponseBytes);
  EXPECT_TRUE(ValidateServeConfig(c).ok());
}

// Values a TOML file or a flag may give that the server would have narrowed: each is refused
// naming its key (1e300 seconds in milliseconds was undefined behaviour, 2^32 + 1 in flight
// became 1, a max_image_bytes near INT64_MAX overflowed the check meant to bound it).
TEST(ServeConfigTest, ValuesThatWouldWrapOrOverflowAreRefusedNamingTheKey) {
  const std::string base = "[bank]\ndir = \"/b\"\n[auth]\nallow_unauthenticated = true\n";
  struct Case {
    const char* toml;
    const char* key;
  };
  const Case cases[] = {
      {"[vlm]\nmax_in_flight = 4294967297\n", "vlm.max_in_flight"},
      {"[vlm]\nmax_attempts = 9223372036854775807\n", "vlm.max_attempts"},
      {"[vlm]\nrequest_timeout_s = 1e300\n", "vlm.request_timeout_s"},
      {"[vlm]\nconnect_timeout_s = inf\n", "vlm.connect_timeout_s"},
      {"[workers]\nlease_s = 1e300\n", "workers.lease_s"},
      {"[workers]\ndrain_s = 1e12\n", "workers.drain_s"},
      {"[workers]\nlease_batch = 4294967297\n", "workers.lease_batch"},
      {"[limits]\nmax_message_bytes = 4294967296\n", "limits.max_message_bytes"},
      {"[limits]\nmax_image_bytes = 9223372036854775807\n", "limits.max_image_bytes"},
      {"[limits]\nmax_page_size = 2147483648\n", "limits.max_page_size"},
      {"[limits]\nmax_batch_keys = 4294967297\n", "limits.max_batch_keys"},
  };
  for (const Case& k : cases) {
    ServeConfig c;
    Status s = LoadServeConfigString(base + k.toml, "visa.toml", &c);
    if (s.ok()) s = ValidateServeConfig(c);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << k.toml;
    EXPECT_NE(s.message().find(k.key), std::string::npos) << k.toml << ": " << s.ToString();
  }
  ServeConfig c;
  ASSERT_TRUE(LoadServeConfigString(base + "[vlm]\nmax_in_flight = 4096\nrequest_timeout_s = 600\n",
                                    "visa.toml", &c)
                  .ok());
  EXPECT_TRUE(ValidateServeConfig(c).ok()) << ValidateServeConfig(c).ToString();
}

TEST(ServeConfigTest, EdgeLimitsHaveBoundedDefaultsAndKeys) {
  ServeConfig c;
  EXPECT_EQ(c.max_response_bytes, 64 << 10);  // a 340-token answer is ~2 KB
  EXPECT_GE(c.limits.max_stream_buffer_bytes, c.limits.max_image_bytes);
  Status s = LoadServeConfigString(
      "[limits]\nmax_submit_streams = 3\nmax_stream_buffer_bytes = 9000000\n"
      "[vlm]\nmax_response_bytes = 4096\n",
      "visa.toml", &c);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(c.limits.max_submit_streams, 3);
  EXPECT_EQ(c.limits.max_stream_buffer_bytes, 9000000);
  EXPECT_EQ(c.max_response_bytes, 4096);
}

// One token must not take every SubmitCrops slot, an idle stream must end, and a vanished
// client's connection must be dropped: each has a default that holds and a key.
TEST(ServeConfigTest, StreamSharesIdleTimeoutAndKeepaliveHaveDefaultsAndKeys) {
  ServeConfig c;
  EXPECT_LT(c.limits.max_submit_streams_per_token, c.limits.max_submit_streams);
  EXPECT_GT(c.limits.submit_idle_timeout_s, 0);
  EXPECT_GT(c.limits.max_watchers_per_token, 0);
  EXPECT_GT(c.keepalive_time_s, 0);
  EXPECT_GT(c.keepalive_timeout_s, 0);
  EXPECT_LT(c.keepalive_min_client_interval_s, c.keepalive_time_s);
  c.bank_dir = "/b";
  c.allow_unauthenticated = true;
  Status s = LoadServeConfigString(
      "[server]\nkeepalive_time_s = 30\nkeepalive_timeout_s = 5\n"
      "keepalive_min_client_interval_s = 1\n"
      "[limits]\nmax_submit_streams_per_token = 2\nsubmit_idle_timeout_s = 10\n"
      "max_watchers_per_token = 7\n",
      "visa.toml", &c);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_TRUE(ValidateServeConfig(c).ok()) << ValidateServeConfig(c).ToString();
  EXPECT_EQ(c.limits.max_submit_streams_per_token, 2);
  EXPECT_EQ(c.limits.submit_idle_timeout_s, 10);
  EXPECT_EQ(c.limits.max_watchers_per_token, 7);
  EXPECT_DOUBLE_EQ(c.keepalive_time_s, 30);
  EXPECT_DOUBLE_EQ(c.keepalive_timeout_s, 5);
  EXPECT_DOUBLE_EQ(c.keepalive_min_client_interval_s, 1);
  struct Bad {
    const char* toml;
    const char* key;
  };
  for (const Bad& bad :
       {Bad{"[limits]\nmax_submit_streams_per_token = 0\n", "limits.max_submit_streams_per_token"},
        Bad{"[limits]\nsubmit_idle_timeout_s = 0\n", "limits.submit_idle_timeout_s"},
        Bad{"[limits]\nmax_watchers_per_token = 0\n", "limits.max_watchers_per_token"},
        Bad{"[server]\nkeepalive_time_s = 0\n", "server.keepalive_time_s"},
        Bad{"[server]\nkeepalive_timeout_s = 1e300\n", "server.keepalive_timeout_s"}}) {
    ServeConfig b = c;
    ASSERT_TRUE(LoadServeConfigString(bad.toml, "visa.toml", &b).ok()) << bad.toml;
    Status v = ValidateServeConfig(b);
    EXPECT_EQ(v.code(), StatusCode::kInvalidArgument) << bad.toml;
    EXPECT_NE(v.message().find(bad.key), std::string::npos) << v.ToString();
  }
}

}  // namespace
}  // namespace visa::config

namespace visa::config {
namespace {

TEST(ServeConfigTest, ReauditPolicyIsOffByDefaultAndBadValuesAreNamed) {
  ServeConfig c;
  c.bank_dir = "/b";
  c.allow_unauthenticated = true;
  EXPECT_FALSE(c.reaudit.enabled);
  EXPECT_EQ(c.reaudit.max_views, kMaxViews);
  ASSERT_TRUE(
      LoadServeConfigString("[reaudit]\nbelow_reliability = 0.4\nmax_views = 3\n", "visa.toml", &c)
          .ok());
  EXPECT_TRUE(ValidateServeConfig(c).ok());
  // The file gives the policy itself: storage's type, on once the reliability is given.
  EXPECT_EQ(c.reaudit, (storage::ReauditPolicy{true, 0.4, 3}));
  EXPECT_EQ(FlagNameOf("reaudit.below_reliability"), "reaudit-below");
  EXPECT_EQ(FlagNameOf("reaudit.max_views"), "reaudit-max-views");

  ServeConfig bad = c;
  bad.reaudit.below_reliability = 1.5;
  EXPECT_NE(ValidateServeConfig(bad).message().find("reaudit.below_reliability"),
            std::string::npos);
  bad = c;
  bad.reaudit.max_views = 9;
  EXPECT_NE(ValidateServeConfig(bad).message().find("reaudit.max_views: must be in [1, 8]"),
            std::string::npos);
  bad = c;
  bad.reaudit.enabled = false;  // below_reliability not given
  EXPECT_NE(ValidateServeConfig(bad).message().find("needs reaudit.below_reliability"),
            std::string::npos);
  ServeConfig f;
  Status s = LoadServeConfigString("[reaudit]\nbelow_reliability = -0.5\n", "visa.toml", &f);
  EXPECT_NE(s.message().find("reaudit.below_reliability: expected a non-negative number"),
            std::string::npos)
      << s.ToString();
  // max_views alone in the file: the policy stays off, and the check says what it needs.
  ServeConfig v = ServeConfig();
  v.bank_dir = "/b";
  v.allow_unauthenticated = true;
  ASSERT_TRUE(LoadServeConfigString("[reaudit]\nmax_views = 2\n", "visa.toml", &v).ok());
  EXPECT_FALSE(v.reaudit.enabled);
  EXPECT_NE(
      ValidateServeConfig(v).message().find("reaudit.max_views: needs reaudit.below_reliability"),
      std::string::npos)
      << ValidateServeConfig(v).ToString();
}

// A VLM timeout of 0 (or under the client's 1 ms) is refused by the shared check, naming the
// key, for `visa serve` as for `visa audit` (it used to pass here and fail later in the VLM
// client without the key).
TEST(ServeConfigTest, VlmTimeoutsUnderOneMillisecondAreRefusedNamingTheKey) {
  ServeConfig ok;
  ok.bank_dir = "/b";
  ok.endpoints = {"http://127.0.0.1:8000/v1"};
  ok.allow_unauthenticated = true;
  ASSERT_TRUE(ValidateServeConfig(ok).ok()) << ValidateServeConfig(ok).ToString();
  for (double bad : {0.0, -1.0, 0.0004, std::nan("")}) {
    ServeConfig c = ok;
    c.request_timeout_s = bad;
    EXPECT_EQ(ValidateWorkConfig(c).message().rfind("vlm.request_timeout_s: must be ", 0), 0u)
        << bad << ": " << ValidateWorkConfig(c).ToString();
    c = ok;
    c.connect_timeout_s = bad;
    EXPECT_EQ(ValidateServeConfig(c).message().rfind("vlm.connect_timeout_s: must be ", 0), 0u)
        << bad << ": " << ValidateServeConfig(c).ToString();
  }
  ServeConfig c = ok;
  c.request_timeout_s = 0.001;
  EXPECT_TRUE(ValidateServeConfig(c).ok()) << ValidateServeConfig(c).ToString();
}

}  // namespace
}  // namespace visa::config

namespace visa::config {
namespace {

// docs/service.md's example file is the table's: it loads (every key it sets is an option, of
// the right type), and every option of ServeOptions() is in it, under its section (set, or
// commented out as the re-audit ones are).
TEST(ServeConfigDocTest, TheDocumentedFileShowsEveryOptionAndLoads) {
  std::ifstream in(std::string(VISA_CONFIG_SOURCE_DIR) + "/docs/service.md");
  ASSERT_TRUE(in.good()) << "docs/service.md";
  std::string line, block;
  bool in_config = false, in_block = false;
  std::map<std::string, std::set<std::string>> shown;  // section -> names
  std::string section;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) in_config = line == "## Configuration";
    if (!in_config) continue;
    if (line.rfind("```", 0) == 0) {
      if (in_block) break;
      in_block = line == "```toml";
      continue;
    }
    if (!in_block) continue;
    block += line + "\n";
    std::smatch m;
    if (std::regex_search(line, m, std::regex(R"(^\[([a-z_]+)\])"))) section = m[1];
    if (std::regex_search(line, m, std::regex(R"(^#?\s*([a-z_]+)\s*=)")))
      shown[section].insert(m[1]);
  }
  ASSERT_FALSE(block.empty()) << "no ```toml block under ## Configuration in docs/service.md";
  ServeConfig c;
  Status s = LoadServeConfigString(block, "docs/service.md's example file", &c);
  EXPECT_TRUE(s.ok()) << s.ToString();
  for (const ServeOption& o : ServeOptions()) {
    const std::string key = o.key;
    const size_t dot = key.find('.');
    EXPECT_EQ(shown[key.substr(0, dot)].count(key.substr(dot + 1)), 1u)
        << key << " is not in docs/service.md's example file";
  }
}

}  // namespace
}  // namespace visa::config
