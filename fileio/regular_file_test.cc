#include "fileio/regular_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "tests/tooling/subprocess.h"

namespace visa::fileio {
namespace {

namespace fs = std::filesystem;

TEST(RegularFileTest, ReadsARegularFileOrALinkToOne) {
  const std::string dir = testing::MakeTempDir("regular_file");
  std::ofstream(dir + "/a.jpg", std::ios::binary) << std::string(1000, 'x');
  fs::create_symlink(dir + "/a.jpg", dir + "/link.jpg");
  for (const char* name : {"/a.jpg", "/link.jpg"}) {
    StatusOr<std::string> b = ReadRegularFile(dir + name, 1000);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    EXPECT_EQ(*b, std::string(1000, 'x'));
  }
  std::ofstream(dir + "/empty.jpg");
  EXPECT_EQ(ReadRegularFile(dir + "/empty.jpg", 10).value(), "");
  fs::remove_all(dir);
}

TEST(RegularFileTest, RefusesWhatIsNotARegularFileOrIsTooLargeWithoutReadingIt) {
  const std::string dir = testing::MakeTempDir("regular_file_bad");
  std::ofstream(dir + "/big.jpg", std::ios::binary) << std::string(1001, 'x');
  fs::create_symlink("/dev/zero", dir + "/zero.jpg");
  fs::create_directory(dir + "/dir.jpg");
  ASSERT_EQ(::mkfifo((dir + "/fifo.jpg").c_str(), 0600), 0);
  struct Case {
    const char* name;
    StatusCode code;
    const char* says;
  };
  for (const Case& c :
       {Case{"/big.jpg", StatusCode::kInvalidArgument, "1001 bytes, over the limit"},
        Case{"/zero.jpg", StatusCode::kInvalidArgument, "a character device"},
        Case{"/dir.jpg", StatusCode::kInvalidArgument, "a directory"},
        Case{"/fifo.jpg", StatusCode::kInvalidArgument, "a FIFO"},
        Case{"/none.jpg", StatusCode::kNotFound, "no such file"}}) {
    StatusOr<std::string> b = ReadRegularFile(dir + c.name, 1000);
    EXPECT_EQ(b.status().code(), c.code) << c.name << ": " << b.status().ToString();
    EXPECT_NE(b.status().message().find(c.says), std::string::npos) << b.status().ToString();
    EXPECT_NE(b.status().message().find(dir + c.name), std::string::npos) << "names the path";
  }
  fs::remove_all(dir);
}

TEST(RegularFileTest, ReadFileToStringReadsAnyFileWholeAndNamesAMissingOne) {
  const std::string dir = testing::MakeTempDir("read_file_to_string");
  const std::string bytes = std::string("a\0b", 3) + std::string(100000, 'x');
  std::ofstream(dir + "/key.pem", std::ios::binary) << bytes;
  StatusOr<std::string> b = ReadFileToString(dir + "/key.pem");
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(*b, bytes);
  std::ofstream(dir + "/empty");
  EXPECT_EQ(ReadFileToString(dir + "/empty").value(), "");
  StatusOr<std::string> none = ReadFileToString(dir + "/none");
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find(dir + "/none"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::fileio
