#include "app/process.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <cstdio>
#include <filesystem>

namespace visa::app {
namespace {

TEST(ProcessTest, PortFileIsReadAndTerminateEndsTheChild) {
  std::string dir = std::filesystem::temp_directory_path() / ("proc-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  std::string port_file = dir + "/port";
  StatusOr<Process> p =
      Process::Spawn({"/bin/sh", "-c", "echo 4242 > " + port_file + "; exec sleep 30"});
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  StatusOr<int> port = WaitForPortFile(port_file, std::chrono::seconds(10), &*p);
  ASSERT_TRUE(port.ok()) << port.status().ToString();
  EXPECT_EQ(*port, 4242);
  EXPECT_TRUE(p->Running());
  EXPECT_EQ(p->Terminate(std::chrono::seconds(5)), 128 + SIGTERM);
  EXPECT_FALSE(p->Running());
  std::filesystem::remove_all(dir);
}

TEST(ProcessTest, DeadChildAndMissingBinaryAreReported) {
  StatusOr<Process> p = Process::Spawn({"/bin/sh", "-c", "exit 3"});
  ASSERT_TRUE(p.ok());
  StatusOr<int> port = WaitForPortFile("/nonexistent/port", std::chrono::seconds(10), &*p);
  EXPECT_EQ(port.status().code(), StatusCode::kUnavailable);
  EXPECT_EQ(p->Wait(), 3);
  EXPECT_EQ(Process::Spawn({"/no/such/binary"}).status().code(), StatusCode::kNotFound);
  Status s = RunToCompletion({"/bin/sh", "-c", "exit 4"});
  EXPECT_EQ(s.code(), StatusCode::kInternal);
  EXPECT_NE(s.message().find("status 4"), std::string::npos);
}

}  // namespace
}  // namespace visa::app
