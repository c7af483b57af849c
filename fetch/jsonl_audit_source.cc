#include <fcntl.h>
#include <unistd.h>

#include <cstdio>

#include "core/record_json.h"
#include "core/view_key.h"
#include "fetch/audit_source.h"
#include "storage/audit_path.h"

namespace visa::fetch {

StatusOr<std::unique_ptr<JsonlAuditSource>> JsonlAuditSource::Open(const std::string& path) {
  VISA_RETURN_IF_ERROR(storage::CheckAuditPath(path, storage::AuditPathKind::kAuditExport));
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::NotFound(path + ": cannot open the audit export");
  std::unique_ptr<JsonlAuditSource> src(new JsonlAuditSource(path, fd));
  // One pass: the key of every line (parsed fully once, so a bad line is reported now).
  std::FILE* f = ::fdopen(::dup(fd), "rb");
  if (f == nullptr) return Status::Internal(path + ": fdopen failed");
  std::string line;
  int64_t offset = 0, line_no = 0;
  char buf[1 << 16];
  Status status;
  auto finish_line = [&](int64_t end) {
    ++line_no;
    size_t n = line.size();
    while (n > 0 && (line[n - 1] == '\r' || line[n - 1] == ' ')) --n;
    if (n > 0) {
      StatusOr<AuditRecord> r = AuditRecordFromJsonLine(std::string_view(line.data(), n));
      if (!r.ok()) {
        status = r.status().WithContext(path + ":" + std::to_string(line_no));
        return false;
      }
      // By instance: an export holds each instance's chosen audit, maybe a view ("X#v2").
      src->index_[std::string(InstanceKeyOfKey(r->key()))] = Span{offset, static_cast<int64_t>(n)};
    }
    line.clear();
    offset = end;
    return true;
  };
  int64_t pos = 0;
  bool ok = true;
  while (ok) {
    size_t got = std::fread(buf, 1, sizeof buf, f);
    if (got == 0) break;
    for (size_t i = 0; i < got && ok; ++i) {
      ++pos;
      if (buf[i] == '\n') {
        ok = finish_line(pos);
      } else {
        line += buf[i];
      }
    }
  }
  if (ok && !line.empty()) ok = finish_line(pos);
  std::fclose(f);
  if (!status.ok()) return status;
  return src;
}

JsonlAuditSource::~JsonlAuditSource() { ::close(fd_); }

StatusOr<AuditRecord> JsonlAuditSource::ReadAt(const Span& s) const {
  std::string text(static_cast<size_t>(s.length), '\0');
  ssize_t got = ::pread(fd_, text.data(), text.size(), s.offset);
  if (got != static_cast<ssize_t>(text.size())) {
    return Status::DataLoss(path_ + ": the export changed or is truncated (reopen it)");
  }
  StatusOr<AuditRecord> r = AuditRecordFromJsonLine(text);
  if (!r.ok()) return Status::DataLoss(path_ + ": the export changed: " + r.status().message());
  return r;
}

Status JsonlAuditSource::BatchGet(const std::vector<std::string>& keys,
                                  std::vector<AuditRecord>* found) {
  for (const std::string& k : keys) {
    auto it = index_.find(k);
    if (it == index_.end()) continue;
    StatusOr<AuditRecord> r = ReadAt(it->second);
    if (!r.ok()) return r.status();
    found->push_back(std::move(r).value());
  }
  return Status::Ok();
}

Status JsonlAuditSource::ReadAll(std::vector<AuditRecord>* out) {
  for (const auto& [key, span] : index_) {
    StatusOr<AuditRecord> r = ReadAt(span);
    if (!r.ok()) return r.status();
    out->push_back(std::move(r).value());
  }
  return Status::Ok();
}

}  // namespace visa::fetch
