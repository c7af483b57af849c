#include "fileio/regular_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace visa::fileio {
namespace {

const char* KindOf(mode_t m) {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISSOCK(m)) return "a socket";
  return "not a plain file";
}

}  // namespace

StatusOr<std::string> ReadRegularFile(const std::string& path, int64_t max_bytes) {
  // O_NONBLOCK: opening a FIFO does not wait for a writer (it is refused just below).
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT) return Status::NotFound(path + ": no such file");
    return Status::InvalidArgument(path + ": cannot open (" + std::strerror(e) + ")");
  }
  struct stat st {};
  std::string out;
  Status s;
  if (::fstat(fd, &st) != 0) {
    s = Status::Unavailable(path + ": cannot stat (" + std::strerror(errno) + ")");
  } else if (!S_ISREG(st.st_mode)) {
    s = Status::InvalidArgument(path + ": not a regular file (" + KindOf(st.st_mode) + ")");
  } else if (st.st_size > max_bytes) {
    s = Status::InvalidArgument(path + ": " + std::to_string(st.st_size) +
                                " bytes, over the limit of " + std::to_string(max_bytes));
  } else {
    out.resize(static_cast<size_t>(st.st_size) + 1);  // one more: a file that grew shows
    size_t got = 0;
    while (got < out.size()) {
      const ssize_t n = ::read(fd, out.data() + got, out.size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        s = Status::Unavailable(path + ": read error (" + std::strerror(errno) + ")");
        break;
      }
      if (n == 0) break;
      got += static_cast<size_t>(n);
      if (static_cast<int64_t>(got) > max_bytes) {
        s = Status::InvalidArgument(path + ": grew past the limit of " + std::to_string(max_bytes) +
                                    " bytes while read");
        break;
      }
      if (got == out.size()) {
        out.resize(std::min(out.size() * 2, static_cast<size_t>(max_bytes) + 1));
      }
    }
    out.resize(got);
  }
  ::close(fd);
  if (!s.ok()) return s;
  return out;
}

StatusOr<std::string> ReadFileToString(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound(path + ": cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace visa::fileio
