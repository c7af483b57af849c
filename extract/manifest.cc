#include "extract/manifest.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string_view>

#include "core/record_json.h"
#include "core/relative_path.h"

namespace visa::extract {
namespace {

constexpr char kWhatToDo[] = "; fix or delete this line and rerun the command";

// What a blank line may hold.
constexpr std::string_view kBlankChars = " \t\r";
bool Blank(std::string_view line) {
  return line.find_first_not_of(kBlankChars) == std::string::npos;
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

StatusOr<int64_t> CountManifestLines(const std::string& path) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) {
    if (errno == ENOENT) return Status::NotFound(path + ": no such file");
    return Status::Internal("cannot read " + path + ": " + std::strerror(errno));
  }
  int64_t lines = 0;
  bool filled = false;  // the current line is not Blank
  char buf[1 << 16];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, f.get())) > 0;) {
    for (size_t i = 0; i < n; ++i) {
      const char c = buf[i];
      if (c == '\n') {
        lines += filled ? 1 : 0;
        filled = false;
      } else if (kBlankChars.find(c) == std::string_view::npos) {
        filled = true;
      }
    }
  }
  if (std::ferror(f.get())) return Status::Internal("cannot read " + path);
  return lines + (filled ? 1 : 0);
}

Status ReadManifest(const std::string& path,
                    const std::function<Status(CropRecord record, int64_t line)>& each,
                    const std::function<Status(const Status& bad_line)>& bad, ManifestEnd* end) {
  ManifestEnd local;
  ManifestEnd& e = end ? *end : local;
  e = ManifestEnd{};
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) {
    if (errno == ENOENT) return Status::NotFound(path + ": no such file");
    return Status::Internal("cannot read " + path + ": " + std::strerror(errno));
  }
  const auto at = [&path](int64_t line) { return path + ":" + std::to_string(line) + ": "; };
  // A line that does not parse is torn only when nothing but blank lines follows it: it waits
  // here until the next line (bad) or the end of the file (torn).
  std::optional<Status> unparsed;
  int64_t unparsed_line = 0;
  const auto flush_unparsed = [&]() -> Status {
    if (!unparsed) return Status::Ok();
    Status s = Status::DataLoss(at(unparsed_line) + unparsed->message() + kWhatToDo);
    unparsed.reset();
    return bad(s);
  };
  std::string line;
  bool too_long = false;
  size_t offset = 0;  // bytes consumed so far
  // One complete line (the newline, if any, consumed).
  const auto take = [&]() -> Status {
    const int64_t n = ++e.lines;
    if (!too_long && Blank(line)) return Status::Ok();
    VISA_RETURN_IF_ERROR(flush_unparsed());
    if (too_long) {
      return bad(Status::DataLoss(at(n) + "a line of over " +
                                  std::to_string(kMaxManifestLineBytes) +
                                  " bytes is not a crop record" + kWhatToDo));
    }
    StatusOr<CropRecord> r = CropRecordFromJsonLine(line);
    if (!r.ok()) {
      unparsed = r.status();
      unparsed_line = n;
      return Status::Ok();
    }
    // image_path comes from the manifest: it must stay under the manifest's directory.
    if (Status p = CheckRelativePath(r->image_path, "image_path"); !p.ok()) {
      return bad(Status::DataLoss(at(n) + p.message() + kWhatToDo));
    }
    VISA_RETURN_IF_ERROR(each(std::move(r).value(), n));
    e.valid_bytes = offset;
    return Status::Ok();
  };
  char buf[64 << 10];
  while (true) {
    const size_t got = std::fread(buf, 1, sizeof buf, f.get());
    if (got == 0) break;
    std::string_view chunk(buf, got);
    while (!chunk.empty()) {
      const size_t nl = chunk.find('\n');
      const std::string_view piece = chunk.substr(0, nl);
      if (line.size() + piece.size() > kMaxManifestLineBytes) {
        too_long = true;  // the rest of the line is skipped, unkept
      } else if (!too_long) {
        line.append(piece);
      }
      if (nl == std::string_view::npos) {
        offset += chunk.size();
        break;
      }
      offset += nl + 1;
      chunk.remove_prefix(nl + 1);
      VISA_RETURN_IF_ERROR(take());
      line.clear();
      too_long = false;
    }
  }
  if (std::ferror(f.get())) return Status::Internal("cannot read " + path);
  if (!line.empty() || too_long) VISA_RETURN_IF_ERROR(take());  // the last line, unterminated
  if (unparsed) {
    e.torn_line = unparsed_line;
    e.torn = at(unparsed_line) +
             "the last line is cut short (a write that did not finish, e.g. an interrupted "
             "`visa extract`): ignored; rerun `visa extract` to complete the manifest";
  }
  return Status::Ok();
}

StatusOr<std::vector<CropRecord>> ReadManifest(const std::string& path, size_t* valid_bytes) {
  std::vector<CropRecord> out;
  ManifestEnd end;
  Status s = ReadManifest(
      path,
      [&out](CropRecord r, int64_t) {
        out.push_back(std::move(r));
        return Status::Ok();
      },
      [](const Status& bad) { return bad; }, &end);
  if (valid_bytes) *valid_bytes = end.valid_bytes;
  if (s.code() == StatusCode::kNotFound) return out;  // no manifest yet
  if (!s.ok()) return s;
  return out;
}

}  // namespace visa::extract
