// Internal to tracks/: a read-only std::streambuf over a regular file that knows the line of
// the next byte it hands out, and refuses (ends the input) once more than `max_gap` bytes have
// gone by since the caller last called Mark(): so a parser over it never buffers a token longer
// than that (nlohmann's lexer collects a whole string or number before its callback).
//
//   LineCountingBuf buf;
//   Status s = buf.Open(path, kMaxTokenBytes);
//   std::istream in(&buf);  ... buf.Line() ...  buf.Mark();  ... buf.gap_exceeded()
//
// Not thread safe.
#ifndef VISA_TRACKS_LINE_COUNTING_BUF_H_
#define VISA_TRACKS_LINE_COUNTING_BUF_H_

#include <cstddef>
#include <cstdint>
#include <streambuf>
#include <string>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"

namespace visa::tracks {

class LineCountingBuf : public std::streambuf {
 public:
  LineCountingBuf() = default;
  ~LineCountingBuf() override;
  LineCountingBuf(const LineCountingBuf&) = delete;
  LineCountingBuf& operator=(const LineCountingBuf&) = delete;

  // NOT_FOUND when it cannot be opened; INVALID_ARGUMENT when it is not a regular file.
  // `job` (optional; not owned, must outlive the reads) is told the file's size in MiB, then
  // the MiB read so far.
  Status Open(const std::string& path, size_t max_gap, JobControl* job = nullptr);
  // 1-based line of the next byte to be read.
  int64_t Line();
  // The bytes handed out so far.
  int64_t Offset() const { return base_ + (gptr() - eback()); }
  void Mark() { mark_ = Offset(); }
  bool gap_exceeded() const { return gap_exceeded_; }
  bool read_failed() const { return read_failed_; }

 protected:
  int_type underflow() override;

 private:
  void CountTo(const char* end);

  int fd_ = -1;
  std::vector<char> buffer_;
  const char* counted_ = nullptr;  // newlines counted in [eback, counted_)
  int64_t lines_ = 1;
  int64_t base_ = 0;  // offset of eback()
  int64_t mark_ = 0;
  size_t max_gap_ = 0;
  JobControl* job_ = nullptr;
  bool gap_exceeded_ = false;
  bool read_failed_ = false;
};

}  // namespace visa::tracks

#endif  // VISA_TRACKS_LINE_COUNTING_BUF_H_
