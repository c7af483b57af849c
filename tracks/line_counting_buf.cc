#include "tracks/line_counting_buf.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace visa::tracks {

LineCountingBuf::~LineCountingBuf() {
  if (fd_ >= 0) ::close(fd_);
}

Status LineCountingBuf::Open(const std::string& path, size_t max_gap, JobControl* job) {
  // O_NONBLOCK so that opening a FIFO does not wait for a writer; it is refused below.
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd_ < 0) return Status::NotFound("cannot open " + path + ": " + std::strerror(errno));
  struct stat st;
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    return Status::InvalidArgument(path + " is not a regular file");
  }
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) & ~O_NONBLOCK);
  buffer_.resize(64 << 10);
  setg(buffer_.data(), buffer_.data(), buffer_.data());
  counted_ = buffer_.data();
  max_gap_ = max_gap;
  job_ = job;
  if (job_) job_->SetTotal(std::max<int64_t>(1, st.st_size >> 20));
  return Status::Ok();
}

void LineCountingBuf::CountTo(const char* end) {
  if (end > counted_) {
    lines_ += std::count(counted_, end, '\n');
    counted_ = end;
  }
}

int64_t LineCountingBuf::Line() {
  CountTo(gptr());
  return lines_;
}

LineCountingBuf::int_type LineCountingBuf::underflow() {
  if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
  if (fd_ < 0 || gap_exceeded_ || read_failed_) return traits_type::eof();
  CountTo(egptr());
  base_ += egptr() - eback();
  if (static_cast<size_t>(base_ - mark_) > max_gap_) {
    gap_exceeded_ = true;
    setg(buffer_.data(), buffer_.data(), buffer_.data());
    counted_ = buffer_.data();
    return traits_type::eof();
  }
  ssize_t n;
  do {
    n = ::read(fd_, buffer_.data(), buffer_.size());
  } while (n < 0 && errno == EINTR);
  if (n < 0) read_failed_ = true;
  const size_t got = n > 0 ? static_cast<size_t>(n) : 0;
  if (job_) job_->Set((base_ + static_cast<int64_t>(got)) >> 20);
  setg(buffer_.data(), buffer_.data(), buffer_.data() + got);
  counted_ = buffer_.data();
  if (got == 0) return traits_type::eof();
  return traits_type::to_int_type(*gptr());
}

}  // namespace visa::tracks
