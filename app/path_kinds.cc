#include "app/path_kinds.h"

#include <filesystem>
#include <system_error>

#include "storage/audit_path.h"

namespace visa::app {
namespace {

using storage::AuditPathKind;

const char* WhatItIs(AuditPathKind kind) {
  switch (kind) {
    case AuditPathKind::kBankDirectory:
      return "an audit bank directory (shard-*.sqlite files)";
    case AuditPathKind::kCropDirectory:
      return "a crop directory (manifest.jsonl: crops, no audits)";
    case AuditPathKind::kCropManifest:
      return "a crop manifest (crops, no audits)";
    case AuditPathKind::kAuditExport:
      return "an audit export (JSONL of audit records)";
    case AuditPathKind::kShardFile:
      return "one shard file of an audit bank";
    case AuditPathKind::kOtherDirectory:
      return "a directory";
    default:
      return "a file";
  }
}

const char* Wanted(PathUse use) {
  switch (use) {
    case PathUse::kBank:
      return "a bank";
    case PathUse::kBankToWrite:
      return "a bank directory";
    case PathUse::kAuditExport:
      return "an export";
    case PathUse::kCropManifest:
      return "a crop manifest";
    case PathUse::kCropDirectory:
      return "a crop directory";
    case PathUse::kFileToWrite:
      return "a file to write";
    case PathUse::kCropsToWrite:
      return "a directory for crops";
    case PathUse::kPageToWrite:
      return "a directory for the page";
  }
  return "";
}

bool Writes(PathUse use) {
  return use == PathUse::kBankToWrite || use == PathUse::kFileToWrite ||
         use == PathUse::kCropsToWrite || use == PathUse::kPageToWrite;
}

// The command that fits a path of this kind.
std::string CommandThatFits(AuditPathKind kind, const std::string& p, PathUse use) {
  switch (kind) {
    case AuditPathKind::kBankDirectory:
      if (use == PathUse::kAuditExport) {
        return "copy it into a bank with `visa merge --out DIR --bank-shards N " + p +
               "`, or export it with `visa export --bank " + p + " --out FILE`";
      }
      if (Writes(use)) return "it would be written into: give another path";
      if (use == PathUse::kCropDirectory) {
        return "a bank keeps no crop images: give the directory `visa extract` wrote (its "
               "manifest.jsonl and crops/)";
      }
      return "its crops are audited: look at them with `visa stats --bank " + p +
             "`, or serve them with `visa serve --bank " + p + "`";
    case AuditPathKind::kCropDirectory:
    case AuditPathKind::kCropManifest: {
      const bool dir = kind == AuditPathKind::kCropDirectory;
      if (use == PathUse::kCropDirectory) {
        return "give its directory, " + std::filesystem::path(p).parent_path().string();
      }
      if (Writes(use)) {
        return dir ? "it would be written into: give another path"
                   : "it would be written over: give another path";
      }
      return "audit it with `visa audit --manifest " + (dir ? p + "/manifest.jsonl" : p) +
             " --bank DIR --bank-shards N --vlm-endpoints URL`, or queue it on a server with "
             "`visa submit --manifest " +
             p + "`";
    }
    case AuditPathKind::kAuditExport:
      if (Writes(use)) return "it would be written over: give another path";
      return "read it into a bank with `visa import --in " + p + " --bank DIR --bank-shards N`";
    case AuditPathKind::kShardFile:
      if (Writes(use)) return "it would be written over: give another path";
      return "give its directory, " + std::filesystem::path(p).parent_path().string();
    case AuditPathKind::kOtherDirectory:
      if (use == PathUse::kAuditExport) return "give the JSONL file that `visa export` wrote";
      return "give a file path (e.g. " + (std::filesystem::path(p) / "audits.jsonl").string() + ")";
    default:
      return "give a directory";
  }
}

bool Suits(AuditPathKind kind, const std::string& path, PathUse use) {
  switch (use) {
    case PathUse::kBank:  // a directory that is no bank: the bank's error says why
      return kind == AuditPathKind::kBankDirectory || kind == AuditPathKind::kOtherDirectory;
    case PathUse::kBankToWrite:
    case PathUse::kPageToWrite:
      return kind == AuditPathKind::kMissing || kind == AuditPathKind::kOtherDirectory ||
             (use == PathUse::kBankToWrite && kind == AuditPathKind::kBankDirectory);
    case PathUse::kCropsToWrite:
      return kind == AuditPathKind::kMissing || kind == AuditPathKind::kOtherDirectory ||
             kind == AuditPathKind::kCropDirectory;
    case PathUse::kAuditExport:  // a file that is neither: the reader names its bad line
      return kind == AuditPathKind::kAuditExport || kind == AuditPathKind::kOtherFile;
    case PathUse::kCropManifest: {
      std::error_code ec;
      const bool empty =
          kind == AuditPathKind::kAuditExport && std::filesystem::file_size(path, ec) == 0 && !ec;
      // A crop directory's manifest.jsonl is taken, and a directory without one is
      // cli::ResolveManifestFlag's to name.
      return kind == AuditPathKind::kCropManifest || kind == AuditPathKind::kOtherFile ||
             kind == AuditPathKind::kCropDirectory || kind == AuditPathKind::kOtherDirectory ||
             empty;
    }
    case PathUse::kCropDirectory:  // images without a manifest are a directory too
      return kind == AuditPathKind::kCropDirectory || kind == AuditPathKind::kOtherDirectory;
    case PathUse::kFileToWrite:
      return kind == AuditPathKind::kMissing || kind == AuditPathKind::kAuditExport ||
             kind == AuditPathKind::kOtherFile;
  }
  return true;
}

}  // namespace

std::string WrongKindOfPath(const std::string& flag, const std::string& path, PathUse use) {
  const AuditPathKind kind = storage::ClassifyAuditPath(path);
  if (Suits(kind, path, use)) return "";
  const std::string head = flag + " " + path + ": ";
  if (kind == AuditPathKind::kMissing) {
    switch (use) {
      case PathUse::kBank:
        return head + "no such directory (give the directory `visa audit` or `visa serve` wrote)";
      case PathUse::kAuditExport:
        return head + "no such file (give the JSONL of `visa export`)";
      case PathUse::kCropDirectory:
        return head + "no such directory (give the directory `visa extract` wrote)";
      default:
        return head + "no such file (give the crop manifest `visa extract` wrote)";
    }
  }
  return head + WhatItIs(kind) + ", not " + Wanted(use) + ": " + CommandThatFits(kind, path, use);
}

}  // namespace visa::app
