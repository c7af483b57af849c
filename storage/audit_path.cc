#include "storage/audit_path.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "storage/shard_files.h"

namespace visa::storage {
namespace fs = std::filesystem;

AuditPathKind ClassifyAuditPath(const std::string& path) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return AuditPathKind::kMissing;
  if (fs::is_directory(st)) {
    StatusOr<std::vector<internal::ShardName>> shards = internal::ListShardFiles(path);
    if (shards.ok() && !shards->empty()) return AuditPathKind::kBankDirectory;
    if (fs::is_regular_file(fs::path(path) / "manifest.jsonl", ec)) {
      return AuditPathKind::kCropDirectory;
    }
    return AuditPathKind::kOtherDirectory;
  }
  std::ifstream in(path, std::ios::binary);
  char magic[16] = {};
  in.read(magic, sizeof magic);
  if (in.gcount() == 16 && std::string(magic, 15) == "SQLite format 3") {
    return AuditPathKind::kShardFile;
  }
  in.clear();
  in.seekg(0);
  std::string line;
  while (std::getline(in, line)) {  // the first non-blank line decides
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object()) return AuditPathKind::kOtherFile;
    if (j.contains("crop")) return AuditPathKind::kAuditExport;
    if (j.contains("audit_key") && j.contains("image_path")) return AuditPathKind::kCropManifest;
    return AuditPathKind::kOtherFile;
  }
  return AuditPathKind::kAuditExport;  // empty: an export of no audits
}

Status CheckAuditPath(const std::string& path, AuditPathKind want) {
  const AuditPathKind kind = ClassifyAuditPath(path);
  if (kind == want) return Status::Ok();
  // A file that is neither: the export's reader names the line that is not an audit record.
  if (kind == AuditPathKind::kOtherFile && want == AuditPathKind::kAuditExport) {
    return Status::Ok();
  }
  const bool want_export = want == AuditPathKind::kAuditExport;
  const std::string wanted =
      want_export ? "an audit export (JSONL of audit records)" : "an audit bank directory";
  const std::string audit_first =
      ": audit its crops first (`visa submit` to a server or `visa audit` into a bank), then "
      "open the bank or its `visa export`";
  switch (kind) {
    case AuditPathKind::kMissing:
      return Status::NotFound(path + ": no such " +
                              (want_export ? std::string("file") : std::string("directory")) +
                              " (expected " + wanted + ")");
    case AuditPathKind::kBankDirectory:
      return Status::InvalidArgument(
          path + " is an audit bank directory (shard-*.sqlite files), not " + wanted +
          ": open it as a bank (Python: AuditSource.from_bank; command line: --bank)");
    case AuditPathKind::kCropDirectory:
      return Status::InvalidArgument(path +
                                     " is a crop directory (manifest.jsonl: crops, no "
                                     "audits), not " +
                                     wanted + audit_first);
    case AuditPathKind::kOtherDirectory:
      return Status::InvalidArgument(
          path + " is a directory without bank shards (shard-*-of-*.sqlite), not " + wanted +
          (want_export ? ": give the JSONL file that `visa export` wrote"
                       : ": give the directory `visa audit` or `visa serve` wrote"));
    case AuditPathKind::kShardFile:
      return Status::InvalidArgument(
          path + " is one shard file of an audit bank, not " + wanted +
          ": open its directory as a bank (Python: AuditSource.from_bank(directory))");
    case AuditPathKind::kCropManifest:
      return Status::InvalidArgument(path + " is a crop manifest (crop records, no audits), not " +
                                     wanted + audit_first);
    case AuditPathKind::kAuditExport:
      return Status::InvalidArgument(path + " is a file (an audit export), not " + wanted +
                                     ": open it as an export (Python: AuditSource.from_jsonl; "
                                     "command line: --audits)");
    case AuditPathKind::kOtherFile:
      return Status::InvalidArgument(path + " is a file, not " + wanted +
                                     ": give the bank's directory");
  }
  return Status::Ok();
}

}  // namespace visa::storage
