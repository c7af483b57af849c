#include "nuscenes/json_array_stream.h"

#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

namespace visa::nuscenes {
namespace {

bool IsSpace(char c) { return c == ' ' || c == '\n' || c == '\r' || c == '\t'; }

struct FileCloser {
  void operator()(FILE* f) const { std::fclose(f); }
};

}  // namespace

Status StreamJsonArray(const std::string& path,
                       const std::function<Status(std::string_view element)>& on_element,
                       size_t chunk_bytes) {
  std::unique_ptr<FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) return Status::NotFound("cannot open " + path);
  // A file smaller than a chunk gets a buffer of its size: most nuScenes tables are a few KB,
  // and a zeroed 4 MiB buffer per table costs a thousand page faults.
  struct stat st;
  if (fstat(fileno(f.get()), &st) == 0 && S_ISREG(st.st_mode)) {
    chunk_bytes = std::min(chunk_bytes, static_cast<size_t>(st.st_size) + 1);
  }
  chunk_bytes = std::max<size_t>(chunk_bytes, 1);
  std::vector<char> buf(chunk_bytes + kJsonElementPadding);
  size_t begin = 0, end = 0;  // unconsumed bytes are buf[begin, end)
  size_t consumed = 0;        // file offset of buf[0]
  bool eof = false;
  auto bad = [&](size_t at, const std::string& what) {
    return Status::InvalidArgument(path + ": " + what + " at byte " +
                                   std::to_string(consumed + at));
  };
  // Makes room and reads more; false at end of file.
  auto refill = [&]() -> bool {
    if (eof) return false;
    if (begin > 0) {
      std::memmove(buf.data(), buf.data() + begin, end - begin);
      consumed += begin;
      end -= begin;
      begin = 0;
    }
    const size_t capacity = buf.size() - kJsonElementPadding;
    if (capacity - end < std::max<size_t>(chunk_bytes / 2, 1)) {
      buf.resize(std::max(2 * capacity, end + chunk_bytes) + kJsonElementPadding);  // long element
    }
    size_t n = std::fread(buf.data() + end, 1, buf.size() - kJsonElementPadding - end, f.get());
    if (n == 0) eof = true;
    end += n;
    std::memset(buf.data() + end, ' ', kJsonElementPadding);
    return n > 0;
  };
  auto skip_space = [&]() -> bool {  // false at end of input
    for (;;) {
      while (begin < end && IsSpace(buf[begin])) ++begin;
      if (begin < end) return true;
      if (!refill()) return false;
    }
  };
  if (!skip_space() || buf[begin] != '[') return bad(begin, "expected a JSON array '['");
  ++begin;
  if (!skip_space()) return bad(begin, "unterminated array");
  if (buf[begin] == ']') return Status::Ok();
  for (size_t index = 0;; ++index) {
    if (buf[begin] != '{') return bad(begin, "expected an object '{'");
    // Find the matching '}' (string aware), refilling as needed.
    size_t i = begin + 1;
    int depth = 1;
    bool in_string = false, escaped = false;
    for (;;) {
      if (i == end) {
        size_t off = i - begin;
        if (!refill()) return bad(end, "unterminated object");
        i = begin + off;
        continue;
      }
      char c = buf[i++];
      if (in_string) {
        if (escaped) {
          escaped = false;
        } else if (c == '\\') {
          escaped = true;
        } else if (c == '"') {
          in_string = false;
        }
      } else if (c == '"') {
        in_string = true;
      } else if (c == '{' || c == '[') {
        ++depth;
      } else if (c == '}' || c == ']') {
        if (--depth == 0) break;
      }
    }
    // buf always has kJsonElementPadding readable bytes past `end`.
    Status s = on_element(std::string_view(buf.data() + begin, i - begin));
    if (!s.ok()) return s.WithContext(path + ": element " + std::to_string(index));
    begin = i;
    if (!skip_space()) return bad(begin, "unterminated array");
    if (buf[begin] == ']') return Status::Ok();
    if (buf[begin] != ',') return bad(begin, "expected ',' or ']'");
    ++begin;
    if (!skip_space()) return bad(begin, "unterminated array");
  }
}

}  // namespace visa::nuscenes
