#include "python/py_audit_source.h"

#include <gtest/gtest.h>

#include <fstream>

#include "trainer/test_util.h"

namespace visa::python {
namespace {

AuditRecord Record(const std::string& key, ObjectClass cls) {
  AuditRecord r;
  r.crop.audit_key = r.crop.instance_token = key;
  r.audit = trainer::testing::MakeAudit(cls, 0.9, 0.8, {}, {});
  return r;
}

TEST(PyAuditSourceTest, FetchReportsTheKeysWithoutAnAudit) {
  std::unique_ptr<PyAuditSource> s =
      PyAuditSource::FromRecords({Record("a", ObjectClass::kCar), Record("c", ObjectClass::kBus)});
  std::vector<std::string> missing;
  ASSERT_TRUE(s->Fetch({"a", "b", "c", "d", "b"}, &missing).ok());
  EXPECT_EQ(missing, (std::vector<std::string>{"b", "d", "b"}));
  ASSERT_NE(s->Lookup()("c"), nullptr);
  EXPECT_EQ(s->Lookup()("b"), nullptr);
}

TEST(PyAuditSourceTest, ServerErrorsNameTheServerAndTheCode) {
  ServerOptions o;
  o.address = "127.0.0.1:1";  // nothing listens there
  o.token = "t";
  o.timeout_s = 3;
  auto s = PyAuditSource::FromServer(o);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kUnavailable);
  EXPECT_EQ(s.status().message().rfind("audit server 127.0.0.1:1: UNAVAILABLE: ", 0), 0u)
      << s.status().message();

  o.address = "no-port";
  EXPECT_EQ(PyAuditSource::FromServer(o).status().code(), StatusCode::kInvalidArgument);
  o.address = "127.0.0.1:1";
  o.timeout_s = 0;
  EXPECT_EQ(PyAuditSource::FromServer(o).status().code(), StatusCode::kInvalidArgument);

  o.timeout_s = 3;
  o.retry_timeout_s = -1;
  EXPECT_EQ(PyAuditSource::FromServer(o).status().code(), StatusCode::kInvalidArgument);

  // Without the check at open, the error comes with the first fetch, named the same way (here
  // at once: no retries through the outage).
  o.retry_timeout_s = 0;
  o.check = false;
  auto unchecked = PyAuditSource::FromServer(o);
  ASSERT_TRUE(unchecked.ok()) << unchecked.status().ToString();
  Status f = (*unchecked)->Fetch({"k"});
  EXPECT_EQ(f.code(), StatusCode::kUnavailable);
  EXPECT_EQ(f.message().rfind("audit server 127.0.0.1:1: UNAVAILABLE: ", 0), 0u) << f.message();

  std::string empty = ::testing::TempDir() + "/empty.tokens";
  std::ofstream(empty) << "# none\n\n";
  o.token = "";
  o.token_file = empty;
  Status t = PyAuditSource::FromServer(o).status();
  EXPECT_EQ(t.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(t.message().find("holds no token"), std::string::npos) << t.message();
}

}  // namespace
}  // namespace visa::python
